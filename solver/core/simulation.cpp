#include "core/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "core/coupled_steady.hpp"
#include "core/steady_solver.hpp"
#include "scene/choices.hpp"
#include "common/progress.hpp"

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
/// The end-of-run figures of the solver's final state: last field, mass error, bounds, speed.
void record_final_state(RunResult& res, const TwoFluidSolver& solver, double v0) {
  res.simulated_time_s = solver.time();
  res.last = solver.field();
  res.mass_error_rel = (solver.solids_volume() - v0) / v0;
  res.alpha_min = res.last.alpha_s.minCoeff();
  res.alpha_max = res.last.alpha_s.maxCoeff();
  for (int c = 0; c < solver.mesh().num_cells(); ++c)
    res.speed_max = std::max(res.speed_max, std::hypot(res.last.us_x[c], res.last.us_y[c]));
  res.phase_times = solver.phase_times();
}
}  // namespace

bool initialise_run(TwoFluidSolver& solver, const Scene& scene, const RunOptions& options) {
  if (options.initial && options.initial->size() == solver.mesh().num_cells()) {
    solver.field() = *options.initial;
    solver.refresh_closures();
    return true;
  }
  if (initial_beds().get(scene.numerics.initial_bed) == InitialBed::kLithostatic)
    solver.initialise_lithostatic_bed();
  else
    solver.initialise_flat_bed();
  return false;
}

namespace {
RunResult run_steady_segregated(const Scene& scene, const RunOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  TwoFluidSolver solver(scene);
  const bool warm = initialise_run(solver, scene, options);
  const double v0 = solver.solids_volume();
  const SteadyReport sr = solve_steady(solver, warm, options.progress);
  char buf[400];
  std::snprintf(buf, sizeof buf, "KINSOL %s on the pseudo-time map (dt %.3g s)%s: %ld map evaluations (%ld spin-up), %ld iterations, residual %.3g (numerics.steady_tol %.3g)",
                sr.method == "anderson" ? "Anderson-accelerated fixed point" : "Newton-GMRES",
                scene.numerics.steady_pseudo_dt_s > 0 ? scene.numerics.steady_pseudo_dt_s : scene.numerics.dt_s,
                warm ? ", warm start" : "", sr.map_evaluations, sr.spinup_steps, sr.iterations, sr.residual,
                scene.numerics.steady_tol);
  RunResult res;
  if (sr.converged) {
    const DrumMesh& mesh = solver.mesh();
    res.ok = true;
    res.mode = "steady";
    res.mode_reason = std::string("steady state found: ") + buf;
    record_final_state(res, solver, v0);
    res.average = res.last;
    res.cells = mesh.num_cells();
    res.steps = sr.map_evaluations;
    res.diagnostics = compute_bed_diagnostics(mesh, res.average.alpha_s, res.average.us_x, res.average.us_y,
                                              scene.operation.omega(), scene.diagnostics);
  } else {
    // No steady state within reach: transient averaging with automatic steadiness, from the
    // best iterate (it has done the spin-up), and the reason in result.json.
    Scene ts = scene;
    ts.numerics.mode = "transient";
    ts.numerics.auto_steady = true;
    const FlowField start = solver.field();
    RunOptions o = options;
    const bool usable = start.alpha_s.allFinite() && sr.map_evaluations > 0;
    if (usable) o.initial = &start;
    res = run_transient(ts, o);
    res.mode = "transient";
    res.mode_reason = "steady solve did not converge (" + sr.reason + "; " + buf +
                      "): transient run with automatic steadiness" + (usable ? " from its best iterate" : "");
    res.steps += sr.map_evaluations;
  }
  res.steady_map_evaluations = sr.map_evaluations;
  res.steady_residual = sr.residual;
  res.steady_method = sr.method;
  res.steady_spinup_steps = sr.spinup_steps;
  res.steady_residual_history = sr.residual_history;
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return res;
}

/// The text of the coupled step's counts in mode_reason.
std::string coupled_summary(const CoupledStepReport& c) {
  char buf[400];
  std::snprintf(buf, sizeof buf, "%s: %ld Newton iterations (%ld Jacobians), %ld continuation steps, %ld march steps, "
                "%.3g s (Jacobians %.3g s, factorisations %.3g s)", c.route.c_str(), c.newton_iterations,
                c.jacobian_evaluations, c.continuation_steps, c.march_steps, c.wall_time_s, c.jacobian_s, c.factorisation_s);
  std::string out = buf;
  if (std::isfinite(c.scaled_residual)) {
    std::snprintf(buf, sizeof buf, ", scaled residual %.3g", c.scaled_residual);
    out += buf;
  }
  return out;
}
}  // namespace

RunResult run_steady(const Scene& scene, const RunOptions& options) {
  if (step_kinds().get(scene.numerics.step) != StepKind::kCoupled) return run_steady_segregated(scene, options);
  const auto t_start = std::chrono::steady_clock::now();
  const CoupledSteadyOutcome co = solve_coupled_steady(scene, options.initial, options.progress);
  if (!co.report.converged && !options.coupled_fallback) {
    RunResult res;
    res.ok = false;
    res.mode = "steady";
    res.reason = "coupled step failed (" + co.report.reason + "; " + coupled_summary(co.report) +
                 "); no fallback to the segregated step (coupled_fallback = false)";
    res.mode_reason = res.reason;
    res.coupled = co.report;
    res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    return res;
  }
  if (!co.report.converged) {
    // A study containing a case the coupled step cannot reach goes on with the segregated step.
    RunResult res = run_steady_segregated(scene, options);
    res.mode_reason = "coupled step failed (" + co.report.reason + "; " + coupled_summary(co.report) +
                      "): segregated steady mode: " + res.mode_reason;
    res.coupled = co.report;
    res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    return res;
  }
  RunResult res;
  const DrumMesh mesh = DrumMesh::build(scene.drum.radius(), scene.numerics.cell_size_m);
  res.ok = true;
  res.mode = "steady";
  res.mode_reason = "steady state found by the coupled step (" + coupled_summary(co.report) +
                   "); gas phase left out by the coupled step";
  res.coupled = co.report;
  res.last = co.field;
  res.average = co.field;
  res.cells = mesh.num_cells();
  res.steps = co.report.newton_iterations;
  res.mass_error_rel = co.mass_error_rel;
  res.alpha_min = res.last.alpha_s.minCoeff();
  res.alpha_max = res.last.alpha_s.maxCoeff();
  for (int c = 0; c < mesh.num_cells(); ++c)
    res.speed_max = std::max(res.speed_max, std::hypot(res.last.us_x[c], res.last.us_y[c]));
  res.diagnostics = compute_bed_diagnostics(mesh, res.average.alpha_s, res.average.us_x, res.average.us_y,
                                            scene.operation.omega(), scene.diagnostics);
  if (!options.derivative_keys.empty())
    res.derivatives = std::make_shared<const CoupledSensitivities>(
        coupled_sensitivities(scene, co.field, options.derivative_keys, co.jacobian.get()));
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return res;
}

std::string derivatives_missing_reason(const RunResult& r) {
  if (r.derivatives) return r.derivatives->ok ? "" : r.derivatives->reason;
  return "exact derivatives need a coupled steady state (numerics.mode = \"steady\", numerics.step = \"coupled\"); "
         "this run: " + r.mode + (r.mode_reason.empty() ? "" : " (" + r.mode_reason + ")");
}

// Over 120 lines: the time loop, its step control, averaging windows and steadiness test share the loop state.
RunResult run_transient(const Scene& scene, const RunOptions& options) {
  if (run_modes().get(scene.numerics.mode) == RunMode::kSteady) return run_steady(scene, options);
  const auto t_start = std::chrono::steady_clock::now();
  RunResult res;
  TwoFluidSolver solver(scene);
  const DrumMesh& mesh = solver.mesh();
  res.cells = mesh.num_cells();
  const bool warm = initialise_run(solver, scene, options);
  const double v0 = solver.solids_volume();
  const double t_end = scene_end_time(scene);
  const double period = scene_period(scene);
  const double t_avg0 = std::max(0.0, t_end - scene.numerics.average_revolutions * period);
  const double omega = scene.operation.omega();
  const auto& num = scene.numerics;
  const double dt_base = num.dt_s;
  // A warm start begins with the ramp of numerics.warm_start_dt_fraction (the controller below
  // doubles dt every 5 accepted steps); the halving limit is 1/64 of the step it starts from.
  double dt = warm ? dt_base * num.warm_start_dt_fraction : dt_base;
  const double dt_min = dt / 64.0;
  int good_steps = 0;

  FlowField sum;
  sum.resize(mesh.num_cells());
  double sum_w = 0;
  RevolutionAngleTracker tracker(mesh, omega, scene.diagnostics);
  ProgressLine progress("drumcal run", t_end, "s(sim)", 2.0);
  progress.set_enabled(options.progress);

  // Automatic steadiness (numerics.auto_steady): windows of steady_window_revolutions, each with
  // its own time average and diagnostics; two consecutive windows that agree end the run.
  const bool auto_steady = num.auto_steady;
  const double window = num.steady_window_revolutions * period;
  FlowField win_sum;
  win_sum.resize(mesh.num_cells());
  double win_w = 0.0, win_end = window;
  bool have_prev_window = false, stopped_steady = false;
  BedDiagnostics prev_window;
  auto window_agrees = [&](const BedDiagnostics& a, const BedDiagnostics& b, std::string& why) {
    if (!a.surface.ok || !b.surface.ok) return false;
    const double dang = std::abs(a.surface.angle_deg - b.surface.angle_deg);
    double s2 = 0.0, peak = 0.0;
    int m = 0;
    for (size_t k = 0; k < a.profile.size() && k < b.profile.size(); ++k) {
      if (!a.profile[k].valid || !b.profile[k].valid) continue;
      s2 += (a.profile[k].u_t - b.profile[k].u_t) * (a.profile[k].u_t - b.profile[k].u_t);
      peak = std::max({peak, std::abs(a.profile[k].u_t), std::abs(b.profile[k].u_t)});
      ++m;
    }
    const double rms = m > 0 ? std::sqrt(s2 / m) : 0.0;
    char buf[200];
    std::snprintf(buf, sizeof buf, "angle change %.3g deg, profile RMS change %.3g of the peak", dang,
                  peak > 0 ? rms / peak : 0.0);
    why = buf;
    return dang < num.steady_angle_tol_deg && peak > 0 && rms < num.steady_profile_tol * peak;
  };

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
                                   " s: the outer iterations diverge (relative change " + std::to_string(rep.change) +
                                   " of " + rep.worst_quantity + " in cell " + std::to_string(rep.worst_cell) +
                                   " at (x, y) = (" + std::to_string(rep.worst_x) + ", " + std::to_string(rep.worst_y) +
                                   ") m) even at dt = " + std::to_string(h) + " s";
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
    if (auto_steady) {
      accumulate(win_sum, f, h);
      win_w += h;
      if (solver.time() >= win_end - 1e-12) {
        FlowField avg = win_sum;
        scale(avg, 1.0 / win_w);
        const BedDiagnostics d = compute_bed_diagnostics(mesh, avg.alpha_s, avg.us_x, avg.us_y, omega, scene.diagnostics);
        std::string why;
        if (have_prev_window && window_agrees(d, prev_window, why)) {
          sum = avg;
          sum_w = 1.0;
          res.averaged_time_s = win_w;
          res.steady_note = "steady after " + std::to_string(solver.time() / period) + " revolutions: " + why;
          stopped_steady = true;
          break;
        }
        prev_window = d;
        have_prev_window = true;
        win_sum.resize(mesh.num_cells());
        win_w = 0.0;
        win_end += window;
      }
    }
    progress.update(solver.time(), "dt " + std::to_string(h) + " s, Picard " + std::to_string(rep.iterations));
  }
  progress.finish(res.reason.empty() ? "" : "failed");
  record_final_state(res, solver, v0);
  res.angle_history_deg = tracker.angles_deg();
  if (res.reason.empty()) {
    if (stopped_steady) {
      res.average = sum;
    } else if (sum_w > 0) {
      scale(sum, 1.0 / sum_w);
      res.average = sum;
      res.averaged_time_s = sum_w;
    } else {
      res.average = res.last;
    }
    if (auto_steady && !stopped_steady)
      res.steady_note = "not steady within " + std::to_string(solver.time() / period) +
                        " revolutions (windows of " + std::to_string(num.steady_window_revolutions) +
                        " revolutions did not agree); averaged over the last " +
                        std::to_string(num.average_revolutions) + " revolutions";
    res.diagnostics = compute_bed_diagnostics(mesh, res.average.alpha_s, res.average.us_x,
                                              res.average.us_y, omega, scene.diagnostics);
    res.ok = true;
  }
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return res;
}

}  // namespace drumcal
