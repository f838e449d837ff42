#!/usr/bin/env bash
# Builds the libFuzzer targets of the input parsers (fuzz/, -DDRUMCAL_FUZZ=ON, clang with
# AddressSanitizer and UndefinedBehaviorSanitizer) in their own build folder and runs each for a
# bounded time, one target after another (PARALLEL=1: all targets at once, each one fuzzing
# process, for machines with a core per target or runs where wall time is the budget). Seeds: the shipped experiments/ files and the bad-input files
# of tests/data/. Crashes go to OUT/crashes/<target>/, logs to OUT/logs/, the grown corpus
# to OUT/corpus/<target>/ (reused by the next run); dictionary fuzz/drumcal.dict (key names).
# Prints a summary table; exit status 1 if any target found a crash (or, BUDGET=cpu, did not spend its budget).
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]     (default 60 s; all targets)
#   env: BUILD_DIR (default build-fuzz-clang), OUT (default out/fuzz), JOBS (build, default 1),
#        PARALLEL (0 or 1, default 0), NICE (niceness of the fuzzing processes, default 0),
#        BUDGET (wall or cpu, default wall). BUDGET=cpu makes SECONDS_PER_TARGET the CPU time of
#        each fuzzing process instead of its wall time: on a shared or oversubscribed machine a
#        1 h wall run may get a few CPU minutes. The fuzzer then runs as one process (no -jobs
#        child), a watcher reads its CPU time from /proc every 5 s and interrupts it (SIGINT,
#        libFuzzer's exit status 72, final statistics printed) when the budget is spent; WALL_LIMIT
#        (default 4 x SECONDS_PER_TARGET) bounds the wall time, and a run stopped by it reports
#        "cpu budget not reached". TIMEOUT: seconds one input may take before it counts as a
#        finding (default 10; 120 with BUDGET=cpu, because libFuzzer times inputs on the wall
#        clock and a low-priority process on a loaded machine can wait seconds for a core: an
#        input that replays in 0.3 s was once reported at 10 s).
#
# Replay a finding: build-fuzz-clang/fuzz/fuzz_<target> out/fuzz/crashes/<target>/crash-...
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
secs=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(scene targets fit_spec study_spec drum_header)
build=${BUILD_DIR:-$here/build-fuzz-clang}
out=${OUT:-$here/out/fuzz}
jobs=${JOBS:-1}
parallel=${PARALLEL:-0}
niceness=${NICE:-0}
budget=${BUDGET:-wall}
case $budget in wall|cpu) ;; *) echo "fuzz.sh: BUDGET must be wall or cpu, got '$budget'" >&2; exit 2;; esac
case $parallel in 0|1) ;; *) echo "fuzz.sh: PARALLEL must be 0 or 1, got '$parallel'" >&2; exit 2;; esac
case $niceness in ''|*[!0-9]*) echo "fuzz.sh: NICE must be a whole number 0-19, got '$niceness'" >&2; exit 2;; esac
# libFuzzer reads -max_total_time=0 as "no limit", so 0 is refused.
case $secs in ''|*[!0-9]*|0) echo "fuzz.sh: SECONDS_PER_TARGET must be a whole number >= 1, got '$secs'" >&2; exit 2;; esac
wall_limit=${WALL_LIMIT:-$((4 * secs))}
if [ "$budget" = cpu ]; then timeout_s=${TIMEOUT:-120}; else timeout_s=${TIMEOUT:-10}; fi
case $timeout_s in ''|*[!0-9]*|0) echo "fuzz.sh: TIMEOUT must be a whole number >= 1, got '$timeout_s'" >&2; exit 2;; esac
case $wall_limit in ''|*[!0-9]*|0) echo "fuzz.sh: WALL_LIMIT must be a whole number >= 1, got '$wall_limit'" >&2; exit 2;; esac
clk_tck=$(getconf CLK_TCK)

# CPU seconds (user + system) of process $1, 0 once it has gone.
cpu_seconds() {
  local f
  f=$(cat "/proc/$1/stat" 2>/dev/null) || { echo 0; return; }
  f=${f##*) }   # fields after the command name, which may hold spaces
  set -- $f     # $12 and $13 are utime and stime (fields 14 and 15 of proc(5))
  echo $(( (${12} + ${13}) / clk_tck ))
}

cmake -S "$here" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_COMPILER=/usr/bin/clang++ -DDRUMCAL_FUZZ=ON -DDRUMCAL_BUILD_TESTS=OFF >/dev/null
bt=()
for t in "${targets[@]}"; do bt+=(--target "fuzz_$t"); done
cmake --build "$build" -j "$jobs" "${bt[@]}"

seeds_of() {
  case $1 in
    scene) ls "$here"/experiments/study/*.toml "$here"/tests/data/scenes/*.toml ;;
    targets) ls "$here"/experiments/targets/*.toml "$here"/tests/data/targets/*.toml ;;
    fit_spec) ls "$here"/experiments/fits/*.toml "$here"/tests/data/fits/*.toml ;;
    study_spec) ls "$here"/experiments/studies/*.toml "$here"/tests/data/studies/*.toml ;;
    drum_header) ls "$here"/experiments/pept/*.toml "$here"/tests/data/pept/*.toml ;;
  esac
}

mkdir -p "$out/logs"
fuzz_one() {
  local t=$1 corpus crashes seeds log work rc execs cov n_crash found
  corpus="$out/corpus/$t"
  crashes="$out/crashes/$t"
  mkdir -p "$corpus" "$crashes"
  seeds=$(mktemp -d)
  for f in $(seeds_of "$t"); do cp "$f" "$seeds/"; done
  log="$out/logs/$t.log"
  work="$out/logs/$t.work"
  rm -rf "$work" && mkdir -p "$work"
  echo "fuzz.sh: fuzz_$t for ${secs} s (log $log)" >&2
  set +e
  # -max_len 8192 covers the largest seed; a case slower than TIMEOUT or above 2 GB counts as a
  # finding. Exit status non-zero on a finding.
  local common=(-max_len=8192 -timeout="$timeout_s" -report_slow_units="$timeout_s" -rss_limit_mb=2048 -artifact_prefix="$crashes/"
                -print_final_stats=1 -dict="$here/fuzz/drumcal.dict" "$corpus" "$seeds")
  local cpu=? stop=""
  if [ "$budget" = wall ]; then
    # -jobs=1: one fuzzing process (the machine is shared; libFuzzer then runs it as a child that
    # logs to fuzz-0.log in its working folder).
    (cd "$work" && nice -n "$niceness" "$build/fuzz/fuzz_$t" -max_total_time="$secs" -jobs=1 -workers=1 \
       "${common[@]}") >"$log.driver" 2>&1
    rc=$?
  else
    (cd "$work" && exec nice -n "$niceness" "$build/fuzz/fuzz_$t" -max_total_time="$wall_limit" \
       "${common[@]}") >"$log.driver" 2>&1 &
    local pid=$!
    stop="wall limit ${wall_limit} s: cpu budget not reached"
    while kill -0 "$pid" 2>/dev/null; do
      cpu=$(cpu_seconds "$pid")
      if [ "$cpu" -ge "$secs" ]; then stop="cpu budget spent"; kill -INT "$pid"; break; fi
      sleep 5
    done
    wait "$pid"
    rc=$?
    # 72 is libFuzzer's status for an interrupt; it is the normal end when the watcher sent it.
    [ "$stop" = "cpu budget spent" ] && [ "$rc" -eq 72 ] && rc=0
    [ "$rc" -ne 0 ] && [ "$stop" != "cpu budget spent" ] && stop="ended by the fuzzer"
  fi
  set -e
  rm -rf "$seeds"
  cat "$log.driver" "$work"/fuzz-*.log >"$log" 2>/dev/null || true
  rm -rf "$work" "$log.driver"
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || true)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || true)
  # slow-unit-* files are libFuzzer's notes of inputs slower than -report_slow_units, not findings.
  n_crash=$(find "$crashes" -type f ! -name 'slow-unit-*' | wc -l)
  found=0
  [ "$rc" -ne 0 ] || [ "$n_crash" -gt 0 ] && found=1
  if [ "$budget" = wall ]; then
    printf '%-12s %6s s  %10s execs  cov %6s  corpus %5s  exit %3s  findings %s' \
      "$t" "$secs" "${execs:-?}" "${cov:-?}" "$(ls "$corpus" | wc -l)" "$rc" "$n_crash" >"$out/logs/$t.summary"
  else
    printf '%-12s cpu %6s s of %6s s  %10s execs  cov %6s  corpus %5s  exit %3s  findings %s  (%s)' \
      "$t" "$cpu" "$secs" "${execs:-?}" "${cov:-?}" "$(ls "$corpus" | wc -l)" "$rc" "$n_crash" "$stop" \
      >"$out/logs/$t.summary"
    [ "$stop" = "cpu budget spent" ] || found=1
  fi
  echo "$found" >"$out/logs/$t.found"
}
for t in "${targets[@]}"; do
  rm -f "$out/logs/$t.summary" "$out/logs/$t.found"
  if [ "$parallel" = 1 ]; then fuzz_one "$t" & else fuzz_one "$t"; fi
done
wait
found=0
echo
echo "fuzz.sh summary (crashes in $out/crashes/<target>/, logs in $out/logs/):"
for t in "${targets[@]}"; do
  echo "  $(cat "$out/logs/$t.summary" 2>/dev/null || echo "$t: no summary (the run was interrupted)")"
  [ "$(cat "$out/logs/$t.found" 2>/dev/null || echo 1)" = 0 ] || found=1
done
exit $found
