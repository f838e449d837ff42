#!/usr/bin/env python3
"""The coupled steady step's cost (issue 18), side by side in one run on one grid: the machine is
shared, so compare the medians' ratios, not absolute times.

  newton     numerics.step=coupled from the cold start with numerics.coupled_jacobian_reuse=1 (a
             fresh coloured Jacobian at every Newton iteration: the route before modified Newton)
  modified   the same with numerics.coupled_jacobian_reuse=R (default 10, the scene default)
  warm       `drumcal run --from` the modified cold run's folder after wall.friction_angle_deg
             x 1.05 (the issue's "warm start after a 5 % parameter change")

Runs alternate (newton, modified, newton, modified, ...) so that load changes hit both alike.
Scene: case 06 at the given speed, algebraic Theta, the smooth forms of the coupled route (k blend
0.01, smooth dilute Theta cut), lithostatic flat bed; --set adds overrides (e.g. the wider dilute
band numerics.regularisation.coupled_dilute_alpha=0.05 that 5 mm needs, docs/coupled-step.md).

    experiments/benchmarks/coupled_bench.py [--cell 0.01] [--rpm 20] [--reuse 10] [--repeats 3]
        [--set KEY=VALUE ...] [--out FILE.json]

Prints JSON: per run its wall time (result.json's coupled_step.wall_time_s: the coupled route
alone), Newton iterations, fresh Jacobians, march and continuation steps, scaled residual and
angle; per route the medians; the ratios newton / modified (wall time, Jacobians), cold / warm,
and the largest angle difference between the routes.
"""
import argparse
import json
import os
import statistics
import sys
import tempfile

from bench_io import drumcal_run, print_and_write_json

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
COUPLED = ["models.granular_temperature.model=algebraic", "models.friction.blend_width=0.01",
           "numerics.regularisation.theta_dilute_blend=1", "numerics.initial_bed=lithostatic",
           "numerics.mode=steady", "numerics.step=coupled"]


def run(drumcal, out, sets, start=None):
    r = drumcal_run(drumcal, out, sets, start)
    if r.get("status") == "failed" and "coupled_step" not in r:
        sys.exit("coupled_bench: drumcal run failed: %s" % r.get("reason"))
    c = r.get("coupled_step", {})
    return {"wall_s": c.get("wall_time_s"), "converged": c.get("converged"), "route": c.get("route"),
            "newton_iterations": c.get("newton_iterations"), "jacobians": c.get("jacobian_evaluations"),
            "march_steps": c.get("march_steps"), "continuation_steps": c.get("continuation_steps"),
            "scaled_residual": c.get("scaled_residual"), "jacobian_s": c.get("jacobian_s"),
            "factorisation_s": c.get("factorisation_s"), "mode": r.get("mode"),
            "angle_deg": r.get("angle_of_repose_deg"), "reason": c.get("reason")}


def median(rows, key):
    vals = [r[key] for r in rows if isinstance(r.get(key), (int, float))]
    return statistics.median(vals) if vals else None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cell", type=float, default=0.01)
    ap.add_argument("--rpm", type=float, default=20)
    ap.add_argument("--reuse", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--set", action="append", default=[], dest="sets")
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    ap.add_argument("--out")
    a = ap.parse_args()
    if a.repeats < 1 or a.reuse < 2:
        sys.exit("coupled_bench: --repeats must be >= 1 and --reuse >= 2")
    base = COUPLED + ["numerics.cell_size_m=%g" % a.cell, "operation.rpm=%g" % a.rpm] + a.sets
    rows = {"newton": [], "modified": [], "warm": []}
    with tempfile.TemporaryDirectory(prefix="coupled_bench_") as tmp:
        for k in range(a.repeats):
            rows["newton"].append(run(a.drumcal, os.path.join(tmp, "n%d" % k), base + ["numerics.coupled_jacobian_reuse=1"]))
            cold = os.path.join(tmp, "m%d" % k)
            rows["modified"].append(run(a.drumcal, cold, base + ["numerics.coupled_jacobian_reuse=%d" % a.reuse]))
            rows["warm"].append(run(a.drumcal, os.path.join(tmp, "w%d" % k),
                                    base + ["numerics.coupled_jacobian_reuse=%d" % a.reuse, "wall.friction_angle_deg=31.5"],
                                    start=cold))
            print("coupled_bench: repeat %d of %d done" % (k + 1, a.repeats), file=sys.stderr)
    med = {route: {key: median(r, key) for key in ("wall_s", "newton_iterations", "jacobians", "march_steps",
                                                    "continuation_steps", "angle_deg")}
           for route, r in rows.items()}
    angles = [r["angle_deg"] for r in rows["newton"] + rows["modified"] if r["angle_deg"] is not None]

    def ratio(x, y):
        return x / y if x and y else None

    result = {
        "benchmark": "coupled_bench", "cell_m": a.cell, "rpm": a.rpm, "reuse": a.reuse, "repeats": a.repeats,
        "sets": base, "runs": rows, "medians": med,
        "ratio_wall_newton_over_modified": ratio(med["newton"]["wall_s"], med["modified"]["wall_s"]),
        "ratio_jacobians_newton_over_modified": ratio(med["newton"]["jacobians"], med["modified"]["jacobians"]),
        "ratio_wall_cold_over_warm": ratio(med["modified"]["wall_s"], med["warm"]["wall_s"]),
        "max_angle_difference_deg": (max(angles) - min(angles)) if angles else None,
    }
    print_and_write_json(result, a.out)


if __name__ == "__main__":
    main()
