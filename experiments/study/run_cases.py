#!/usr/bin/env python3
"""Run a chosen set of the study's cases and speeds with `drumcal run` and tabulate the angle of
repose and the active-layer thickness per case and speed (issue 3, point 5).

    experiments/study/run_cases.py --cases 05 06 --rpm 20 42 65 [--set key=value ...]
                                   [--jobs 2] [--out out/cases]

Each run writes its own folder OUT/caseNN_RPMrpm/ (result.json, profile.csv, VTK, PNG); the table
goes to OUT/cases.csv, OUT/cases.json and OUT/cases.md (markdown, for notes). A failed run is kept
in the table with its reason; the script goes on with the others and exits non-zero at the end if
any failed. Runs are independent processes, `--jobs` at a time (each drumcal run uses one core).
"""
import argparse
import concurrent.futures as cf
import csv
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def run_one(drumcal, case, rpm, sets, out_root):
    out = os.path.join(out_root, f"case{case}_{rpm:g}rpm")
    cmd = [drumcal, "run", os.path.join(ROOT, "experiments", "study", f"case{case}.toml"),
           "--set", f"operation.rpm={rpm}", "--out", out, "--quiet"]
    for s in sets:
        cmd += ["--set", s]
    t0 = time.time()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    row = {"case": case, "rpm": rpm, "exit": proc.returncode, "wall_s": round(time.time() - t0, 2)}
    try:
        with open(os.path.join(out, "result.json")) as f:
            r = json.load(f)
        row.update({
            "status": r.get("status"),
            "angle_of_repose_deg": r.get("angle_of_repose_deg"),
            "active_layer_thickness_m": r.get("active_layer_thickness_m"),
            "angle_history_deg": r.get("angle_history_deg"),
            "mass_error_rel": r.get("mass_error_rel"),
            "cells": r.get("cells"),
            "steps": r.get("steps"),
            "reason": r.get("reason", ""),
        })
    except (OSError, ValueError) as e:
        row.update({"status": "failed", "reason": f"no result.json ({e}); stderr: {proc.stderr[-300:]}"})
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=["05", "06"], help="case numbers 01..09")
    ap.add_argument("--rpm", nargs="+", type=float, default=[20, 42, 65])
    ap.add_argument("--set", dest="sets", action="append", default=[], help="scene override key=value")
    ap.add_argument("--jobs", type=int, default=max(1, (os.cpu_count() or 1)))
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "cases"))
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    a = ap.parse_args()
    cases = [c.zfill(2) for c in a.cases]
    for c in cases:
        if not os.path.exists(os.path.join(ROOT, "experiments", "study", f"case{c}.toml")):
            sys.exit(f"run_cases.py: error: no experiments/study/case{c}.toml (allowed: 01..09)")
    os.makedirs(a.out, exist_ok=True)
    jobs = [(c, r) for c in cases for r in a.rpm]
    rows, t0 = [], time.time()
    with cf.ThreadPoolExecutor(max_workers=a.jobs) as ex:
        futs = [ex.submit(run_one, a.drumcal, c, r, a.sets, a.out) for c, r in jobs]
        for k, fu in enumerate(cf.as_completed(futs), 1):
            row = fu.result()
            rows.append(row)
            el = time.time() - t0
            left = el / k * (len(jobs) - k)
            print(f"run_cases: {k}/{len(jobs)} done, case {row['case']} at {row['rpm']:g} rpm: {row['status']}"
                  f" ({row['wall_s']} s); {k / el * 60:.2f} runs/min, ~{left:.0f} s left", flush=True)
    rows.sort(key=lambda r: (r["case"], r["rpm"]))
    fields = ["case", "rpm", "status", "angle_of_repose_deg", "active_layer_thickness_m", "mass_error_rel",
              "cells", "steps", "wall_s", "reason"]
    tmp = os.path.join(a.out, "cases.csv.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, os.path.join(a.out, "cases.csv"))
    tmp = os.path.join(a.out, "cases.json.tmp")
    with open(tmp, "w") as f:
        json.dump({"overrides": a.sets, "runs": rows}, f, indent=1)
    os.replace(tmp, os.path.join(a.out, "cases.json"))

    def fmt(v, spec):
        return format(v, spec) if isinstance(v, (int, float)) else "-"
    lines = ["| case | rpm | status | angle of repose [deg] | active layer [mm] | per-revolution angles [deg] | wall [s] |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        hist = ", ".join(f"{x:.1f}" for x in (r.get("angle_history_deg") or []))
        al = r.get("active_layer_thickness_m")
        lines.append(f"| {r['case']} | {r['rpm']:g} | {r['status']} | {fmt(r.get('angle_of_repose_deg'), '.2f')} | "
                     f"{fmt(al * 1e3 if isinstance(al, float) else None, '.1f')} | {hist} | {r['wall_s']} |")
    tmp = os.path.join(a.out, "cases.md.tmp")
    with open(tmp, "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, os.path.join(a.out, "cases.md"))
    print("\n".join(lines))
    failed = [r for r in rows if r["status"] != "ok"]
    for r in failed:
        print(f"run_cases: case {r['case']} at {r['rpm']:g} rpm failed: {r['reason']}", file=sys.stderr)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
