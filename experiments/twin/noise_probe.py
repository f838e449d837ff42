#!/usr/bin/env python3
"""Noise floor of the drum forward model at the twin's fidelity (cold starts, fixed-length run).

Per speed, at the true parameters of the twin:
  1. determinism: the same inputs twice, outputs compared bit for bit;
  2. truth against truth*(1+1e-3), one parameter at a time: angle and profile changes;
  3. noise: --samples runs with wall.specularity*(1 + i*1e-12) (changes far below any physical
     effect): standard deviation and range of the angle and of each profile point;
  4. signal: central changes over +-h of each scaled range, h = the spec's fd_step (else its
     covariance_fd_step, else 0.05), or each of --steps h1,h2,...;
  5. with --revolutions R1,R2,...: run length at the truth, numerics.revolutions = R (the spec's
     average_revolutions kept) against the spec's own run length (or --set's): angle and profile changes.

    python3 experiments/twin/noise_probe.py --spec experiments/twin/twin_ceres.toml \
        --out experiments/twin/results/noise.csv
    python3 experiments/twin/noise_probe.py --spec experiments/twin/twin_ceres_stab4.toml \
        --set numerics.revolutions=1.0 --steps 0.01,0.05 --revolutions 1.5,2,3 \
        --out experiments/twin/results/noise_stab4.csv

Writes one CSV row per (speed, test, parameter) and prints a markdown table.
"""
import argparse
import json
import math
import os
import statistics as st
import subprocess
import sys
import tempfile
import tomllib

from twin_io import write_csv_atomic

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
TRUTH = {"models.friction.k_lo": 0.5, "models.friction.k_hi": 0.12, "wall.specularity": 0.1,
         "wall.friction_angle_deg": 35.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=os.path.join(HERE, "twin_ceres.toml"))
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    ap.add_argument("--speeds", default="20,42,65")
    ap.add_argument("--samples", type=int, default=6)
    ap.add_argument("--steps", help="comma-separated scaled half-steps of the signal test (default: the spec's fd_step)")
    ap.add_argument("--revolutions", help="comma-separated numerics.revolutions for the run-length test (default: none)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="sets",
                    help="extra scene override after the spec's (repeatable), e.g. numerics.revolutions=1.0")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    with open(a.spec, "rb") as f:
        spec = tomllib.load(f)
    sdir = os.path.dirname(os.path.abspath(a.spec))
    scene = os.path.normpath(os.path.join(sdir, spec["model"]["base_scene"]))
    base_sets = list(spec["model"].get("overrides", [])) + list(spec["fidelity"].get("overrides", [])) + a.sets
    par = {p["key"]: p for p in spec["parameter"]}
    h = float(spec["optimizer"].get("fd_step", spec["optimizer"].get("covariance_fd_step", 0.05)))
    steps = [float(x) for x in a.steps.split(",")] if a.steps else [h]
    revs = [float(x) for x in a.revolutions.split(",")] if a.revolutions else []
    tmp = tempfile.mkdtemp(prefix="twin-noise-")

    def run(rpm, params, extra=()):
        cmd = [a.drumcal, "run", scene, "--quiet", "--out", tmp]
        for s in base_sets + list(extra) + [f"{k}={v!r}" for k, v in params.items()] + [f"operation.rpm={rpm!r}"]:
            cmd += ["--set", s]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit(f"noise_probe: {' '.join(cmd)} failed:\n{p.stdout}{p.stderr}")
        with open(os.path.join(tmp, "result.json")) as f:
            r = json.load(f)
        return r["angle_of_repose_deg"], {q["r_over_R"]: q["u_t"] for q in r["profile"] if q["valid"]}, r["wall_time_s"]

    def shift(key, du):
        p = par[key]
        lo, hi = p["bounds"]
        x = TRUTH[key]
        return x * math.exp(du * math.log(hi / lo)) if p.get("scale") == "log" else x + du * (hi - lo)

    def dprof(p, q):
        common = [r for r in p if r in q]
        return max(abs(p[r] - q[r]) for r in common), math.sqrt(sum((p[r] - q[r]) ** 2 for r in common) / len(common))

    rows = []
    for rpm in [float(s) for s in a.speeds.split(",")]:
        a0, p0, w0 = run(rpm, TRUTH)
        a1, p1, _ = run(rpm, TRUTH)
        dmax, _ = dprof(p0, p1)
        rows.append(dict(rpm=rpm, test="repeat at truth", parameter="", d_angle_deg=a1 - a0, d_profile_max=dmax,
                         d_profile_rms="", note=f"wall {w0:.2f} s; bit-identical: {a0 == a1 and p0 == p1}"))
        for k in TRUTH:
            q = dict(TRUTH)
            q[k] = TRUTH[k] * (1 + 1e-3)
            ak, pk, _ = run(rpm, q)
            dmax, drms = dprof(p0, pk)
            rows.append(dict(rpm=rpm, test="truth*(1+1e-3)", parameter=k, d_angle_deg=ak - a0, d_profile_max=dmax,
                             d_profile_rms=drms, note=""))
        angles, profs = [], []
        for i in range(1, a.samples + 1):
            q = dict(TRUTH)
            q["wall.specularity"] = TRUTH["wall.specularity"] * (1 + i * 1e-12)
            ai, pi, _ = run(rpm, q)
            angles.append(ai)
            profs.append(pi)
        common = [r for r in p0 if all(r in p for p in profs)]
        sds = [st.stdev([p[r] for p in profs]) for r in common]
        rows.append(dict(rpm=rpm, test=f"noise ({a.samples} runs, phi*(1+i*1e-12))", parameter="wall.specularity",
                         d_angle_deg=st.stdev(angles), d_profile_max=max(sds),
                         d_profile_rms=math.sqrt(sum(s * s for s in sds) / len(sds)),
                         note=f"angle sd (d_angle_deg) and range {max(angles) - min(angles):.3f} deg; profile sd max and rms"))
        for hs in steps:
            for k in TRUTH:
                qm, qp = dict(TRUTH), dict(TRUTH)
                qm[k], qp[k] = shift(k, -hs), shift(k, hs)
                am, pm, _ = run(rpm, qm)
                apl, ppl, _ = run(rpm, qp)
                dmax, drms = dprof(pm, ppl)
                rows.append(dict(rpm=rpm, test=f"signal +-{hs:g} scaled", parameter=k, d_angle_deg=apl - am,
                                 d_profile_max=dmax, d_profile_rms=drms, note=f"{k} {qm[k]:.4g} .. {qp[k]:.4g}"))
        for R in revs:
            ar, pr, wr = run(rpm, TRUTH, [f"numerics.revolutions={R!r}"])
            dmax, drms = dprof(p0, pr)
            rows.append(dict(rpm=rpm, test=f"{R:g} rev against the spec's length", parameter="", d_angle_deg=ar - a0,
                             d_profile_max=dmax, d_profile_rms=drms,
                             note=f"angle {ar:.4f} vs {a0:.4f} deg; wall {wr:.2f} s"))
        print(f"{rpm:g} rpm done", file=sys.stderr, flush=True)
    write_csv_atomic(a.out, rows, list(rows[0].keys()))
    print("| rpm | test | parameter | angle [deg] | profile max [m/s] | profile rms [m/s] | note |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        rms = r["d_profile_rms"]
        print(f"| {r['rpm']:g} | {r['test']} | {r['parameter']} | {r['d_angle_deg']:+.3g} | {r['d_profile_max']:.2g} | "
              f"{'' if rms == '' else f'{rms:.2g}'} | {r['note']} |")


if __name__ == "__main__":
    main()
