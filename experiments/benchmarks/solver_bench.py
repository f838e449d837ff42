#!/usr/bin/env python3
"""Solver benchmark (issue 3): wall time per simulated second of the transient two-fluid solver
at the 10 mm and 5 mm grids on one core, and the time per step broken down by phase.

    experiments/benchmarks/solver_bench.py [--sim-time 0.5] [--repeats 3] [--out FILE.json]

Runs case 06 at 20 rpm from the flat bed for --sim-time seconds (after a short warm-up run that is
discarded), the grids interleaved (10, 5, 10, 5, ...) so that both see the same machine load; each
drumcal process is single-threaded. Prints JSON: per grid the median over repeats of wall time
per simulated second, per step and per phase (closures, momentum, pressure, alpha = each sub-step's
assembly + factorisation + solve), the projected wall time of one revolution at 20 rpm (3 s
simulated), and the 5 mm / 10 mm ratio (the in-run baseline: compare ratios, not absolute times, on
a shared machine). Target of issue 3: one revolution on the 5 mm grid in under 30 s.

With --lu-baseline each grid also runs with numerics.lu_refactorisation=false (a pivot search at
every sparse LU, as before 2026-12-18), interleaved with the default runs, and the JSON gains per
grid the ratio of the medians (baseline / default) and whether both gave the same angle of repose.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

from bench_io import print_and_write_json

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def one_run(drumcal, cell, sim_time, out, extra=()):
    cmd = [drumcal, "run", os.path.join(ROOT, "experiments", "study", "case06.toml"), "--quiet", "--out", out,
           "--set", f"numerics.cell_size_m={cell}", "--set", f"numerics.end_time_s={sim_time}",
           "--set", "numerics.average_revolutions=0.01", "--set", "outputs.png=false", "--set", "outputs.vtk=false"]
    for kv in extra:
        cmd += ["--set", kv]
    p = subprocess.run(cmd, capture_output=True, text=True)
    with open(os.path.join(out, "result.json")) as f:
        r = json.load(f)
    if r["status"] != "ok":
        sys.exit(f"solver_bench: run at {cell} m failed: {r.get('reason')}")
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim-time", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=None, help="also write the JSON here")
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    ap.add_argument("--lu-baseline", action="store_true",
                    help="also run each grid with numerics.lu_refactorisation=false, interleaved")
    a = ap.parse_args()
    grids = {"10mm": 0.01, "5mm": 0.005}
    routes = {"default": ()}
    if a.lu_baseline:
        routes["lu_pivot_search"] = ("numerics.lu_refactorisation=false",)
    runs = {(g, rt): [] for g in grids for rt in routes}
    with tempfile.TemporaryDirectory() as tmp:
        one_run(a.drumcal, 0.01, 0.05, os.path.join(tmp, "warmup"))
        for k in range(a.repeats):
            for g, cell in grids.items():
                for rt, extra in routes.items():
                    r = one_run(a.drumcal, cell, a.sim_time, os.path.join(tmp, f"{g}_{rt}_{k}"), extra)
                    runs[(g, rt)].append(r)
                    print(f"solver_bench: {g} {rt} repeat {k + 1}/{a.repeats}: {r['wall_time_s']:.2f} s wall for "
                          f"{r['simulated_time_s']:.3g} s simulated", file=sys.stderr, flush=True)
    res = {"case": "case06, 20 rpm, flat-bed start", "sim_time_s": a.sim_time, "repeats": a.repeats, "grids": {}}
    for (g, rt), rs in runs.items():
        med = lambda f: statistics.median(f(r) for r in rs)
        steps = med(lambda r: r["steps"])
        per_sim = med(lambda r: r["wall_time_s"] / r["simulated_time_s"])
        phases = {}
        for ph in ["closures", "momentum", "pressure", "alpha", "assembly", "factorisation", "solve"]:
            phases[ph + "_ms_per_step"] = med(lambda r: 1e3 * r["phase_times_s"].get(ph, 0.0) / r["steps"])
        entry = {
            "cells": rs[0]["cells"],
            "steps": steps,
            "outer_iterations_per_step": med(lambda r: r["picard_iterations"] / r["steps"]),
            "wall_s_per_simulated_s": per_sim,
            "wall_ms_per_step": med(lambda r: 1e3 * r["wall_time_s"] / r["steps"]),
            "projected_wall_s_per_revolution_20rpm": 3.0 * per_sim,
            "phases": phases,
            "wall_s_all_repeats": [r["wall_time_s"] for r in rs],
            "angle_of_repose_deg": [r.get("angle_of_repose_deg") for r in rs],
        }
        if rt == "default":
            res["grids"][g] = entry
        else:
            res.setdefault("baselines", {}).setdefault(g, {})[rt] = entry
    for g, bl in res.get("baselines", {}).items():
        for rt, entry in bl.items():
            entry["ratio_wall_baseline_over_default"] = (entry["wall_s_per_simulated_s"] /
                                                        res["grids"][g]["wall_s_per_simulated_s"])
            entry["same_angle_as_default"] = entry["angle_of_repose_deg"] == res["grids"][g]["angle_of_repose_deg"]
    res["ratio_5mm_over_10mm"] = res["grids"]["5mm"]["wall_s_per_simulated_s"] / res["grids"]["10mm"]["wall_s_per_simulated_s"]
    res["target_5mm_revolution_under_30_s"] = res["grids"]["5mm"]["projected_wall_s_per_revolution_20rpm"] < 30.0
    print_and_write_json(res, a.out, indent=1)


if __name__ == "__main__":
    main()
