#!/bin/sh
# Runs `drumcal targets` on the DEM virtual-experiment tracers (../shared/targets/dem-drum) and
# compares with the DEM's own Eulerian targets: per speed, for the three single tracers (noisy
# and exact, 1 ms) and the 40-tracer files (5 ms), using the first 25 %, 50 % and 100 % of the
# recordings. Usage: experiments/pept/run_dem_tracers.sh [DRUMCAL] [OUTDIR]
# Runtime: about 2-3 minutes on one core (200 bootstrap replicates per run, 27 runs).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
drumcal=${1:-$root/build/drumcal}
out=${2:-$here/out}
dem=$root/../shared/targets/dem-drum
mkdir -p "$out"
for rpm in 20 42 65; do
  for frac in 0.25 0.5 1; do
    for set in noisy exact 40; do
      if [ "$set" = 40 ]; then files="$dem/tracers40_${rpm}rpm_5ms.csv"; label="DEM virtual experiment, 40 tracers at 5 ms (not PEPT)"
      else files="$dem/tracer1_${rpm}rpm_$set.csv $dem/tracer2_${rpm}rpm_$set.csv $dem/tracer3_${rpm}rpm_$set.csv"; label="DEM virtual experiment, 3 tracers at 1 ms, $set (not PEPT)"; fi
      # exact data only at the full length (the noise study is noisy vs exact at 100 %)
      if [ "$set" = exact ] && [ "$frac" != 1 ]; then continue; fi
      plots="--no-plots"; [ "$frac" = 1 ] && plots="--reference-profile $dem/profile_${rpm}rpm.csv"
      # shellcheck disable=SC2086
      "$drumcal" targets $files --drum "$here/dem_drum.toml" --rpm $rpm --use-fraction $frac \
        --label "$label" --out "$out/targets_${set}_f${frac}.toml" --append $plots \
        --plots "$out/plots_${set}" 2>&1 | grep -v "bootstrap:" || true
    done
  done
done
python3 "$here/compare_dem.py" "$out" "$dem" | tee "$out/comparison.md"
