#!/usr/bin/env python3
"""The cost of the exact output derivatives of a steady evaluation (issue 23, docs/sensitivities.md)
against an evaluation without them and against central differences, side by side in one run: the
machine is shared, so compare the medians' ratios, not absolute times.

One cold coupled steady run of case 06 (algebraic Theta, the coupled route's smooth forms) gives
the warm start. The evaluated point is that one with models.friction.k_hi x 1.01 (a fit's next
point). Per repeat, in rotating order:

  plain     `drumcal run --from COLD` at the point
  exact     the same with `--derivatives` of the 4 fitted keys (k_lo, k_hi, phi, delta)
  central   the 2n + 1 = 9 runs of a central-difference Jacobian: the point and each key at
            (1 +- h) times its value, every run warm-started from COLD

Each run's cost is result.json's wall_time_s (the solver, and the derivatives when asked; the
process start and the file output are left out, the same for all three). Every run is its own
process, so every exact run also builds the grid's lattice resampling, which a fit (one process)
builds once: the ratio is also given without it. The exact derivatives
are also compared with the central ones (relative difference of d angle / d key).

    experiments/benchmarks/sensitivity_bench.py [--cell 0.01] [--rpm 20] [--repeats 5] [--h 1e-3]
        [--set KEY=VALUE ...] [--out FILE.json]
"""
import argparse
import os
import statistics
import sys
import tempfile

from bench_io import drumcal_run, print_and_write_json

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
COUPLED = ["models.granular_temperature.model=algebraic", "models.friction.blend_width=0.01",
           "numerics.regularisation.theta_dilute_blend=1", "numerics.initial_bed=lithostatic",
           "numerics.mode=steady", "numerics.step=coupled", "wall.collisional=true", "wall.frictional=true"]
KEYS = {"models.friction.k_lo": 0.35, "models.friction.k_hi": 0.2, "wall.specularity": 0.015,
        "wall.friction_angle_deg": 30.0}


def checked(r, what):
    if r.get("status") != "ok" or r.get("mode") != "steady" or not r.get("coupled_step", {}).get("converged"):
        sys.exit("sensitivity_bench: %s did not reach a coupled steady state: %s" %
                 (what, r.get("reason") or r.get("mode_reason")))
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cell", type=float, default=0.01)
    ap.add_argument("--rpm", type=float, default=20)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--h", type=float, default=1e-3, help="relative half-step of the central differences")
    ap.add_argument("--set", action="append", default=[], help="further scene overrides")
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    ap.add_argument("--out", help="also write the JSON here")
    a = ap.parse_args()
    base = COUPLED + ["numerics.cell_size_m=%g" % a.cell, "operation.rpm=%g" % a.rpm] + a.set
    base += ["%s=%r" % (k, v) for k, v in KEYS.items()]
    point = dict(KEYS)
    point["models.friction.k_hi"] *= 1.01
    with tempfile.TemporaryDirectory() as tmp:
        cold_dir = os.path.join(tmp, "cold")
        cold = checked(drumcal_run(a.drumcal, cold_dir, base), "the cold run")
        sets = lambda p: base + ["%s=%r" % (k, v) for k, v in p.items()]
        runs = {"plain": [], "exact": [], "central": []}
        once = []  # the exact runs' one-off lattice resampler (built once per process and grid)
        exact_d, central_d = None, None
        order = ["plain", "exact", "central"]
        for rep in range(a.repeats):
            for kind in order[rep % 3:] + order[:rep % 3]:
                out = os.path.join(tmp, "%s_%d" % (kind, rep))
                if kind == "plain":
                    r = checked(drumcal_run(a.drumcal, out, sets(point), cold_dir), "plain")
                    runs[kind].append(r["wall_time_s"])
                elif kind == "exact":
                    r = checked(drumcal_run(a.drumcal, out, sets(point), cold_dir,
                                            extra=["--derivatives", ",".join(KEYS)]), "exact")
                    d = r["derivatives"]
                    if not d["ok"]:
                        sys.exit("sensitivity_bench: no derivatives: %s" % d.get("reason"))
                    runs[kind].append(r["wall_time_s"])
                    once.append(d["time_s"].get("lattice_resampler_once_per_grid_and_process", 0.0))
                    exact_d = dict(zip(d["keys"], d["angle_of_repose_deg"]["d_by_key"]))
                    exact_time = d["time_s"]
                else:
                    total = checked(drumcal_run(a.drumcal, out + "_c", sets(point), cold_dir), "central")["wall_time_s"]
                    central_d = {}
                    for k in KEYS:
                        ang = []
                        for sgn in (1, -1):
                            p = dict(point)
                            p[k] *= 1 + sgn * a.h
                            r = checked(drumcal_run(a.drumcal, out + "_%s_%d" % (k, sgn), sets(p), cold_dir), "central")
                            total += r["wall_time_s"]
                            ang.append(r["angle_of_repose_deg"])
                        central_d[k] = (ang[0] - ang[1]) / (2 * a.h * point[k])
                    runs[kind].append(total)
        med = {k: statistics.median(v) for k, v in runs.items()}
        agreement = {k: abs(exact_d[k] - central_d[k]) / max(abs(central_d[k]), 1e-300) for k in KEYS}
        result = {
            "benchmark": "sensitivity_bench", "cell_size_m": a.cell, "rpm": a.rpm, "repeats": a.repeats,
            "central_relative_step": a.h, "cells": cold["cells"], "cold_wall_s": cold["wall_time_s"],
            "runs_wall_s": runs, "median_wall_s": med,
            "ratio_exact_over_plain": med["exact"] / med["plain"],
            # In a fit (one process) the resampler is built at the first evaluation only; each CLI
            # run here is its own process, so every exact run pays it.
            "lattice_resampler_once_s_median": statistics.median(once),
            "ratio_exact_over_plain_without_the_one_off_resampler":
                (med["exact"] - statistics.median(once)) / med["plain"],
            "ratio_central_over_plain": med["central"] / med["plain"],
            "ratio_central_over_exact": med["central"] / med["exact"],
            "exact_derivative_time_s": exact_time,
            "d_angle_exact": exact_d, "d_angle_central": central_d,
            "d_angle_relative_difference": agreement,
        }
    print_and_write_json(result, a.out)


if __name__ == "__main__":
    main()
