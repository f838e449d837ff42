#!/usr/bin/env python3
"""Steady mode against the transient time average on the same grid (issue 4, first item of "What
it must show"): for each study case and speed, `drumcal fidelity` runs the reference (the scene as
it is: 5 mm, 6 revolutions, the last 3 averaged) and one rung, `numerics.mode=steady`, on the same
grid, and this script gathers the rows:

  angle_diff_deg     |steady - transient| angle of repose; criterion <= 0.3 deg
  profile_rms_rel    profile RMS difference / the reference profile's peak |u_t|; criterion <= 5 %
  steady_mode        what the steady run really did (result.json `mode`: "steady" if KINSOL
                     converged, "transient" if it fell back to transient averaging) and why
  wall_ratio         reference wall time / steady-route wall time

    experiments/benchmarks/steady_vs_transient.py [--cases 05 06] [--rpm 20 42 65] [--jobs 1]
        [--set KEY=VALUE ...] [--work DIR] [--out FILE.json]

Prints JSON and writes FILE.json and FILE.csv (atomically). Each case/speed keeps its ladder
folder under --work (default out/steady_vs_transient/), and a re-run resumes the finished runs
(`drumcal fidelity --resume`).
"""
import argparse
import csv
import io
import json
import os
import subprocess
import sys
import time

from bench_io import print_and_write_json

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

ANGLE_TOL_DEG = 0.3  # issue 4
PROFILE_TOL_REL = 0.05  # issue 4: of the profile's peak magnitude


def peak_speed(profile_csv):
    peak = 0.0
    with open(profile_csv) as f:
        for row in csv.DictReader(f):
            if row["valid"] == "1":
                peak = max(peak, abs(float(row["u_t_m_s"])))
    return peak


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=["05", "06"])
    ap.add_argument("--rpm", nargs="+", type=float, default=[20, 42, 65])
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time inside each ladder")
    ap.add_argument("--set", action="append", default=[], help="scene override for both runs (repeatable)")
    ap.add_argument("--work", default=os.path.join("out", "steady_vs_transient"))
    ap.add_argument("--out", default=None, help="FILE.json (and FILE.csv)")
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    a = ap.parse_args()

    rows = []
    total = len(a.cases) * len(a.rpm)
    t_start = time.time()
    for case in a.cases:
        scene = os.path.join(ROOT, "experiments", "study", f"case{case}.toml")
        for rpm in a.rpm:
            out = os.path.join(a.work, f"case{case}_{rpm:g}rpm")
            cmd = [a.drumcal, "fidelity", scene, "--rpm", f"{rpm:g}", "--rung", "steady: numerics.mode=steady",
                   "--jobs", str(a.jobs), "--quiet", "--resume", "--out", out,
                   "--set", "outputs.png=false", "--set", "outputs.vtk=false"]
            for s in a.set:
                cmd += ["--set", s]
            done = len(rows)
            el = time.time() - t_start
            left = el / done * (total - done) if done else float("nan")
            print(f"[{done}/{total}] case {case} {rpm:g} rpm  elapsed {el:.0f} s, about {left:.0f} s left",
                  file=sys.stderr, flush=True)
            p = subprocess.run(cmd, capture_output=True, text=True)
            lj = os.path.join(out, "ladder.json")
            if p.returncode != 0 or not os.path.exists(lj):
                rows.append({"case": case, "rpm": rpm, "status": "failed",
                             "reason": (p.stderr or p.stdout).strip()[-400:]})
                continue
            with open(lj) as f:
                lad = json.load(f)
            ref = next(r for r in lad["rungs"] if r["role"] == "reference")
            st = next(r for r in lad["rungs"] if r["rung"] == "steady")
            row = {"case": case, "rpm": rpm, "status": st["status"], "reason": st["reason"],
                   "cells": ref["cells"],
                   "transient_angle_deg": ref["angle_of_repose_deg"],
                   "transient_wall_s": ref["wall_time_s"],
                   "steady_angle_deg": st.get("angle_of_repose_deg"),
                   "steady_wall_s": st.get("wall_time_s"),
                   "steady_mode": st.get("mode"), "steady_mode_reason": st.get("mode_reason")}
            if st["status"] == "ok":
                peak = peak_speed(os.path.join(ref["output_dir"], "profile.csv"))
                row["profile_peak_m_s"] = peak
                row["angle_diff_deg"] = st["angle_error_deg"]
                row["profile_rms_m_s"] = st["profile_rms_m_s"]
                row["profile_rms_rel"] = st["profile_rms_m_s"] / peak if peak > 0 else None
                row["wall_ratio"] = ref["wall_time_s"] / st["wall_time_s"]
                row["angle_ok"] = st["angle_error_deg"] <= ANGLE_TOL_DEG
                row["profile_ok"] = row["profile_rms_rel"] is not None and row["profile_rms_rel"] <= PROFILE_TOL_REL
            rows.append(row)

    result = {"benchmark": "steady_vs_transient", "criteria": {"angle_diff_deg": ANGLE_TOL_DEG,
                                                             "profile_rms_rel": PROFILE_TOL_REL},
              "overrides": a.set, "wall_time_s": time.time() - t_start, "rows": rows}
    print_and_write_json(result, a.out)
    if a.out:
        cols = ["case", "rpm", "status", "cells", "transient_angle_deg", "steady_angle_deg", "angle_diff_deg",
                "profile_peak_m_s", "profile_rms_m_s", "profile_rms_rel", "angle_ok", "profile_ok",
                "transient_wall_s", "steady_wall_s", "wall_ratio", "steady_mode", "steady_mode_reason", "reason"]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)
        path = os.path.splitext(a.out)[0] + ".csv"
        with open(path + ".tmp", "w") as f:
            f.write(buf.getvalue())
        os.replace(path + ".tmp", path)
    return 0 if all(r["status"] == "ok" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
