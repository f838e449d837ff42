#!/usr/bin/env python3
"""Fidelity ladder (issue 4, point 5; a script for now, not yet `drumcal fidelity`): error in the
angle of repose (deg) and in the velocity profile (RMS, m/s) against wall time for cheaper and
dearer configurations of one scene and speed, against a reference run (the finest transient time
average), with the Pareto front marked.

    experiments/fidelity/run_ladder.py [--scene experiments/study/case06.toml] [--rpm 20]
        [--reference DIR]   (an existing `drumcal run` folder to use as the reference)
        [--out out/fidelity] [--jobs 2]

Writes OUT/ladder.csv, OUT/ladder.json (atomically) and OUT/ladder.png (gnuplot). Every rung is a
`drumcal run` with --set overrides; a failed rung is kept in the table with its reason.
"""
import argparse
import concurrent.futures as cf
import csv
import json
import math
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

RUNGS = [  # name, overrides
    ("10mm auto-steady 1/4 rev", ["numerics.cell_size_m=0.01", "numerics.auto_steady=true",
                                  "numerics.steady_window_revolutions=0.25"]),
    ("10mm auto-steady 1/2 rev", ["numerics.cell_size_m=0.01", "numerics.auto_steady=true"]),
    ("10mm 6 rev", ["numerics.cell_size_m=0.01"]),
    ("10mm 6 rev Theta transport", ["numerics.cell_size_m=0.01", "models.granular_temperature.model=transport"]),
    ("7.5mm auto-steady 1/4 rev", ["numerics.cell_size_m=0.0075", "numerics.auto_steady=true",
                                   "numerics.steady_window_revolutions=0.25"]),
    ("7.5mm 6 rev", ["numerics.cell_size_m=0.0075"]),
    ("5mm auto-steady 1/4 rev", ["numerics.cell_size_m=0.005", "numerics.auto_steady=true",
                                 "numerics.steady_window_revolutions=0.25"]),
    ("5mm 2 rev, last 1 averaged", ["numerics.cell_size_m=0.005", "numerics.revolutions=2",
                                    "numerics.average_revolutions=1"]),
]


def run(drumcal, scene, rpm, sets, out):
    cmd = [drumcal, "run", scene, "--quiet", "--out", out, "--set", f"operation.rpm={rpm}",
           "--set", "outputs.png=false", "--set", "outputs.vtk=false"]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, capture_output=True, text=True)
    with open(os.path.join(out, "result.json")) as f:
        return json.load(f)


def profile_rms(a, b):
    """RMS difference of two result.json profiles on the reference's r/R points (valid ones)."""
    pb = [(p["r_over_R"], p["u_t"]) for p in b["profile"] if p.get("valid", True)]
    pa = [(p["r_over_R"], p["u_t"]) for p in a["profile"] if p.get("valid", True)]
    if len(pa) < 2 or not pb:
        return None

    def interp(x):
        for (x0, y0), (x1, y1) in zip(pa, pa[1:]):
            if x0 <= x <= x1:
                return y0 + (y1 - y0) * (x - x0) / (x1 - x0) if x1 > x0 else y0
        return None
    d = [(interp(x) - y) for x, y in pb if interp(x) is not None]
    return math.sqrt(sum(v * v for v in d) / len(d)) if d else None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default=os.path.join(ROOT, "experiments", "study", "case06.toml"))
    ap.add_argument("--rpm", type=float, default=20.0)
    ap.add_argument("--reference", default=None, help="existing run folder (else: 5 mm, 6 revolutions)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "fidelity"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    if a.reference:
        with open(os.path.join(a.reference, "result.json")) as f:
            ref = json.load(f)
    else:
        ref = run(a.drumcal, a.scene, a.rpm, ["numerics.cell_size_m=0.005"], os.path.join(a.out, "reference"))
    if ref.get("status") != "ok":
        sys.exit(f"run_ladder.py: error: the reference run failed: {ref.get('reason')}")
    rows, t0 = [], time.time()
    with cf.ThreadPoolExecutor(max_workers=a.jobs) as ex:
        futs = {ex.submit(run, a.drumcal, a.scene, a.rpm, sets, os.path.join(a.out, f"rung{k}")): (k, name, sets)
                for k, (name, sets) in enumerate(RUNGS)}
        for n, fu in enumerate(cf.as_completed(futs), 1):
            k, name, sets = futs[fu]
            r = fu.result()
            ok = r.get("status") == "ok" and r.get("angle_of_repose_deg") is not None
            row = {"rung": name, "overrides": " ".join(sets), "status": r.get("status"),
                   "wall_time_s": r.get("wall_time_s"), "cells": r.get("cells"),
                   "angle_deg": r.get("angle_of_repose_deg"),
                   "angle_error_deg": abs(r["angle_of_repose_deg"] - ref["angle_of_repose_deg"]) if ok else None,
                   "profile_rms_m_s": profile_rms(r, ref) if ok else None,
                   "reason": r.get("reason", "") or r.get("steadiness", "")}
            rows.append(row)
            el = time.time() - t0
            print(f"run_ladder: {n}/{len(RUNGS)} ({name}: {row['status']}, {row['wall_time_s']:.1f} s); "
                  f"~{el / n * (len(RUNGS) - n):.0f} s left", file=sys.stderr, flush=True)
    # Pareto front: no other rung is at most as slow and at most as wrong in both errors
    good = [r for r in rows if r["angle_error_deg"] is not None and r["profile_rms_m_s"] is not None]
    for r in rows:
        r["pareto"] = r in good and not any(
            o is not r and o["wall_time_s"] <= r["wall_time_s"] and o["angle_error_deg"] <= r["angle_error_deg"]
            and o["profile_rms_m_s"] <= r["profile_rms_m_s"] and
            (o["wall_time_s"], o["angle_error_deg"], o["profile_rms_m_s"]) != (r["wall_time_s"], r["angle_error_deg"], r["profile_rms_m_s"])
            for o in good)
    rows.sort(key=lambda r: r["wall_time_s"] or 0)
    result = {"scene": a.scene, "rpm": a.rpm,
              "reference": {"angle_deg": ref["angle_of_repose_deg"], "wall_time_s": ref["wall_time_s"],
                            "cells": ref["cells"], "source": a.reference or "5 mm, 6 revolutions"},
              "rungs": rows}
    for name, text in [("ladder.json", json.dumps(result, indent=1))]:
        tmp = os.path.join(a.out, name + ".tmp")
        with open(tmp, "w") as f:
            f.write(text + "\n")
        os.replace(tmp, os.path.join(a.out, name))
    tmp = os.path.join(a.out, "ladder.csv.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, os.path.join(a.out, "ladder.csv"))
    dat = os.path.join(a.out, "ladder.dat")
    with open(dat, "w") as f:
        for r in good:
            f.write(f"{r['wall_time_s']} {r['angle_error_deg']} {r['profile_rms_m_s']} {1 if r['pareto'] else 0} \"{r['rung']}\"\n")
    gp = f'''set terminal pngcairo size 1100,520 noenhanced
set output "{os.path.join(a.out, 'ladder.png')}"
set multiplot layout 1,2 title "fidelity ladder vs reference ({result['reference']['source']}, angle {ref['angle_of_repose_deg']:.2f} deg); filled = Pareto front"
set logscale x; set xlabel "wall time [s]"; set grid
set ylabel "angle of repose error [deg]"
plot "{dat}" u 1:2 w p pt 6 ps 1.5 t "rung", "" u 1:($4>0?$2:1/0) w p pt 7 ps 1.5 t "Pareto", "" u 1:2:5 w labels offset 0,1 font ",7" notitle
set ylabel "profile RMS error [m/s]"
plot "{dat}" u 1:3 w p pt 6 ps 1.5 t "rung", "" u 1:($4>0?$3:1/0) w p pt 7 ps 1.5 t "Pareto", "" u 1:3:5 w labels offset 0,1 font ",7" notitle
unset multiplot
'''
    try:
        subprocess.run(["gnuplot"], input=gp, text=True, check=True, capture_output=True)
    except (OSError, subprocess.CalledProcessError) as e:
        print(f"run_ladder: warning: no PNG ({e})", file=sys.stderr)
    print("| rung | status | wall [s] | angle [deg] | angle error [deg] | profile RMS [m/s] | Pareto |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        f = lambda v, s: format(v, s) if isinstance(v, (int, float)) else "-"
        print(f"| {r['rung']} | {r['status']} | {f(r['wall_time_s'], '.1f')} | {f(r['angle_deg'], '.2f')} | "
              f"{f(r['angle_error_deg'], '.2f')} | {f(r['profile_rms_m_s'], '.4f')} | {'yes' if r['pareto'] else ''} |")


if __name__ == "__main__":
    main()
