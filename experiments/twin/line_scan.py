#!/usr/bin/env python3
"""Misfit of the slow drum twin along straight lines in parameter space (issue 5).

The slow twin (tests/slow/test_drum_twin_slow.cpp) stops short of its truth in k_lo (-2.3 % with
Ceres, -3.8 % with BOBYQA, session 5). This script asks whether that is the optimiser or the
model: it evaluates the twin's misfit, defined exactly as in tests/inverse/drum_twin.hpp, at
points on lines from a given point (e.g. where a fit stopped) to the truth, so a smooth, monotone
valley (the optimiser stopped early) can be told from a bumpy one (the model's noise hides the
last per cent).

  residuals per speed: angle (sim - target) / 0.5 deg; profile at r/R = 0.3 .. 0.9:
  (sim - target) / max(0.01 m/s, 0.05 |target|); misfit = 0.5 sum r^2.

Targets are the model's own outputs at the truth (so the misfit there is exactly 0).

    python3 experiments/twin/line_scan.py --from models.friction.k_lo=0.4883 \\
        --from wall.friction_angle_deg=34.744 --points 0,0.25,0.5,0.75,1 \\
        --out experiments/twin/results/line_scan.csv

Writes one CSV row per point (t = 0 at --from, 1 at the truth) and prints a markdown table.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

from twin_io import write_csv_atomic

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

# The slow twin of tests/slow/test_drum_twin_slow.cpp (scene, overrides, fidelity, truth).
SCENE = os.path.join(ROOT, "experiments", "study", "case06.toml")
MODEL_SETS = ["wall.collisional=true", "wall.frictional=true"]
FIDELITY_SETS = ["numerics.cell_size_m=0.01", "numerics.auto_steady=false",
                 "numerics.revolutions=2.0", "numerics.average_revolutions=0.5",
                 "numerics.stress_stabilisation=4", "numerics.wall_slip_extrapolation=true"]
TRUTH = {"models.friction.k_lo": 0.5, "wall.friction_angle_deg": 35.0}
R_OVER_R = [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]


def run_case(binary, point, rpm, extra_sets, tmp):
    out = os.path.join(tmp, "run")
    cmd = [binary, "run", SCENE, "--quiet", "--out", out]
    for s in MODEL_SETS + FIDELITY_SETS + extra_sets + [f"{k}={v!r}" for k, v in point.items()] + \
            [f"operation.rpm={rpm!r}"]:
        cmd += ["--set", s]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        return None, f"exit {p.returncode}: {p.stderr.strip()[-300:]}"
    with open(os.path.join(out, "result.json")) as f:
        r = json.load(f)
    if r.get("status") != "ok":
        return None, f"status {r.get('status')}: {r.get('reason')}"
    prof = {round(q["r_over_R"], 6): q["u_t"] for q in r["profile"] if q["valid"]}
    return {"angle": r["angle_of_repose_deg"], "profile": [prof.get(round(x, 6)) for x in R_OVER_R],
            "wall_time_s": r.get("wall_time_s")}, ""


def residuals(sim, target):
    res = [(sim["angle"] - target["angle"]) / 0.5]
    for u, ut in zip(sim["profile"], target["profile"]):
        if u is None or ut is None:
            raise ValueError("profile sample missing")
        res.append((u - ut) / max(0.01, 0.05 * abs(ut)))
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--from", dest="origin", action="append", default=[], metavar="KEY=VALUE",
                    help="the line's start (repeatable; keys not given start at the truth)")
    ap.add_argument("--points", default="0,0.25,0.5,0.75,1", help="comma-separated t (0 = --from, 1 = truth)")
    ap.add_argument("--speeds", default="42,65", help="comma-separated rpm (the slow twin's: 42,65)")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="extra scene override")
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    ap.add_argument("--out", required=True, help="CSV to write")
    a = ap.parse_args()
    origin = dict(TRUTH)
    for kv in a.origin:
        k, _, v = kv.partition("=")
        if k not in TRUTH or not v:
            sys.exit(f"line_scan: --from '{kv}': KEY must be one of {sorted(TRUTH)} and VALUE a number")
        origin[k] = float(v)
    ts = [float(t) for t in a.points.split(",")]
    speeds = [float(s) for s in a.speeds.split(",")]

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        target = {}
        for rpm in speeds:
            sim, why = run_case(a.drumcal, TRUTH, rpm, a.sets, tmp)
            if sim is None:
                sys.exit(f"line_scan: truth at {rpm:g} rpm failed: {why}")
            target[rpm] = sim
        for t in ts:
            point = {k: origin[k] + t * (TRUTH[k] - origin[k]) for k in TRUTH}
            row = {"t": t, **point}
            total, ok = 0.0, True
            for rpm in speeds:
                sim, why = run_case(a.drumcal, point, rpm, a.sets, tmp)
                if sim is None:
                    row[f"reason@{rpm:g}"] = why
                    ok = False
                    continue
                r = residuals(sim, target[rpm])
                part = 0.5 * sum(x * x for x in r)
                total += part
                row[f"angle_deg@{rpm:g}"] = sim["angle"]
                row[f"d_angle_deg@{rpm:g}"] = sim["angle"] - target[rpm]["angle"]
                row[f"misfit@{rpm:g}"] = part
            row["misfit"] = total if ok else float("nan")
            rows.append(row)
            print(f"t = {t:g}: " + ", ".join(f"{k} = {point[k]:.6g}" for k in TRUTH) +
                  f", misfit {row['misfit']:.6g}", flush=True)

    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    write_csv_atomic(a.out, rows, keys)

    print("\n| t | " + " | ".join(TRUTH) + " | " + " | ".join(f"d angle {s:g} rpm [deg]" for s in speeds) +
          " | misfit |")
    print("|" + " --- |" * (2 + len(TRUTH) + len(speeds)))
    for r in rows:
        print(f"| {r['t']:g} | " + " | ".join(f"{r[k]:.6g}" for k in TRUTH) + " | " +
              " | ".join(f"{r.get(f'd_angle_deg@{s:g}', float('nan')):+.4f}" for s in speeds) +
              f" | {r['misfit']:.4g} |")


if __name__ == "__main__":
    main()
