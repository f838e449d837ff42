#!/usr/bin/env python3
"""kill -9 at random moments of `drumcal run`, `fit`, `ensemble` and `targets`.

The ensemble runs on one process and, when mpirun is installed, under `mpirun -np 2` (the kill
goes to mpirun's process group; the ranks, in groups of their own, get SIGTERM when mpirun dies).

Each scenario writes into its own output (a folder; for `targets` a TOML file with a JSON
beside it). After every SIGKILL the output is checked:

* folder commands (run, fit, ensemble): the folder is absent only if no complete run was ever
  in it; otherwise it holds manifest.json, every file the manifest lists exists with the listed
  size, and no file is there that the manifest does not list (except the names it declares
  unlisted: the ensemble's append-only journal). An ensemble folder without a manifest may hold
  only its journal (a run under way, resumable). The manifest is either the previous complete
  run's (unchanged) or a new one; a run folder with status "failed" holds its result.json with
  status failed and no state.json.
* beside the folder only clearly named temporaries `<name>.tmp-<pid>` (or `-old`) of processes
  that no longer run are allowed, and the next un-killed run must remove them.
* targets: the TOML is absent (only if it never existed), the previous content or a whole new
  file that parses (TOML: tomllib when present, else a [[speed]] check); the details file it
  names (provenance.details) exists, parses and has the sha256 it records (provenance.
  details_sha256), else the pair mixes two runs (column "pairs mixed", a violation); no stray
  `.tmp.` file and no details file that the TOML does not name survives the next run (details
  files left by a kill before the TOML's commit are counted in "temporaries seen").

Prints a table, writes JSON (--json), exits 1 on any violation. Standard library only.

Usage: experiments/reliability/kill_test.py [--drumcal build/drumcal] [--kills 60] [--seed 1]
       [--json out/reliability/kill_test.json] [--work DIR] [--tracers FILE]
       [--scenarios run,fit,ensemble,ensemble_mpi2,targets]
"""
import argparse
import hashlib
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

RUN_SHORT = ["--set", "numerics.cell_size_m=0.01", "--set", "numerics.end_time_s=0.01",
             "--set", "numerics.average_revolutions=0.001",
             "--set", "numerics.regularisation.theta_min_m2s2=1e-4",
             "--set", "numerics.regularisation.g0_alpha_ratio=0.999"]
# The diverging run of tests/regression/test_run_cli.cpp (status failed at t ~ 0.026 s).
RUN_FAILING = ["--set", "numerics.cell_size_m=0.01", "--set", "numerics.end_time_s=0.2",
               "--set", "numerics.average_revolutions=0.01",
               "--set", "numerics.regularisation.theta_dilute_alpha=1e-9",
               "--set", "numerics.regularisation.theta_max_m2s2=1e6"]

ISHIGAMI = """[model]
name = "ishigami"
cost_ms = 1.0
[[parameter]]
key = "x1"
distribution = "uniform"
lo = -3.14159
hi = 3.14159
[[parameter]]
key = "x2"
distribution = "uniform"
lo = -3.14159
hi = 3.14159
[[parameter]]
key = "x3"
distribution = "uniform"
lo = -3.14159
hi = 3.14159
[outputs]
speeds_rpm = [20]
[method]
name = "sobol"
samples = 128
seed = 3
bootstrap = 20
"""

FAILING_FIT = """[model]
name = "failing_surrogate"
[targets]
file = "{root}/tests/data/targets/ok.toml"
speeds = [20]
[[parameter]]
key = "wall.specularity"
bounds = [{lo}, {hi}]
start = {start}
"""

STAGING = re.compile(r"^(?P<name>.+)\.tmp-(?P<pid>\d+)(-old)?$")


def pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def read_manifest(folder):
    path = os.path.join(folder, "manifest.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def folder_files(folder):
    out = set()
    for dirpath, _, files in os.walk(folder):
        for name in files:
            out.add(os.path.relpath(os.path.join(dirpath, name), folder).replace(os.sep, "/"))
    return out


def check_folder(out, command, had_complete, previous_manifest):
    """Returns (state, problems): state is absent / previous / new / in-progress."""
    problems = []
    if not os.path.exists(out):
        if had_complete:
            problems.append("the previous complete folder is gone")
        return "absent", problems
    m = read_manifest(out)
    files = folder_files(out)
    if m is None:
        if command == "ensemble" and files <= {"journal.jsonl"}:
            return "in-progress", problems
        problems.append("no manifest.json; files: %s" % sorted(files)[:8])
        return "partial", problems
    if m.get("command") != command:
        problems.append("manifest of command %r" % m.get("command"))
    listed = {}
    for f in m.get("files", []):
        listed[f["path"]] = f["bytes"]
    for path, size in listed.items():
        full = os.path.join(out, path)
        if not os.path.exists(full):
            problems.append("listed file missing: " + path)
        elif os.path.getsize(full) != size:
            problems.append("size of %s is %d, manifest says %d" % (path, os.path.getsize(full), size))
    unlisted = set(m.get("unlisted", []))
    extra = files - set(listed) - {"manifest.json"} - unlisted
    if extra:
        problems.append("files not in the manifest: %s" % sorted(extra)[:8])
    if command == "run":
        try:
            with open(os.path.join(out, "result.json")) as f:
                status = json.load(f)["status"]
            if status != m.get("status"):
                problems.append("result.json status %s, manifest %s" % (status, m.get("status")))
            if status == "failed" and os.path.exists(os.path.join(out, "state.json")):
                problems.append("a failed run folder holds a state.json")
        except (OSError, ValueError, KeyError) as e:
            problems.append("result.json unreadable: %s" % e)
    state = "previous" if previous_manifest is not None and m == previous_manifest else "new"
    return state, problems


def check_siblings(out, allow_live):
    """Stray entries beside `out`: staging folders must be of dead processes (or of a process
    still running when allow_live); anything else named after `out` is a violation."""
    parent, name = os.path.split(out)
    problems, temporaries = [], 0
    for entry in os.listdir(parent):
        if entry == name or not entry.startswith(name):
            continue
        mt = STAGING.match(entry)
        if mt and mt.group("name") == name:
            temporaries += 1
            if pid_alive(int(mt.group("pid"))) and not allow_live:
                problems.append("staging folder of a running process: " + entry)
        else:
            problems.append("stray entry beside the output: " + entry)
    return temporaries, problems


def run_to_end(cmd, timeout=300):
    p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=timeout)
    return p.returncode, p.stderr.decode(errors="replace")


def wait_for_stragglers(marker, timeout=10.0):
    """Waits until no process has `marker` in its command line (MPI ranks run in process groups
    of their own: a group kill of mpirun reaches them through their parent-death signal)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        alive = False
        for pid in os.listdir("/proc"):
            if not pid.isdigit():
                continue
            try:
                with open("/proc/%s/cmdline" % pid, "rb") as f:
                    if marker.encode() in f.read():
                        alive = True
                        break
            except OSError:
                pass
        if not alive:
            return True
        time.sleep(0.01)
    return False


def kill_at(cmd, delay):
    """Starts cmd in its own process group, SIGKILLs the group after `delay` s; returns
    (whether it was still running when killed, seconds it ran)."""
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        p.wait(timeout=delay)
        return False, time.monotonic() - t0
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    p.wait()
    wait_for_stragglers(cmd[-1])  # the output path, last on every command line here
    return True, time.monotonic() - t0


def kill_delay(rng, duration):
    """Half of the kills anywhere in the run, half in its last 30 % (where outputs are written)."""
    u = rng.random()
    return duration * (u if rng.random() < 0.5 else 0.7 + 0.3 * u)


class FolderScenario:
    def __init__(self, name, command, out, variants):
        self.name, self.command, self.out, self.variants = name, command, out, variants
        self.duration = {}
        self.row = {"scenario": name, "attempts": 0, "kills": 0, "absent": 0, "previous": 0, "new": 0,
                    "in-progress": 0, "partial": 0, "temporaries_seen": 0, "violations": 0, "pairs_mixed": "-"}
        self.problems = []

    def calibrate(self):
        for v, cmd in self.variants.items():
            t0 = time.monotonic()
            rc, err = run_to_end(cmd)
            self.duration[v] = time.monotonic() - t0
            if rc not in (0, 3) and not (self.command == "fit" and rc == 2):
                raise SystemExit("%s: calibration run %s failed (%d): %s" % (self.name, v, rc, err[-400:]))
        self.after_complete()

    def after_complete(self):
        self.had_complete = os.path.exists(self.out)
        self.previous = read_manifest(self.out)

    def one_kill(self, rng):
        """One SIGKILL at a random moment; returns whether it hit a running process (a run that
        ended before its kill still gets the check, and shortens the estimate of its length)."""
        v = rng.choice(sorted(self.variants))
        delay = kill_delay(rng, self.duration[v])
        running, ran = kill_at(self.variants[v], delay)
        if not running:
            self.duration[v] = ran
        self.row["attempts"] += 1
        self.row["kills"] += 1 if running else 0
        state, problems = check_folder(self.out, self.command, self.had_complete, self.previous)
        temporaries, sib = check_siblings(self.out, allow_live=False)
        self.row[state] += 1
        self.row["temporaries_seen"] += temporaries
        problems += sib
        if problems:
            self.row["violations"] += 1
            self.problems.append({"variant": v, "delay_s": round(delay, 4), "state": state, "problems": problems})
        if state in ("new", "previous"):
            self.had_complete = True
            self.previous = read_manifest(self.out)
        return running

    def finish(self):
        """An un-killed run: completes, and removes every temporary left by the kills."""
        v = sorted(self.variants)[0]
        rc, err = run_to_end(self.variants[v])
        state, problems = check_folder(self.out, self.command, self.had_complete, self.previous)
        temporaries, sib = check_siblings(self.out, allow_live=False)
        if temporaries:
            problems.append("%d temporaries left after an un-killed run" % temporaries)
        problems += sib
        if rc not in (0, 3) and not (self.command == "fit" and rc == 2):
            problems.append("the final un-killed run failed (%d): %s" % (rc, err[-300:]))
        if problems:
            self.row["violations"] += 1
            self.problems.append({"variant": v + " (final, not killed)", "state": state, "problems": problems})


class EnsembleScenario(FolderScenario):
    """The journal makes each killed run resume; every few kills the folder is removed so that
    kills also land in the computing phase of a fresh study."""

    def __init__(self, name, out, cmd):
        super().__init__(name, "ensemble", out, {"resume": cmd})
        self.fresh = 0

    def one_kill(self, rng):
        if rng.random() < 0.3:
            shutil.rmtree(self.out, ignore_errors=True)
            self.had_complete, self.previous = False, None
        return super().one_kill(rng)

    def finish(self):
        super().finish()
        with open(os.path.join(self.out, "journal.jsonl")) as f:
            lines = [ln for ln in f.read().splitlines()[1:] if ln]
        idx = [json.loads(ln)["index"] for ln in lines]
        members = json.load(open(os.path.join(self.out, "study.json")))["members"]["done"]
        if len(idx) != len(set(idx)) or len(set(idx)) != members:
            self.row["violations"] += 1
            self.problems.append({"variant": "final journal", "problems": [
                "journal holds %d records, %d distinct, study has %d members" % (len(idx), len(set(idx)), members)]})


class TargetsScenario:
    DETAILS = re.compile(r'^details = "([^"]*)"$', re.M)
    DETAILS_SHA = re.compile(r'^details_sha256 = "([0-9a-f]*)"$', re.M)

    def __init__(self, out_toml, cmd):
        self.out, self.cmd = out_toml, cmd
        self.parent = os.path.dirname(out_toml)
        self.stem = os.path.splitext(os.path.basename(out_toml))[0]
        self.row = {"scenario": "targets", "attempts": 0, "kills": 0, "absent": 0, "previous": 0, "new": 0,
                    "in-progress": "-", "partial": 0, "temporaries_seen": 0, "violations": 0, "pairs_mixed": 0}
        self.problems = []

    @staticmethod
    def read(path):
        if not os.path.exists(path):
            return None
        with open(path, "rb") as f:
            return f.read()

    @staticmethod
    def toml_parses(text):
        try:
            import tomllib  # Python 3.11+
            tomllib.loads(text)
            return True
        except ImportError:
            return "[[speed]]" in text and text.endswith("\n")
        except Exception:  # tomllib.TOMLDecodeError
            return False

    def check_pair(self, toml_bytes):
        """Problems of the TOML and the details file it names; the name (or None)."""
        text = toml_bytes.decode(errors="replace")
        if not self.toml_parses(text):
            return ["targets.toml: not a whole file"], None, False
        m, h = self.DETAILS.search(text), self.DETAILS_SHA.search(text)
        if not m or not h:
            return ["targets.toml names no details file (provenance.details, details_sha256)"], None, False
        details = self.read(os.path.join(self.parent, m.group(1)))
        if details is None:
            return ["the details file %s named by targets.toml is missing" % m.group(1)], m.group(1), True
        if hashlib.sha256(details).hexdigest() != h.group(1):
            return ["the details file %s does not have the sha256 targets.toml records" % m.group(1)], m.group(1), True
        try:
            json.loads(details.decode(errors="replace"))
        except ValueError:
            return ["the details file %s is not whole JSON" % m.group(1)], m.group(1), False
        return [], m.group(1), False

    def unnamed_details(self, named):
        pat = re.compile(re.escape(self.stem) + r"\.details-[0-9a-f]{12}\.json$")
        return [e for e in os.listdir(self.parent) if pat.match(e) and e != named]

    def calibrate(self):
        t0 = time.monotonic()
        rc, err = run_to_end(self.cmd)
        self.duration = time.monotonic() - t0
        if rc != 0:
            raise SystemExit("targets: calibration run failed (%d): %s" % (rc, err[-400:]))
        self.prev = self.read(self.out)

    def one_kill(self, rng):
        delay = kill_delay(rng, self.duration)
        running, ran = kill_at(self.cmd, delay)
        if not running:
            self.duration = ran
        self.row["attempts"] += 1
        self.row["kills"] += 1 if running else 0
        problems, named = [], None
        now = self.read(self.out)
        if now is None:
            state = "absent"
            if self.prev is not None:
                problems.append("targets.toml: the previous file is gone")
        else:
            state = "previous" if now == self.prev else "new"
            pair_problems, named, mixed = self.check_pair(now)
            if pair_problems:
                problems += pair_problems
                if mixed:
                    self.row["pairs_mixed"] += 1
                else:
                    state = "partial"
        self.row[state] += 1
        tmps = [e for e in os.listdir(self.parent) if ".tmp." in e] + self.unnamed_details(named)
        self.row["temporaries_seen"] += len(tmps)
        if problems:
            self.row["violations"] += 1
            self.problems.append({"delay_s": round(delay, 4), "state": state, "problems": problems})
        self.prev = now
        return running

    def finish(self):
        rc, err = run_to_end(self.cmd)
        problems = []
        if rc != 0:
            problems.append("the final un-killed run failed (%d): %s" % (rc, err[-300:]))
        now = self.read(self.out)
        named = None
        if now is None:
            problems.append("the final un-killed run left no targets.toml")
        else:
            pair_problems, named, _ = self.check_pair(now)
            problems += pair_problems
        tmps = [e for e in os.listdir(self.parent) if ".tmp." in e]
        if tmps:
            # write_file_atomically's temporaries are "<file>.tmp.<pid>"; the command does not
            # remove those of earlier, killed processes.
            problems.append("stray temporaries after an un-killed run: %s" % sorted(tmps)[:6])
        stale = self.unnamed_details(named)
        if stale:
            problems.append("details files the targets file does not name, after an un-killed run: %s" % sorted(stale)[:6])
        if problems:
            self.row["violations"] += 1
            self.problems.append({"variant": "final, not killed", "problems": problems})


def find_tracers():
    for base in (os.path.join(ROOT, "..", "shared"), os.path.join(ROOT, "..", "..", "shared")):
        p = os.path.join(base, "targets", "dem-drum", "tracer1_20rpm_noisy.csv")
        if os.path.exists(p):
            return os.path.abspath(p)
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    ap.add_argument("--kills", type=int, default=60,
                    help="kills of running processes in total, shared among the scenarios")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", default=None, help="where to write the JSON result (default out/reliability/kill_test.json)")
    ap.add_argument("--work", default=None, help="scratch folder (default: a new temporary folder, removed)")
    ap.add_argument("--tracers", default=None, help="tracer CSV for `drumcal targets` (default: the DEM tracer 1 at 20 rpm)")
    ap.add_argument("--keep", action="store_true", help="keep the scratch folder")
    ap.add_argument("--no-mpi", action="store_true", help="leave out the 2-rank mpirun ensemble")
    ap.add_argument("--scenarios", default=None,
                    help="comma-separated subset of run,fit,ensemble,ensemble_mpi2,targets (default: all)")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    work = a.work or tempfile.mkdtemp(prefix="drumcal_kill_")
    os.makedirs(work, exist_ok=True)
    d = os.path.abspath(a.drumcal)
    scene = os.path.join(ROOT, "experiments", "study", "case06.toml")

    with open(os.path.join(work, "ishigami.toml"), "w") as f:
        f.write(ISHIGAMI)
    with open(os.path.join(work, "fit_ok.toml"), "w") as f:
        f.write(FAILING_FIT.format(root=ROOT, lo=0.001, hi=0.4, start=0.1))
    with open(os.path.join(work, "fit_failed.toml"), "w") as f:
        f.write(FAILING_FIT.format(root=ROOT, lo=0.6, hi=1.0, start=0.8))

    run_out = os.path.join(work, "run", "out")
    fit_out = os.path.join(work, "fit", "out")
    ens_out = os.path.join(work, "ensemble", "out")
    for p in (run_out, fit_out, ens_out):
        os.makedirs(os.path.dirname(p), exist_ok=True)
    scenarios = [
        FolderScenario("run", "run", run_out, {
            "ok": [d, "run", scene, *RUN_SHORT, "--quiet", "--out", run_out],
            "failed": [d, "run", scene, *RUN_FAILING, "--quiet", "--out", run_out]}),
        FolderScenario("fit", "fit", fit_out, {
            "ok": [d, "fit", os.path.join(ROOT, "experiments", "fits", "surrogate_case06.toml"), "--threads", "1",
                   "--max-evaluations", "120", "--quiet", "--out", fit_out],
            "compare": [d, "fit", os.path.join(work, "fit_ok.toml"), "--compare", "--optimizers", "bobyqa,ceres_lm",
                        "--quiet", "--out", fit_out],
            "failed": [d, "fit", os.path.join(work, "fit_failed.toml"), "--quiet", "--out", fit_out]}),
        EnsembleScenario("ensemble", ens_out, [d, "ensemble", os.path.join(work, "ishigami.toml"), "--quiet",
                                               "--out", ens_out]),
    ]
    if shutil.which("mpirun") and not a.no_mpi:
        mpi_out = os.path.join(work, "ensemble_mpi", "out")
        os.makedirs(os.path.dirname(mpi_out), exist_ok=True)
        os.environ.setdefault("OMPI_MCA_rmaps_base_oversubscribe", "1")
        if os.geteuid() == 0:
            os.environ.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
            os.environ.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        scenarios.append(EnsembleScenario("ensemble_mpi2", mpi_out, [
            "mpirun", "--oversubscribe", "-np", "2", d, "ensemble", os.path.join(work, "ishigami.toml"), "--quiet",
            "--out", mpi_out]))
    tracers = a.tracers or find_tracers()
    skipped = None
    if tracers:
        tdir = os.path.join(work, "targets")
        os.makedirs(tdir, exist_ok=True)
        scenarios.append(TargetsScenario(os.path.join(tdir, "targets.toml"), [
            d, "targets", tracers, "--drum", os.path.join(ROOT, "experiments", "pept", "dem_drum.toml"),
            "--rpm", "20", "--bootstrap", "20", "--use-fraction", "0.3", "--no-plots",
            "--out", os.path.join(tdir, "targets.toml")]))
    else:
        skipped = "targets: no tracer file (give --tracers)"

    if a.scenarios:
        wanted = set(a.scenarios.split(","))
        known = {s.row["scenario"] for s in scenarios}
        if wanted - known:
            raise SystemExit("kill_test.py: --scenarios: unknown or unavailable %s (allowed: %s)" % (
                sorted(wanted - known), ", ".join(sorted(known))))
        scenarios = [s for s in scenarios if s.row["scenario"] in wanted]

    t_start = time.monotonic()
    for s in scenarios:
        s.calibrate()
    per = [a.kills // len(scenarios) + (1 if i < a.kills % len(scenarios) else 0) for i in range(len(scenarios))]
    for s, n in zip(scenarios, per):
        hits = attempts = 0
        while hits < n and attempts < 3 * n:  # n kills of running processes per scenario
            attempts += 1
            hits += 1 if s.one_kill(rng) else 0
        s.finish()
    wall = time.monotonic() - t_start

    cols = ["scenario", "attempts", "kills", "absent", "previous", "new", "in-progress", "partial",
            "temporaries_seen", "pairs_mixed", "violations"]
    widths = [max(len(c), 13 if c == "scenario" else 9) for c in cols]
    print("  ".join(c.rjust(w) for c, w in zip(cols, widths)))
    rows = [s.row for s in scenarios]
    for r in rows:
        print("  ".join(str(r[c]).rjust(w) for c, w in zip(cols, widths)))
    total_kills = sum(r["kills"] for r in rows)
    total_viol = sum(r["violations"] for r in rows)
    print("total: %d kills of running processes (%d attempts, each checked), %d violations, seed %d, %.1f s" % (
        total_kills, sum(r["attempts"] for r in rows), total_viol, a.seed, wall))
    if skipped:
        print("skipped: " + skipped)
    problems = {s.row["scenario"]: s.problems for s in scenarios if s.problems}
    for name, ps in problems.items():
        for p in ps[:5]:
            print("VIOLATION %s: %s" % (name, json.dumps(p)))
    result = {"seed": a.seed, "kills": total_kills, "attempts": sum(r["attempts"] for r in rows), "violations": total_viol, "wall_time_s": round(wall, 1),
              "calibration_s": {s.row["scenario"]: (s.duration if isinstance(s.duration, float) else
                                                    {k: round(v, 3) for k, v in s.duration.items()})
                                for s in scenarios},
              "rows": rows, "problems": problems, "skipped": skipped}
    json_path = a.json or os.path.join("out", "reliability", "kill_test.json")
    os.makedirs(os.path.dirname(os.path.abspath(json_path)), exist_ok=True)
    with open(json_path, "w") as f:
        json.dump(result, f, indent=1)
    print("wrote " + json_path)
    if not a.work and not a.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if total_viol else 0


if __name__ == "__main__":
    sys.exit(main())
