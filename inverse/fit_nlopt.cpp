/// \file fit_nlopt.cpp
/// The only translation unit that includes nlopt.hpp.
#include <nlopt.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

#include "optimizers.hpp"

namespace drumcal::inverse {

namespace {

nlopt::algorithm algorithm_of(const std::string& name) {
  if (name == "bobyqa") return nlopt::LN_BOBYQA;
  if (name == "cobyla") return nlopt::LN_COBYLA;
  if (name == "sbplx") return nlopt::LN_SBPLX;
  if (name == "direct_l") return nlopt::GN_DIRECT_L;
  if (name == "crs2_lm") return nlopt::GN_CRS2_LM;
  if (name == "isres") return nlopt::GN_ISRES;
  if (name == "mlsl_lds") return nlopt::G_MLSL_LDS;
  if (name == "slsqp") return nlopt::LD_SLSQP;
  if (name == "mma") return nlopt::LD_MMA;
  if (name == "lbfgs") return nlopt::LD_LBFGS;
  throw std::invalid_argument("not an NLopt optimizer: " + name);
}

struct ObjectiveData {
  Engine* engine = nullptr;
  const OptimizerOptions* opt = nullptr;
  std::string stage;
  int threads = 1;
  long requested = 0;
  long budget = 0;  ///< points; a gradient call that would pass it ends the run (max_evaluations)
  bool budget_hit = false;
  double best = std::numeric_limits<double>::infinity();
  std::vector<double> best_u;
  Engine::StopRequest stop;  ///< set when the engine's stop check ended the run
};

/// The misfit 0.5 r^T r and, for the gradient-based algorithms (slsqp, mma, lbfgs: NLopt passes
/// grad), its gradient J^T r with the engine's Jacobian (exact with optimizer.derivatives =
/// "exact", else central differences of half-width fd_step).
double objective(unsigned n, const double* x, double* grad, void* data) {
  auto* d = static_cast<ObjectiveData*>(data);
  if (grad) std::fill(grad, grad + n, 0.0);
  std::vector<double> u(x, x + n);
  for (double& v : u) v = std::clamp(v, 0.0, 1.0);
  d->stop = d->engine->stop_request();
  if (d->stop.requested()) throw nlopt::forced_stop();  // NLopt's own way to end a run early
  if (grad) {
    const long cost = d->engine->exact_derivatives() ? 1 : 2 * static_cast<long>(n) + 1;
    if (d->requested + cost > d->budget && d->requested > 0) {
      d->budget_hit = true;
      throw nlopt::forced_stop();
    }
    const auto jac = d->engine->jacobian(u, d->opt->fd_step, d->stage + " (gradient)", d->threads);
    d->requested += jac.method == "exact" ? 1 : 2 * static_cast<long>(n) + 1;
    if (jac.ok) {
      const Eigen::VectorXd g = jac.J.transpose() * jac.r;
      for (unsigned j = 0; j < n; ++j) grad[j] = g[static_cast<Eigen::Index>(j)];
    }
  } else {
    ++d->requested;
  }
  const auto ev = d->engine->evaluate(u, d->stage, d->threads);  // cached after a Jacobian
  if (!ev->ok) {
    // Penalty for a failed point: large but finite, and tied to the misfits seen, so the
    // model-based codes (BOBYQA, COBYLA) are not wrecked by an astronomical value.
    return d->opt->failure_penalty_factor * std::max(1.0, d->engine->worst_ok_misfit());
  }
  if (ev->misfit < d->best) {
    d->best = ev->misfit;
    d->best_u = u;
  }
  return ev->misfit;
}

}  // namespace

LocalRun run_nlopt(Engine& engine, const std::vector<double>& u0, const OptimizerOptions& opt,
                   long budget, const std::string& stage, int threads) {
  LocalRun run = local_run_from(opt.name, stage, u0);
  const unsigned n = static_cast<unsigned>(u0.size());
  ObjectiveData data;
  data.engine = &engine;
  data.opt = &opt;
  data.stage = stage;
  data.threads = threads;
  data.budget = budget;
  std::vector<double> x = u0;
  try {
    const nlopt::algorithm alg = algorithm_of(opt.name);
    nlopt::opt o(alg, n);
    o.set_lower_bounds(std::vector<double>(n, 0.0));
    o.set_upper_bounds(std::vector<double>(n, 1.0));
    o.set_min_objective(objective, &data);
    o.set_maxeval(static_cast<int>(std::max<long>(1, budget)));
    o.set_ftol_rel(opt.function_tolerance);
    o.set_xtol_rel(opt.parameter_tolerance);
    nlopt::srand(opt.seed);  // CRS2, ISRES and MLSL are randomised: make runs repeatable
    if (opt.name == "mlsl_lds") {
      nlopt::opt local(algorithm_of(opt.local_optimizer), n);
      local.set_ftol_rel(opt.function_tolerance);
      local.set_xtol_rel(opt.parameter_tolerance);
      local.set_initial_step(opt.initial_step);
      o.set_local_optimizer(local);
    } else if (opt.name == "bobyqa" || opt.name == "cobyla" || opt.name == "sbplx") {
      o.set_initial_step(opt.initial_step);
    }
    double f = 0;
    const nlopt::result res = o.optimize(x, f);
    switch (res) {
      case nlopt::MAXEVAL_REACHED: run.status = "max_evaluations"; break;
      case nlopt::SUCCESS:
      case nlopt::STOPVAL_REACHED:
      case nlopt::FTOL_REACHED:
      case nlopt::XTOL_REACHED: run.status = "converged"; break;
      default: run.status = "stopped"; break;
    }
    run.message = "nlopt result " + std::to_string(static_cast<int>(res));
    if (res == nlopt::FTOL_REACHED) run.message = "function tolerance reached";
    if (res == nlopt::XTOL_REACHED) run.message = "parameter tolerance reached";
    if (res == nlopt::MAXEVAL_REACHED) run.message = "evaluation budget reached (" + std::to_string(budget) + " points)";
  } catch (const nlopt::forced_stop&) {
    run.status = data.stop.requested() ? data.stop.status : data.budget_hit ? "max_evaluations" : "stopped";
    run.message = data.stop.requested() ? data.stop.message
                  : data.budget_hit     ? "evaluation budget reached (" + std::to_string(budget) + " points)"
                                        : "nlopt forced stop";
  } catch (const nlopt::roundoff_limited& e) {
    run.status = "converged";
    run.message = std::string("stopped by round-off: ") + e.what();
  } catch (const std::exception& e) {
    run.status = "failed";
    run.message = std::string("nlopt: ") + e.what();
  }
  run.points_requested = data.requested;
  run.iterations = static_cast<int>(data.requested);
  if (!data.best_u.empty()) {
    run.u = data.best_u;
    run.misfit = data.best;
  } else {
    run.u = x;
    run.misfit = std::numeric_limits<double>::infinity();
    if (run.status != "failed") {
      run.status = "failed";
      run.message += "; no successful evaluation";
    }
  }
  return run;
}

}  // namespace drumcal::inverse
