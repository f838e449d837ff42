#include "core/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "output/progress.hpp"

namespace drumcal {

double scene_period(const Scene& s) {
  return std::abs(s.operation.rpm) > 0 ? 60.0 / std::abs(s.operation.rpm) : 1.0;
}

double scene_end_time(const Scene& s) {
  return s.numerics.end_time_s > 0 ? s.numerics.end_time_s : s.numerics.revolutions * scene_period(s);
}

namespace {
void accumulate(FlowField& sum, const FlowField& f, double w) {
  sum.alpha_s += w * f.alpha_s;
  sum.us_x += w * f.us_x;
  sum.us_y += w * f.us_y;
  sum.ug_x += w * f.ug_x;
  sum.ug_y += w * f.ug_y;
  sum.p += w * f.p;
  sum.p_s += w * f.p_s;
  sum.theta += w * f.theta;
  sum.mu_s += w * f.mu_s;
}
void scale(FlowField& f, double s) {
  for (Eigen::VectorXd* v : {&f.alpha_s, &f.us_x, &f.us_y, &f.ug_x, &f.ug_y, &f.p, &f.p_s, &f.theta, &f.mu_s})
    *v *= s;
}
}  // namespace

RunResult run_transient(const Scene& scene, const RunOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  RunResult res;
  TwoFluidSolver solver(scene);
  const DrumMesh& mesh = solver.mesh();
  res.cells = mesh.num_cells();
  if (options.initial && options.initial->size() == mesh.num_cells()) {
    solver.field() = *options.initial;
    solver.refresh_closures();
  } else if (scene.numerics.initial_bed == "lithostatic") {
    solver.initialise_lithostatic_bed();
  } else {
    solver.initialise_flat_bed();
  }
  const double v0 = solver.solids_volume();
  const double t_end = scene_end_time(scene);
  const double period = scene_period(scene);
  const double t_avg0 = std::max(0.0, t_end - scene.numerics.average_revolutions * period);
  const double omega = scene.operation.omega();
  const auto& num = scene.numerics;
  const double dt_base = num.dt_s, dt_min = num.dt_s / 64.0;
  double dt = dt_base;
  int good_steps = 0;

  FlowField sum;
  sum.resize(mesh.num_cells());
  double sum_w = 0;
  RevolutionAngleTracker tracker(mesh, omega, scene.diagnostics);
  ProgressLine progress("drumcal run", t_end, "s(sim)", 2.0);
  progress.set_enabled(options.progress);

  while (solver.time() < t_end - 1e-12) {
    double h = std::min(dt, t_end - solver.time());
    if (num.adaptive_dt) {
      // CFL bound on the solids velocity in the bed
      double cfl_dt = num.dt_max_s;
      const auto& f = solver.field();
      for (int c = 0; c < mesh.num_cells(); ++c) {
        if (f.alpha_s[c] < 0.05) continue;
        const double u = std::hypot(f.us_x[c], f.us_y[c]);
        const double len = std::sqrt(mesh.area(c));
        if (u > 0) cfl_dt = std::min(cfl_dt, num.cfl * len / u);
      }
      h = std::min({h, cfl_dt, num.dt_max_s});
    }
    const double t_before = solver.time();
    const StepReport rep = solver.advance(h);
    if (!rep.ok || solver.time() == t_before) {
      // rejected (diverging or not converged): retry with half the step
      ++res.rejected_steps;
      res.picard_iterations += rep.iterations;
      if (h / 2 < dt_min) {
        res.ok = false;
        res.reason = !rep.ok ? rep.reason
                             : "t = " + std::to_string(solver.time()) +
                                   " s: the nonlinear iterations did not converge (last relative change " +
                                   std::to_string(rep.change) + ") even at dt = " + std::to_string(h) + " s";
        break;
      }
      dt = h / 2;
      good_steps = 0;
      continue;
    }
    res.picard_iterations += rep.iterations;
    ++res.steps;
    if (++good_steps >= 5 && dt < (num.adaptive_dt ? num.dt_max_s : dt_base)) {
      dt = std::min(dt * 2, num.adaptive_dt ? num.dt_max_s : dt_base);
      good_steps = 0;
    }
    const FlowField& f = solver.field();
    tracker.add(f.alpha_s, solver.time() - h, h);  // add() takes the start of the step
    if (solver.time() > t_avg0 + 1e-12) {
      accumulate(sum, f, h);
      sum_w += h;
    }
    progress.update(solver.time(), "dt " + std::to_string(h) + " s, Picard " + std::to_string(rep.iterations));
  }
  progress.finish(res.reason.empty() ? "" : "failed");
  res.simulated_time_s = solver.time();
  res.last = solver.field();
  res.mass_error_rel = (solver.solids_volume() - v0) / v0;
  res.alpha_min = res.last.alpha_s.minCoeff();
  res.alpha_max = res.last.alpha_s.maxCoeff();
  for (int c = 0; c < mesh.num_cells(); ++c)
    res.speed_max = std::max(res.speed_max, std::hypot(res.last.us_x[c], res.last.us_y[c]));
  res.phase_times = solver.phase_times();
  res.angle_history_deg = tracker.angles_deg();
  if (res.reason.empty()) {
    if (sum_w > 0) {
      scale(sum, 1.0 / sum_w);
      res.average = sum;
    } else {
      res.average = res.last;
    }
    res.averaged_time_s = sum_w;
    res.diagnostics = compute_bed_diagnostics(mesh, res.average.alpha_s, res.average.us_x,
                                              res.average.us_y, omega, scene.diagnostics);
    res.ok = true;
  }
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return res;
}

}  // namespace drumcal
