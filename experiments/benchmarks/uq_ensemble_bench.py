#!/usr/bin/env python3
"""Benchmark of the ensemble layer (drumcal ensemble) on an analytic model and on the drum
model. Prints JSON.

Measures, with the Ishigami model and an artificial busy-loop cost per member (model.cost_ms):
  - per-member overhead of the layer: the slope of wall time against members at cost 0
    (design, scheduling, JSON record, journal write + fsync, bookkeeping), one rank;
  - throughput (members/s) and parallel efficiency at 1 and 2 ranks at `--cost-ms`, with rank 0
    evaluating on a second thread (default) and with rank 0 only coordinating
    (--coordinator-only);
  - the fixed start-up cost (MPI init, design, analysis and outputs are outside the member loop).
With --drum: the same throughput and efficiency for the drum model (case 06, 10 mm, a fixed 1/2
revolution at 42 rpm per member, a propagation study over delta and phi, --drum-members members)
at 1 and 2 ranks; its efficiency uses the members' own model times from members.csv as the ideal.
Efficiency at R ranks = (members x cost) / (R x loop wall time): 1.0 means every core spent all
its time in the model. Wall times are the study.json "run.wall_time_s" (MPI init to the end of
the member loop) and the process's total time.

Usage (from the project root, after building):
  python3 experiments/benchmarks/uq_ensemble_bench.py [--binary build/drumcal] [--cost-ms 5]
      [--samples 200] [--repeat 3] [--drum] [--drum-members 12]
Not a test: the machine's other load shows in the figures (the JSON records the load average).
"""
import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

# x1, x2, x3 ~ U(-pi, pi) and the one output of the Ishigami study.
ISHIGAMI_INPUTS = "".join(
    f'[[parameter]]\nkey = "x{i}"\ndistribution = "uniform"\nlo = -3.141592653589793\nhi = 3.141592653589793\n'
    for i in (1, 2, 3)) + "[outputs]\nspeeds_rpm = [20]\n"

STUDY = """
[model]
name = "ishigami"
cost_ms = {cost}
""" + ISHIGAMI_INPUTS + """[method]
name = "sobol"
samples = {samples}
seed = 1
bootstrap = 0
"""

DRUM_STUDY = """
[model]
name = "drum"
base_scene = "{root}/experiments/study/case06.toml"
overrides = ["numerics.cell_size_m=0.01", "numerics.auto_steady=false", "numerics.revolutions=0.5",
             "numerics.average_revolutions=0.25"]
[[parameter]]
key = "wall.friction_angle_deg"
distribution = "uniform"
lo = 25.0
hi = 40.0
[[parameter]]
key = "wall.specularity"
distribution = "uniform"
lo = 0.01
hi = 0.3
[outputs]
speeds_rpm = [42]
angle_of_repose = true
[method]
name = "propagation"
samples = {samples}
seed = 3
"""

ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")


def run(binary, work, cost, samples, ranks, coordinator_only=False, drum=False):
    d = tempfile.mkdtemp(dir=work)
    study = os.path.join(d, "study.toml")
    with open(study, "w") as f:
        if drum:
            root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
            f.write(DRUM_STUDY.format(root=root, samples=samples))
        else:
            f.write(STUDY.format(cost=cost, samples=samples))
    cmd = [binary, "ensemble", study, "--quiet", "--out", os.path.join(d, "out")]
    if coordinator_only:
        cmd.append("--coordinator-only")
    if ranks > 1:
        cmd = ["mpirun", "--oversubscribe", "--allow-run-as-root", "-np", str(ranks)] + cmd
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=ENV, stdout=subprocess.DEVNULL)
    total = time.perf_counter() - t0
    with open(os.path.join(d, "out", "study.json")) as f:
        j = json.load(f)
    r = {"members": j["members"]["done"], "loop_wall_s": j["run"]["wall_time_s"], "process_wall_s": total}
    if drum:
        with open(os.path.join(d, "out", "members.csv")) as f:
            rows = list(csv.DictReader(f))
        r["failed"] = j["members"]["failed"]
        r["member_model_time_s"] = sum(float(x["time_s"]) for x in rows)
    shutil.rmtree(d)
    return r


def best(binary, work, repeat, **kw):
    # The fastest of `repeat` runs: the least disturbed by the other load on a shared machine.
    runs = [run(binary, work, **kw) for _ in range(repeat)]
    return min(runs, key=lambda r: r["loop_wall_s"])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--binary", default="build/drumcal")
    ap.add_argument("--cost-ms", type=float, default=5.0)
    ap.add_argument("--samples", type=int, default=200, help="Saltelli rows (members = 5 x samples)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--drum", action="store_true", help="also the drum model at 1 and 2 ranks")
    ap.add_argument("--drum-members", type=int, default=12)
    a = ap.parse_args()
    work = tempfile.mkdtemp(prefix="drumcal_uq_bench_")
    try:
        small = best(a.binary, work, a.repeat, cost=0, samples=200, ranks=1)
        large = best(a.binary, work, a.repeat, cost=0, samples=4000, ranks=1)
        overhead = (large["loop_wall_s"] - small["loop_wall_s"]) / (large["members"] - small["members"])
        fixed = small["loop_wall_s"] - overhead * small["members"]
        out = {
            "model": "ishigami with a busy-loop cost per member",
            "cpu_count": os.cpu_count(),
            "load_average_at_start": os.getloadavg(),
            "per_member_overhead_ms": 1e3 * overhead,
            "fixed_startup_s": fixed,
            "overhead_runs": {"small": small, "large": large},
            "cost_ms": a.cost_ms,
            "ranks": {},
        }
        base = None
        for ranks, coord in [(1, False), (2, False), (2, True)]:
            r = best(a.binary, work, a.repeat, cost=a.cost_ms, samples=a.samples, ranks=ranks, coordinator_only=coord)
            ideal = r["members"] * a.cost_ms / 1e3
            r["throughput_members_per_s"] = r["members"] / r["loop_wall_s"]
            r["parallel_efficiency"] = ideal / (ranks * r["loop_wall_s"])
            if base is None:
                base = r["loop_wall_s"]
            r["speedup_vs_1_rank"] = base / r["loop_wall_s"]
            key = f"{ranks}" + (" coordinator-only" if coord else "")
            out["ranks"][key] = r
        if a.drum:
            # One run each (a drum member costs seconds, the noise of a repeat is small against it).
            # Ideal = the members' model time at 1 rank (members.csv), spread over R ranks.
            drum = {"model": "drum: case 06, 10 mm, 1/2 revolution at 42 rpm per member", "members": a.drum_members}
            d1 = None
            for ranks in (1, 2):
                r = run(a.binary, work, 0, a.drum_members, ranks, drum=True)
                if d1 is None:
                    d1 = r
                r["throughput_members_per_s"] = r["members"] / r["loop_wall_s"]
                r["parallel_efficiency"] = d1["member_model_time_s"] / (ranks * r["loop_wall_s"])
                r["speedup_vs_1_rank"] = d1["loop_wall_s"] / r["loop_wall_s"]
                r["layer_share_of_wall"] = a.drum_members * overhead / r["loop_wall_s"]
                drum[str(ranks)] = r
            out["drum"] = drum
        out["load_average_at_end"] = os.getloadavg()
        json.dump(out, sys.stdout, indent=1)
        print()
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
