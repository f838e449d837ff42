"""Output shared by the benchmark scripts of this folder."""
import json
import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CASE06 = os.path.join(ROOT, "experiments", "study", "case06.toml")


def print_and_write_json(result, path=None, indent=1):
    """Print `result` as JSON and, if `path` is given, write it there atomically (temporary file,
    then rename), so that an interrupted benchmark never leaves a half-written result."""
    text = json.dumps(result, indent=indent)
    print(text)
    if path:
        tmp = path + ".tmp"
        with open(tmp, "w") as f:
            f.write(text + "\n")
        os.replace(tmp, path)


def drumcal_run(drumcal, out, sets, start=None, scene=CASE06, extra=()):
    """`drumcal run SCENE --quiet --out OUT` without pictures or VTK files, with `--set` for each of
    `sets` and `--from START` if given. Returns result.json as a dict (a failed simulation's has
    status "failed" and its reason), or {"status": "failed", "reason": the end of stderr} when the
    run wrote none (bad input, a crash). `extra`: further arguments (e.g. --derivatives K)."""
    cmd = [drumcal, "run", scene, "--quiet", "--out", out, "--set", "outputs.png=false", "--set", "outputs.vtk=false"]
    for s in sets:
        cmd += ["--set", s]
    if start:
        cmd += ["--from", start]
    cmd += list(extra)
    p = subprocess.run(cmd, capture_output=True, text=True)
    path = os.path.join(out, "result.json")
    if not os.path.exists(path):
        return {"status": "failed", "reason": (p.stderr or p.stdout).strip()[-400:]}
    with open(path) as f:
        return json.load(f)
