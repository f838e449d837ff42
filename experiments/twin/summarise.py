#!/usr/bin/env python3
"""Tabulates drum-twin fits against the truth: recovered values, relative errors, evaluations,
forward solves, wall time, misfit, singular values.

    python3 experiments/twin/summarise.py --truth models.friction.k_lo=0.5 ... \
        --fit "Ceres LM, 4 parameters"=experiments/twin/results/ceres_4p/fit.json ... \
        --csv experiments/twin/results/summary.csv

Prints a markdown table (per fit and parameter) and a singular-value table; --csv writes one row
per fit and parameter.
"""
import argparse
import json
import os
import sys

from twin_io import write_csv_atomic

DEFAULT_TRUTH = {"models.friction.k_lo": 0.5, "models.friction.k_hi": 0.12, "wall.specularity": 0.1,
                 "wall.friction_angle_deg": 35.0}
SHORT = {"models.friction.k_lo": "k_lo [s]", "models.friction.k_hi": "k_hi [s]", "wall.specularity": "phi",
         "wall.friction_angle_deg": "delta [deg]"}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fit", action="append", required=True, metavar="LABEL=FIT_JSON")
    ap.add_argument("--truth", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--csv")
    a = ap.parse_args()
    truth = dict(DEFAULT_TRUTH)
    for kv in a.truth:
        k, _, v = kv.partition("=")
        truth[k] = float(v)
    rows, sv_lines = [], []
    for item in a.fit:
        label, _, path = item.rpartition("=")
        if not label or not os.path.isfile(path):
            sys.exit(f"summarise: --fit '{item}' must be LABEL=FIT_JSON with an existing file")
        with open(path) as f:
            j = json.load(f)
        counts = j.get("evaluation_counts", {})
        for p in j["parameters"]:
            t = truth[p["name"]]
            rows.append({
                "fit": label, "optimizer": j["optimizer"], "status": j["status"], "parameter": p["name"],
                "truth": t, "start": p["start"], "value": p["value"], "std": p["std"],
                "rel_error": (p["value"] - t) / t, "start_rel_error": (p["start"] - t) / t,
                "points": j["evaluations"], "forward_solves": counts.get("forward_solves"),
                "wall_time_s": j["wall_time_s"], "initial_misfit": j["initial_misfit"], "misfit": j["misfit"],
            })
        svs = j.get("singular_values") or []
        sv_lines.append(f"| {label} | " + ", ".join(f"{s['value']:.3g}" for s in svs) + " | " +
                        "; ".join(f"{s['ratio']:.2g}: {s['combination_text']}" for s in svs) + " |")
    print("| fit | status | parameter | truth | start | recovered | std | rel. error | points | solves | wall [s] | misfit (initial) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        std = "-" if r["std"] is None else f"{r['std']:.3g}"
        print(f"| {r['fit']} | {r['status']} | {SHORT.get(r['parameter'], r['parameter'])} | {r['truth']:g} | "
              f"{r['start']:g} | {r['value']:.4g} | {std} | {100 * r['rel_error']:+.2f} % | {r['points']} | "
              f"{r['forward_solves']} | {r['wall_time_s']:.0f} | {r['misfit']:.3g} ({r['initial_misfit']:.4g}) |")
    print("\n| fit | singular values | ratio to the largest: combination (scaled units) |\n| --- | --- | --- |")
    print("\n".join(sv_lines))
    if a.csv:
        write_csv_atomic(a.csv, rows, list(rows[0].keys()))


if __name__ == "__main__":
    main()
