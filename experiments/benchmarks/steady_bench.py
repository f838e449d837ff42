#!/usr/bin/env python3
"""Steady-mode and warm-start benchmark (issue 4): on one grid and speed, side by side in the same
run (the machine is shared: compare ratios, not absolute times):

  transient   cold transient run with automatic steadiness (the default fidelity's route)
  anderson    numerics.mode=steady, KINSOL Anderson fixed point on the pseudo-time map
  newton      numerics.mode=steady, KINSOL Newton-GMRES on x - G(x)
  warm        transient with automatic steadiness, started (`drumcal run --from`) from the cold
              transient's final state of a parameter point 5 % away (k_lo x 1.05), against
  cold_5pct   the same 5 %-changed point from the flat bed

    experiments/benchmarks/steady_bench.py [--cell 0.005] [--rpm 20] [--steady-tol 1e-3]
        [--pseudo-dt 0] [--max-steady 400] [--out FILE.json]

Prints JSON: per route its wall time, mode (what result.json says it really did, with the
reason), map evaluations and residual of the steady solve, angle of repose and its difference
from the cold transient; the ratios transient / steady (target of issue 4: >= 20, with the
steady evaluation < 1 s at 5 mm) and cold / warm after the 5 % change (target >= 3).
"""
import argparse
import os
import sys
import tempfile

from bench_io import drumcal_run, print_and_write_json

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cell", type=float, default=0.005)
    ap.add_argument("--rpm", type=float, default=20)
    ap.add_argument("--steady-tol", type=float, default=1e-3)
    ap.add_argument("--pseudo-dt", type=float, default=0.0)
    ap.add_argument("--max-steady", type=int, default=400)
    ap.add_argument("--out", default=None)
    ap.add_argument("--drumcal", default=os.path.join(ROOT, "build", "drumcal"))
    a = ap.parse_args()
    k_lo = {20: 0.35, 42: 0.40, 65: 0.50}.get(int(a.rpm), 0.35)  # case 06's speed table
    base = [f"operation.rpm={a.rpm}", f"numerics.cell_size_m={a.cell}", "numerics.auto_steady=true",
            "numerics.steady_window_revolutions=0.25", "numerics.revolutions=3"]
    steady = base + ["numerics.mode=steady", f"numerics.steady_tol={a.steady_tol}",
                     f"numerics.steady_pseudo_dt_s={a.pseudo_dt}", f"numerics.max_steady_iterations={a.max_steady}"]
    routes = {}
    with tempfile.TemporaryDirectory() as tmp:
        def go(name, sets, start=None):
            r = drumcal_run(a.drumcal, os.path.join(tmp, name), sets, start)
            routes[name] = {
                "status": r["status"], "reason": r.get("reason"), "mode": r.get("mode"),
                "mode_reason": r.get("mode_reason"), "steadiness": r.get("steadiness"),
                "wall_time_s": r["wall_time_s"], "steps": r["steps"],
                "steady_map_evaluations": r.get("steady_map_evaluations"), "steady_residual": r.get("steady_residual"),
                "angle_of_repose_deg": r.get("angle_of_repose_deg"),
            }
            print(f"steady_bench: {name}: {r['status']} mode {r.get('mode')} {r['wall_time_s']:.2f} s, "
                  f"angle {r.get('angle_of_repose_deg')}", file=sys.stderr, flush=True)
        go("transient", base)
        go("anderson", steady + ["numerics.steady_method=anderson"])
        go("newton", steady + ["numerics.steady_method=newton_krylov"])
        changed = [f"models.friction.k_lo={1.05 * k_lo:.6g}"]
        go("cold_5pct", base + changed)
        go("warm", base + changed, start=os.path.join(tmp, "transient"))
    ref = routes["transient"]["angle_of_repose_deg"]
    for r in routes.values():
        a_ = r["angle_of_repose_deg"]
        r["angle_minus_transient_deg"] = (a_ - ref) if (a_ is not None and ref is not None) else None
    res = {"case": f"case06, {a.rpm:g} rpm, {a.cell * 1000:g} mm", "steady_tol": a.steady_tol,
           "pseudo_dt_s": a.pseudo_dt, "routes": routes,
           "ratio_transient_over_anderson": routes["transient"]["wall_time_s"] / routes["anderson"]["wall_time_s"],
           "ratio_transient_over_newton": routes["transient"]["wall_time_s"] / routes["newton"]["wall_time_s"],
           "ratio_cold_over_warm_5pct": routes["cold_5pct"]["wall_time_s"] / routes["warm"]["wall_time_s"],
           "warm_minus_cold_angle_deg": (routes["warm"]["angle_of_repose_deg"] - routes["cold_5pct"]["angle_of_repose_deg"])
           if routes["warm"]["angle_of_repose_deg"] is not None and routes["cold_5pct"]["angle_of_repose_deg"] is not None
           else None,
           "note": "a steady route whose mode is 'transient' did not find a steady state and fell back (mode_reason)"}
    print_and_write_json(res, a.out, indent=2)


if __name__ == "__main__":
    main()
