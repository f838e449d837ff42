#include "core/coupled_steady.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <memory>

#include "common/input_error.hpp"
#include "common/progress.hpp"
#include "core/two_fluid_solver.hpp"
#include "coupled/newton.hpp"
#include "scene/choices.hpp"

namespace drumcal {

namespace {

using coupled::kVars;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// max_i |F_i| / row_scale_i of the scene's steady residual (s = 1) at x.
double scaled_steady_residual(const coupled::Residual& r, const Eigen::VectorXd& x) {
  return (r(x).array() / r.row_scale().array()).abs().maxCoeff();
}

void add_times(CoupledStepReport& r, double jac, double lu) {
  r.jacobian_s += jac;
  r.factorisation_s += lu;
}

/// Cold route: march at s = 0, continuation in s to 1. Returns false with rep.reason on failure.
bool march_and_continue(const Scene& scene, const DrumMesh& mesh, Eigen::VectorXd& x, double& volume,
                        CoupledStepReport& rep, bool progress, coupled::JacobianCache* last) {
  coupled::DiscretisationOptions o0;
  o0.wall_homotopy = 0.0;
  const coupled::Discretisation d0(scene, mesh, o0);
  x = coupled_cold_start(scene, d0);
  volume = coupled::solids_volume(mesh, x);
  coupled::MarchOptions mo;
  mo.jacobian_max_age = scene.numerics.coupled_jacobian_reuse;
  // Progress of the march: decades of the steady residual from its start down to the handover.
  std::unique_ptr<ProgressLine> march_line;
  if (progress)
    mo.on_step = [&](const coupled::MarchReport& m, double r0) {
      if (!march_line)
        march_line = std::make_unique<ProgressLine>("drumcal coupled march", std::log10(std::max(r0, 10 * mo.handover_residual) / mo.handover_residual),
                                                    "decades", 2.0);
      char buf[160];
      std::snprintf(buf, sizeof buf, "step %d, t %.3g s, dt %.2g s, steady residual %.2e (handover %.0e)", m.steps,
                    m.time_s, m.dt.back(), m.steady_residual.back(), mo.handover_residual);
      march_line->update(std::max(0.0, std::log10(r0 / m.steady_residual.back())), buf);
    };
  const coupled::MarchReport m = coupled::march_to_steady(coupled::Residual(d0, volume), x, mo);
  if (march_line) march_line->finish(m.converged ? "" : "failed");
  rep.march_steps = m.steps;
  rep.newton_iterations += m.step_newton_iterations + m.steady.iterations;
  rep.jacobian_evaluations += m.jacobian_evaluations;
  add_times(rep, m.jacobian_s, m.factorisation_s);
  char buf[300];
  if (!m.converged) {
    std::snprintf(buf, sizeof buf, "march to the no-slip steady state failed after %d steps (t = %.3g s): ", m.steps,
                  m.time_s);
    rep.reason = buf + m.reason;
    return false;
  }
  if (d0.wall_kind() == coupled::WallKind::NoSlip) return true;  // s does not enter F
  // The continuation takes Newton (a fresh Jacobian at every iteration): with the modified Newton
  // of the march it stalled at s = 0.85 on case 06 with coupled_dilute_alpha 3e-4, where Newton
  // reaches s = 1, at the same cost on the default scene (docs/coupled-step.md).
  coupled::ContinuationOptions co;
  ProgressLine cont_line("drumcal coupled continuation", 1.0, "homotopy", 2.0);
  cont_line.set_enabled(progress);
  co.on_step = [&](double s, int steps) { cont_line.update(s, "wall homotopy, step " + std::to_string(steps)); };
  const coupled::ContinuationReport c = coupled::continue_in_parameter(
      [&](double s, Eigen::VectorXd& xs) {
        // Newton (age 1: a fresh Jacobian at every iteration, so the cache changes nothing); the
        // last solve, at s = 1, leaves its Jacobian for the sensitivities.
        last->clear();
        const coupled::NewtonReport n = coupled_steady_newton(scene, mesh, volume, s, xs, 1, last);
        rep.jacobian_evaluations += n.jacobian_evaluations;
        return n;
      },
      x, co);
  cont_line.finish(c.converged ? "" : "stalled");
  rep.continuation_steps = static_cast<long>(c.s.size()) - 1;
  rep.newton_iterations += c.newton_iterations;
  add_times(rep, c.jacobian_s, c.factorisation_s);
  if (!c.converged) {
    std::snprintf(buf, sizeof buf, "wall continuation stalled at s = %.4g after %ld steps (%d failed): ",
                  c.s.empty() ? 0.0 : c.s.back(), rep.continuation_steps, c.failed_steps);
    rep.reason = buf + c.reason;
    return false;
  }
  return true;
}

}  // namespace

coupled::NewtonReport coupled_steady_newton(const Scene& scene, const DrumMesh& mesh, double volume,
                                            double wall_homotopy, Eigen::VectorXd& x, int jacobian_max_age,
                                            coupled::JacobianCache* cache) {
  coupled::DiscretisationOptions o;
  o.wall_homotopy = wall_homotopy;
  const coupled::Discretisation d(scene, mesh, o);
  coupled::NewtonOptions n;
  n.tol = kCoupledSteadyTol;
  n.jacobian_max_age = jacobian_max_age > 0 ? jacobian_max_age : scene.numerics.coupled_jacobian_reuse;
  n.max_iterations = n.jacobian_max_age > 1 ? 30 : 15;  // modified Newton converges linearly
  return coupled::newton_solve(coupled::Residual(d, volume), x, n, nullptr, cache);
}

Eigen::VectorXd coupled_state(const FlowField& f) {
  Eigen::VectorXd x(kVars * f.size());
  for (int c = 0; c < f.size(); ++c) {
    x[kVars * c] = f.alpha_s[c];
    x[kVars * c + 1] = f.us_x[c];
    x[kVars * c + 2] = f.us_y[c];
  }
  return x;
}

FlowField solids_field(const Eigen::VectorXd& x) {
  FlowField f;
  f.resize(static_cast<int>(x.size() / kVars));
  for (int c = 0; c < f.size(); ++c) {
    f.alpha_s[c] = x[kVars * c];
    f.us_x[c] = x[kVars * c + 1];
    f.us_y[c] = x[kVars * c + 2];
  }
  return f;
}

Eigen::VectorXd coupled_cold_start(const Scene& scene, const coupled::Discretisation& d) {
  TwoFluidSolver bed(scene);
  if (initial_beds().get(scene.numerics.initial_bed) == InitialBed::kLithostatic)
    bed.initialise_lithostatic_bed();
  else
    bed.initialise_flat_bed();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(kVars * d.num_cells());
  for (int c = 0; c < d.num_cells(); ++c) {
    const Eigen::Vector2d u = d.wall_velocity(d.mesh().centroid(c));
    x[kVars * c] = bed.field().alpha_s[c];
    x[kVars * c + 1] = u.x();
    x[kVars * c + 2] = u.y();
  }
  return x;
}


CoupledSteadyOutcome solve_coupled_steady(const Scene& scene, const FlowField* initial, bool progress) {
  const auto t0 = std::chrono::steady_clock::now();
  CoupledSteadyOutcome out;
  CoupledStepReport& rep = out.report;
  rep.attempted = true;
  out.jacobian = std::make_shared<coupled::JacobianCache>();
  try {
    const DrumMesh mesh = DrumMesh::build(scene.drum.radius(), scene.numerics.cell_size_m);
    const int n = mesh.num_cells();
    Eigen::VectorXd x;
    double volume = 0;
    bool done = false;
    std::string warm_note;
    if (initial && initial->size() == n) {
      x = coupled_state(*initial);
      if (x.allFinite()) {
        volume = coupled::solids_volume(mesh, x);
        const coupled::NewtonReport w = coupled_steady_newton(scene, mesh, volume, 1.0, x, 0, out.jacobian.get());
        rep.newton_iterations += w.iterations;
        rep.jacobian_evaluations += w.jacobian_evaluations;
        add_times(rep, w.jacobian_s, w.factorisation_s);
        done = w.converged;
        if (done)
          rep.route = "warm Newton";
        else
          warm_note = "warm Newton failed after " + std::to_string(w.iterations) + " iterations (" + w.reason + "); ";
      } else {
        warm_note = "the warm-start state is not finite; ";
      }
    }
    if (!done) {
      rep.route = warm_note.empty() ? "march + wall continuation" : "warm Newton, then march + wall continuation";
      out.jacobian->clear();
      done = march_and_continue(scene, mesh, x, volume, rep, progress, out.jacobian.get());
      if (!done) rep.reason = warm_note + rep.reason;
    }
    if (done) {
      const coupled::Discretisation d(scene, mesh);
      const coupled::Residual r(d, volume);
      rep.scaled_residual = scaled_steady_residual(r, x);
      if (!(rep.scaled_residual <= kCoupledSteadyTol)) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "final scaled residual %.3g above %.3g", rep.scaled_residual, kCoupledSteadyTol);
        rep.reason = warm_note + buf;
      } else {
        rep.converged = true;
        out.mass_error_rel = (coupled::solids_volume(mesh, x) - volume) / volume;
        const std::vector<coupled::CellClosures> cl = r.closures(x);
        FlowField& f = out.field;
        f = solids_field(x);
        for (int c = 0; c < n; ++c) {
          f.p_s[c] = cl[c].p_s;
          f.theta[c] = cl[c].theta;
          f.mu_s[c] = cl[c].mu;
        }
      }
    }
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    rep.reason = std::string("the coupled step threw: ") + e.what();
  }
  rep.wall_time_s = seconds_since(t0);
  return out;
}

}  // namespace drumcal
