#!/usr/bin/env python3
"""Synthetic-twin targets for the drum forward model (issue 5, "What it must show").

Runs `drumcal run` at known ("true") parameters, one cold run per speed, with exactly the base
scene, model overrides and fidelity overrides of a twin fit spec, and writes a targets TOML in the
format of experiments/targets/ (read by inverse/targets.cpp). A fit of that spec against the file
must recover the true parameters: the forward model is deterministic (same inputs, bit-identical
outputs), so the misfit is exactly 0 at the truth.

    python3 experiments/twin/make_twin_targets.py --spec experiments/twin/twin_ceres.toml \
        --out experiments/twin/twin-targets.toml

The profile is taken at the model's own sample points (--r-over-R, default 0.3, 0.4, ..., 0.9), so
the engine's interpolation is exact at the truth. Sigmas are nominal (not the model's noise):
angle --angle-sigma deg, profile max(--profile-sigma, 5 % |u_t|).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import tomllib
from datetime import date

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

DEFAULT_TRUTH = {
    "models.friction.k_lo": 0.5,
    "models.friction.k_hi": 0.12,
    "wall.specularity": 0.1,
    "wall.friction_angle_deg": 35.0,
}


def git_commit():
    try:
        c = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True,
                           text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
        return c + (" (working tree with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def run_case(binary, scene, sets, rpm, out_dir):
    cmd = [binary, "run", scene, "--quiet", "--out", out_dir]
    for s in sets + [f"operation.rpm={rpm!r}"]:
        cmd += ["--set", s]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"make_twin_targets: drumcal run failed at {rpm} rpm (exit {p.returncode}):\n"
                 f"{' '.join(cmd)}\n{p.stdout}{p.stderr}")
    with open(os.path.join(out_dir, "result.json")) as f:
        return json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=os.path.join(HERE, "twin_ceres.toml"),
                    help="twin fit spec whose base scene, [model].overrides and [fidelity].overrides are used")
    ap.add_argument("--out", required=True, help="targets TOML to write")
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    ap.add_argument("--speeds", default="20,42,65")
    ap.add_argument("--truth", action="append", default=[], metavar="KEY=VALUE",
                    help="true parameter (repeatable; default k_lo 0.5, k_hi 0.12, phi 0.1, delta 35)")
    ap.add_argument("--r-over-R", default="0.3,0.4,0.5,0.6,0.7,0.8,0.9")
    ap.add_argument("--angle-sigma", type=float, default=0.5)
    ap.add_argument("--profile-sigma", type=float, default=0.01)
    a = ap.parse_args()

    with open(a.spec, "rb") as f:
        spec = tomllib.load(f)
    spec_dir = os.path.dirname(os.path.abspath(a.spec))
    if spec.get("model", {}).get("name", "drum") != "drum":
        sys.exit(f"make_twin_targets: {a.spec}: [model].name must be 'drum'")
    scene = os.path.normpath(os.path.join(spec_dir, spec["model"]["base_scene"]))
    sets = list(spec["model"].get("overrides", [])) + list(spec.get("fidelity", {}).get("overrides", []))
    truth = dict(DEFAULT_TRUTH)
    for kv in a.truth:
        k, _, v = kv.partition("=")
        if not k or not v:
            sys.exit(f"make_twin_targets: --truth '{kv}' must be KEY=VALUE")
        truth[k] = float(v)
    sets += [f"{k}={v!r}" for k, v in truth.items()]
    speeds = [float(s) for s in a.speeds.split(",")]
    r_points = [float(r) for r in a.r_over_R.split(",")]

    commit = git_commit()
    truth_text = ", ".join(f"{k} = {v:g}" for k, v in truth.items())
    lines = [
        "# SYNTHETIC-TWIN TARGETS FROM THE DRUM FORWARD MODEL (not data): drumcal run at known",
        "# parameters, cold start, at the fidelity of the twin spec. Written by",
        "# experiments/twin/make_twin_targets.py; a fit of experiments/twin/twin_*.toml must recover them.",
        "",
        "[provenance]",
        f'label = "synthetic twin, drumcal {commit}, true parameters {truth_text}"',
        f'source = "drumcal run {os.path.relpath(scene, ROOT)} --set {" --set ".join(sets)}"',
        f'how = "one cold run per speed ({", ".join(f"{s:g}" for s in speeds)} rpm) with the base scene, [model].overrides '
        f'and [fidelity].overrides of {os.path.relpath(os.path.abspath(a.spec), ROOT)}; angle of repose and u_t at the '
        f'model\'s own profile samples r/R = {a.r_over_R}, printed to 17 significant digits"',
        f'date = "{date.today().isoformat()}"',
        f'uncertainty_policy = "nominal: angle sigma {a.angle_sigma:g} deg; profile sigma max({a.profile_sigma:g} m/s, 0.05*|u_t|); '
        f'active layer sigma 2 mm"',
        "",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for rpm in speeds:
            r = run_case(a.drumcal, scene, sets, rpm, os.path.join(tmp, f"{rpm:g}"))
            if r.get("status") != "ok":
                sys.exit(f"make_twin_targets: {rpm:g} rpm: status {r.get('status')}: {r.get('reason')}")
            prof = {round(p["r_over_R"], 6): p["u_t"] for p in r["profile"] if p["valid"]}
            rows = []
            for rr in r_points:
                key = round(rr, 6)
                if key not in prof:
                    sys.exit(f"make_twin_targets: {rpm:g} rpm: r/R = {rr} is not a valid sample of the "
                             f"simulated profile (valid: {sorted(prof)})")
                u = prof[key]
                rows.append(f"  [{rr:.6f}, {u:.17g}, {max(a.profile_sigma, 0.05 * abs(u)):.6g}],")
            lines += [
                "[[speed]]",
                f"rpm = {rpm:g}.0" if rpm == int(rpm) else f"rpm = {rpm!r}",
                f"angle_of_repose_deg = {r['angle_of_repose_deg']:.17g}",
                f"angle_sigma_deg = {a.angle_sigma:g}",
                f"active_layer_m = {r['active_layer_thickness_m']:.17g}",
                "active_layer_sigma_m = 0.002",
                "profile = [", *rows, "]",
                f"# wall time {r['wall_time_s']:.2f} s, {r['steps']} steps, {r['cells']} cells",
                "",
            ]
            print(f"{rpm:g} rpm: angle {r['angle_of_repose_deg']:.4f} deg, {r['wall_time_s']:.2f} s", flush=True)
    out = os.path.abspath(a.out)
    fd, tmp_path = tempfile.mkstemp(dir=os.path.dirname(out), prefix=".twin-targets-")
    with os.fdopen(fd, "w") as f:
        f.write("\n".join(lines))
    os.replace(tmp_path, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
