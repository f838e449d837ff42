#!/usr/bin/env python3
"""Warm starts with fixed run lengths (issue 4), the route of the drum fits' fidelity
(experiments/fits/case06.toml): side by side in one run, per speed, at a parameter point P' that is
P with one parameter changed by 5 % (default k_lo x 1.05):

  reference   P' cold, --ref-revs revolutions; its settled value is the mean of the per-revolution
              angles from revolution --settled on, their standard deviation the noise of a
              1-revolution average (sigma_1)
  base        P cold, --cold-revs revolutions: the warm-start source
  cold        P' cold, --cold-revs revolutions, the last one averaged (the fits' cold route)
  cold_short  P' cold, the warm length: shows why a cold case needs the longer run
  warm_X      P' started (`drumcal run --from`) from base, X revolutions, the last one averaged,
              for each X of --warm-revs

    experiments/benchmarks/warm_fixed_bench.py [--rpm 20,42,65] [--cell 0.005] [--jobs 2]
        [--set KEY=VALUE]... [--change models.friction.k_lo=1.05] [--out FILE.json]

Prints JSON (and writes it to --out): per speed and route the wall time, steps, angle and its
difference from the reference in degrees and in units of sigma_1; per warm route the ratio of
the cold route's wall time and steps to its own (target of issue 4: >= 3 after a 5 % change),
and whether it is within 2 sigma_1 of the reference.
"""
import argparse
import concurrent.futures as cf
import json
import os
import statistics as st
import subprocess
import sys
import tempfile
import tomllib

from bench_io import drumcal_run, print_and_write_json

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENE = os.path.join(ROOT, "experiments", "study", "case06.toml")


def resolved_value(drumcal, sets, key):
    """The value of `key` in the resolved scene (`drumcal check` prints it as TOML), for the 5 % change."""
    cmd = [drumcal, "check", SCENE] + sum([["--set", s] for s in sets], [])
    node = tomllib.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            sys.exit(f"warm_fixed_bench: key {key} not found in the resolved scene")
        node = node[part]
    return float(node)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rpm", default="20,42,65")
    ap.add_argument("--cell", type=float, default=0.005)
    ap.add_argument("--ref-revs", type=float, default=8)
    ap.add_argument("--settled", type=int, default=3, help="first settled revolution (1-based)")
    ap.add_argument("--cold-revs", type=float, default=4)
    ap.add_argument("--warm-revs", default="1.5,1.25")
    ap.add_argument("--change", default="models.friction.k_lo=1.05", help="KEY=FACTOR")
    ap.add_argument("--set", action="append", default=[], help="parameter point P (scene overrides)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=None)
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    a = ap.parse_args()
    ch_key, ch_factor = a.change.split("=")
    warm_revs = [float(x) for x in a.warm_revs.split(",")]
    speeds = [float(x) for x in a.rpm.split(",")]
    fixed = [f"numerics.cell_size_m={a.cell}", "numerics.auto_steady=false", "numerics.average_revolutions=1.0"]
    out = {"benchmark": "warm_fixed_bench", "cell_size_m": a.cell, "point": a.set, "change": a.change,
           "ref_revolutions": a.ref_revs, "settled_from_revolution": a.settled,
           "cold_revolutions": a.cold_revs, "warm_revolutions": warm_revs, "speeds": []}
    with tempfile.TemporaryDirectory() as tmp, cf.ThreadPoolExecutor(max_workers=a.jobs) as pool:
        for rpm in speeds:
            p_sets = [f"operation.rpm={rpm:g}"] + a.set
            v = resolved_value(a.drumcal, p_sets, ch_key) * float(ch_factor)
            q_sets = p_sets + [f"{ch_key}={v!r}"]
            d = lambda n: os.path.join(tmp, f"{rpm:g}-{n}")
            futs = {
                "reference": pool.submit(drumcal_run, a.drumcal, d("reference"), fixed + q_sets + [f"numerics.revolutions={a.ref_revs}"]),
                "base": pool.submit(drumcal_run, a.drumcal, d("base"), fixed + p_sets + [f"numerics.revolutions={a.cold_revs}"]),
            }
            base = futs["base"].result()
            futs["cold"] = pool.submit(drumcal_run, a.drumcal, d("cold"), fixed + q_sets + [f"numerics.revolutions={a.cold_revs}"])
            futs["cold_short"] = pool.submit(drumcal_run, a.drumcal, d("cold_short"), fixed + q_sets + [f"numerics.revolutions={warm_revs[0]}"])
            for w in warm_revs:
                futs[f"warm_{w:g}"] = pool.submit(drumcal_run, a.drumcal, d(f"warm_{w:g}"),
                                                  fixed + q_sets + [f"numerics.revolutions={w}"],
                                                  d("base") if base.get("status") == "ok" else None)
            res = {k: f.result() for k, f in futs.items()}
            ref = res["reference"]
            row = {"rpm": rpm, "changed_value": v, "routes": {}}
            hist = ref.get("angle_history_deg", [])
            settled = hist[a.settled - 1:]
            if ref.get("status") == "ok" and len(settled) >= 2:
                row["reference_deg"] = st.mean(settled)
                row["sigma_1_deg"] = st.stdev(settled)
                row["reference_per_revolution_deg"] = hist
            for k, r in res.items():
                e = {"status": r.get("status"), "wall_time_s": r.get("wall_time_s"), "steps": r.get("steps"),
                     "angle_deg": r.get("angle_of_repose_deg"), "reason": r.get("reason", "")}
                if "reference_deg" in row and e["angle_deg"] is not None:
                    e["error_deg"] = e["angle_deg"] - row["reference_deg"]
                    e["error_sigma_1"] = e["error_deg"] / row["sigma_1_deg"] if row["sigma_1_deg"] > 0 else None
                row["routes"][k] = e
            cold = row["routes"]["cold"]
            for w in warm_revs:
                e = row["routes"][f"warm_{w:g}"]
                if cold.get("wall_time_s") and e.get("wall_time_s"):
                    e["cold_over_warm_wall"] = cold["wall_time_s"] / e["wall_time_s"]
                    e["cold_over_warm_steps"] = cold["steps"] / e["steps"]
                if e.get("error_sigma_1") is not None:
                    e["within_2_sigma_1"] = abs(e["error_sigma_1"]) <= 2
            out["speeds"].append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
    print_and_write_json(out, a.out, indent=1)


if __name__ == "__main__":
    main()
