#include "fit.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <limits>
#include <memory>
#include <numeric>
#include <random>
#include <sstream>
#include <thread>

#include "common/number_format.hpp"
#include "common/progress.hpp"

namespace drumcal::inverse {

namespace {

std::string fmt(double v, int prec = 3) { return format_significant(v, prec); }

}  // namespace

bool is_global_optimizer(const std::string& c) {
  return c == "direct_l" || c == "crs2_lm" || c == "isres" || c == "mlsl_lds";
}

std::vector<std::vector<double>> multistart_design(size_t n, size_t count, const std::string& kind,
                                                   unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<std::vector<double>> pts(count, std::vector<double>(n));
  if (kind == "random") {
    for (auto& p : pts)
      for (double& v : p) v = uni(rng);
    return pts;
  }
  // Latin hypercube: each coordinate takes each of the `count` strata exactly once.
  for (size_t j = 0; j < n; ++j) {
    std::vector<size_t> perm(count);
    std::iota(perm.begin(), perm.end(), size_t{0});
    std::shuffle(perm.begin(), perm.end(), rng);
    for (size_t k = 0; k < count; ++k)
      pts[k][j] = (static_cast<double>(perm[k]) + uni(rng)) / static_cast<double>(count);
  }
  return pts;
}

Identifiability identifiability_from_jacobian(const ParameterSpace& space,
                                              const std::vector<double>& u,
                                              const Eigen::MatrixXd& J, const Eigen::VectorXd& r,
                                              double flag_ratio) {
  return identifiability_from_jacobian(space.parameters(), u, J, r, flag_ratio);
}

Identifiability expand_identifiability(const Identifiability& k, const std::vector<Eigen::Index>& known,
                                       Eigen::Index n) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Identifiability id = k;
  const Eigen::Index nk = static_cast<Eigen::Index>(known.size());
  auto full = [&](const Eigen::MatrixXd& m) {
    Eigen::MatrixXd f = Eigen::MatrixXd::Constant(n, n, nan);
    for (Eigen::Index a = 0; a < nk; ++a)
      for (Eigen::Index b = 0; b < nk; ++b) f(known[a], known[b]) = m(a, b);
    return f;
  };
  id.covariance_scaled = full(k.covariance_scaled);
  id.covariance = full(k.covariance);
  id.correlation = full(k.correlation);
  id.std = Eigen::VectorXd::Constant(n, nan);
  id.poorly_determined_parameter.assign(static_cast<size_t>(n), false);
  for (Eigen::Index a = 0; a < nk; ++a) {
    id.std(known[a]) = k.std(a);
    id.poorly_determined_parameter[static_cast<size_t>(known[a])] = k.poorly_determined_parameter[static_cast<size_t>(a)];
  }
  for (auto& c : id.combinations) {
    std::vector<double> v(static_cast<size_t>(n), 0.0);
    for (Eigen::Index a = 0; a < nk; ++a) v[static_cast<size_t>(known[a])] = c.vector[static_cast<size_t>(a)];
    c.vector = v;
  }
  return id;
}

Identifiability identifiability_from_jacobian(const std::vector<FitParameter>& space,
                                              const std::vector<double>& u,
                                              const Eigen::MatrixXd& J, const Eigen::VectorXd& r,
                                              double flag_ratio) {
  Identifiability id;
  const Eigen::Index n = J.cols();
  const Eigen::Index m = J.rows();
  id.jacobian = J;
  id.dof = static_cast<int>(m - n);
  const double misfit = 0.5 * r.squaredNorm();
  id.reduced_chi2 = m > n ? 2.0 * misfit / static_cast<double>(m - n)
                          : std::numeric_limits<double>::quiet_NaN();

  // SVD of the scaled Jacobian (Eigen): the singular values and the parameter combinations.
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(J, Eigen::ComputeFullV);
  const Eigen::VectorXd s = svd.singularValues();
  const double smax = s.size() ? s(0) : 0.0;
  id.poorly_determined_parameter.assign(static_cast<size_t>(n), false);
  for (Eigen::Index i = 0; i < n; ++i) {
    Combination c;
    c.singular_value = i < s.size() ? s(i) : 0.0;
    c.ratio = smax > 0 ? c.singular_value / smax : 0.0;
    Eigen::VectorXd v = svd.matrixV().col(i);
    // Sign convention: the largest component positive.
    Eigen::Index imax = 0;
    v.cwiseAbs().maxCoeff(&imax);
    if (v(imax) < 0) v = -v;
    c.vector.assign(v.data(), v.data() + n);
    std::vector<Eigen::Index> order(static_cast<size_t>(n));
    std::iota(order.begin(), order.end(), Eigen::Index{0});
    std::sort(order.begin(), order.end(),
              [&](Eigen::Index a, Eigen::Index b) { return std::fabs(v(a)) > std::fabs(v(b)); });
    for (Eigen::Index k : order) {
      if (std::fabs(v(k)) < 0.1 && !c.text.empty()) continue;
      char buf[32];
      std::snprintf(buf, sizeof buf, "%+.2f ", v(k));
      c.text += (c.text.empty() ? "" : " ") + std::string(buf) + space[static_cast<size_t>(k)].label();
    }
    c.poorly_determined = !(c.ratio >= flag_ratio);
    if (c.poorly_determined) {
      for (Eigen::Index k = 0; k < n; ++k)
        if (std::fabs(v(k)) > 0.3) id.poorly_determined_parameter[static_cast<size_t>(k)] = true;
      if (c.ratio < 1e-10) {
        id.rank_deficient = true;
        id.flags.push_back("NOT DETERMINED: the targets do not constrain the combination [" +
                           c.text + "] (scaled units) at all (singular value ratio " +
                           fmt(c.ratio, 2) + "): only the orthogonal combinations are fitted.");
      } else {
        id.flags.push_back(
            "POORLY DETERMINED: the combination [" + c.text +
            "] (scaled units) has singular value ratio " + fmt(c.ratio, 2) + " < " +
            fmt(flag_ratio, 2) + ": moving " + fmt(1.0 / c.singular_value, 3) +
            " (fraction of the bounds' range) along it raises the misfit by only 0.5.");
      }
    }
    id.combinations.push_back(std::move(c));
  }

  // Covariance of the scaled parameters: ceres::Covariance, Eigen pseudo-inverse as fallback.
  std::string msg;
  Eigen::MatrixXd cu;
  if (ceres_covariance(J, r, &cu, &msg)) {
    id.covariance_method = msg;
  } else {
    Eigen::VectorXd inv2 = Eigen::VectorXd::Zero(n);
    for (Eigen::Index i = 0; i < std::min<Eigen::Index>(n, s.size()); ++i)
      if (smax > 0 && s(i) / smax > 1e-7) inv2(i) = 1.0 / (s(i) * s(i));
    cu = svd.matrixV() * inv2.asDiagonal() * svd.matrixV().transpose();
    id.covariance_method = msg + "; Eigen SVD pseudo-inverse used instead";
  }
  if (id.rank_deficient)
    id.covariance_method += " [rank-deficient: pseudo-inverse, so the standard deviations are "
                            "lower bounds; the variance along the NOT DETERMINED combination is "
                            "unbounded]";
  id.covariance_scaled = cu;
  Eigen::VectorXd d(n);
  for (Eigen::Index i = 0; i < n; ++i) d(i) = space[static_cast<size_t>(i)].dx_du(u[static_cast<size_t>(i)]);
  id.covariance = d.asDiagonal() * cu * d.asDiagonal();
  id.std = id.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
  id.correlation = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) {
      const double den = std::sqrt(std::max(0.0, cu(i, i) * cu(j, j)));
      id.correlation(i, j) = den > 0 ? cu(i, j) / den : (i == j ? 1.0 : 0.0);
    }
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& p = space[static_cast<size_t>(i)];
    const double ui = u[static_cast<size_t>(i)];
    if (ui <= 1e-6 || ui >= 1 - 1e-6)
      id.flags.push_back(p.label() + " is at its " + (ui <= 1e-6 ? "lower" : "upper") +
                         " bound: the optimum may lie outside the bounds; the covariance treats "
                         "it as free.");
    if (!id.poorly_determined_parameter[static_cast<size_t>(i)] && std::sqrt(cu(i, i)) > 0.5)
      id.flags.push_back(p.label() + ": standard deviation is more than half its bounds' range.");
    for (Eigen::Index j = i + 1; j < n; ++j)
      if (std::fabs(id.correlation(i, j)) > 0.95)
        id.flags.push_back(p.label() + " and " + space[static_cast<size_t>(j)].label() +
                           " are strongly correlated (" + fmt(id.correlation(i, j), 3) + ").");
  }
  id.ok = true;
  return id;
}

Identifiability analyse_identifiability(Engine& engine, const std::vector<double>& u, double h,
                                        double flag_ratio, int threads) {
  const auto jac = engine.jacobian(u, h, "covariance", threads);
  if (!jac.ok) {
    Identifiability id;
    id.message = "Jacobian at the optimum failed: " + jac.reason;
    return id;
  }
  const ParameterSpace& space = engine.space();
  const Eigen::Index n = jac.J.cols();
  std::vector<bool> unknown(static_cast<size_t>(n), false);
  for (int j : jac.failed_column_index) unknown[static_cast<size_t>(j)] = true;
  std::vector<Eigen::Index> known;
  for (Eigen::Index j = 0; j < n; ++j)
    if (!unknown[static_cast<size_t>(j)]) known.push_back(j);
  if (known.empty()) {
    Identifiability id;
    id.message = "every Jacobian column failed at the optimum (e.g. " + jac.failed_column_reason.front() + ")";
    id.failed_columns = jac.failed_columns;
    return id;
  }
  Identifiability id;
  if (jac.failed_column_index.empty()) {
    id = identifiability_from_jacobian(space, u, jac.J, jac.r, flag_ratio);
    id.unknown_parameter = unknown;
  } else {
    // The analysis of the measured columns only, expanded back to every parameter.
    std::vector<FitParameter> kp;
    std::vector<double> ku;
    Eigen::MatrixXd kJ(jac.J.rows(), static_cast<Eigen::Index>(known.size()));
    for (size_t k = 0; k < known.size(); ++k) {
      kp.push_back(space[static_cast<size_t>(known[k])]);
      ku.push_back(u[static_cast<size_t>(known[k])]);
      kJ.col(static_cast<Eigen::Index>(k)) = jac.J.col(known[k]);
    }
    const Identifiability kid = identifiability_from_jacobian(kp, ku, kJ, jac.r, flag_ratio);
    id = expand_identifiability(kid, known, n);
    id.jacobian = jac.J;
    id.unknown_parameter = unknown;
    for (size_t f = 0; f < jac.failed_column_index.size(); ++f)
      id.flags.push_back("SENSITIVITY UNKNOWN: both finite-difference points of " +
                         space[static_cast<size_t>(jac.failed_column_index[f])].label() +
                         " failed (" + jac.failed_column_reason[f] +
                         "), so the analysis leaves it out; its standard deviation is unknown.");
  }
  id.one_sided_columns = jac.one_sided_columns;
  id.failed_columns = jac.failed_columns;
  id.jacobian_method = jac.method + (jac.fallback_reason.empty() ? "" : " (exact derivatives not available: " +
                                                                         jac.fallback_reason + ")");
  return id;
}

// Over 120 lines: the start points, the concurrent optimiser runs over them and the best-run record share the fit state.
FitResult run_fit(const FitSpec& spec_in, const Targets& targets, const ForwardModel& model,
                  const FitRunOptions& ro) {
  FitSpec spec = spec_in;
  if (!ro.optimizer.empty()) spec.optimizer.name = canonical_optimizer_name(ro.optimizer);
  const OptimizerOptions& opt = spec.optimizer;
  ParameterSpace space(spec);
  Engine engine(model, spec.fidelity, targets, spec, space, spec.threads);
  ProgressLine progress("fit " + opt.name, opt.max_evaluations, "points");
  progress.set_enabled(ro.progress);
  engine.set_progress(&progress);
  if (ro.on_point) engine.set_point_observer(ro.on_point);
  const double max_wall = spec.optimizer.max_wall_time_s;
  auto told = std::make_shared<std::atomic<bool>>(false);
  engine.set_stop_check([&engine, interrupt = ro.interrupt, max_wall, told]() -> Engine::StopRequest {
    if (interrupt && interrupt->load() != 0) {
      if (!told->exchange(true))
        std::fprintf(stderr, "\ndrumcal: signal %d: stopping once the running evaluations finish "
                             "(send it again to abort at once)\n", interrupt->load());
      const int sig = interrupt->load();
      const std::string name = sig == SIGINT ? " (SIGINT)" : sig == SIGTERM ? " (SIGTERM)" : "";
      return {"stopped", "signal " + std::to_string(sig) + name +
                             ": the best point so far is the result"};
    }
    if (max_wall > 0 && engine.elapsed_s() >= max_wall)
      return {"max_wall_time", "wall-time budget reached (" + fmt(max_wall, 6) + " s)"};
    return {};
  });

  FitResult res;
  res.optimizer = opt.name;
  res.model_name = model.name();
  res.parameters = space.parameters();
  res.residual_info = engine.residual_info();
  res.threads = spec.threads;

  // 1. Start points: the spec's start, then a seeded design (local optimisers only).
  std::vector<std::vector<double>> starts = {space.start_scaled()};
  const bool global = is_global_optimizer(opt.name);
  if (!global && opt.multistart > 1) {
    auto more = multistart_design(space.size(), static_cast<size_t>(opt.multistart - 1),
                                  opt.multistart_design, opt.seed);
    starts.insert(starts.end(), more.begin(), more.end());
  }
  // Evaluate all starts as one concurrent batch (gives the initial misfit, fills the cache).
  const auto start_evals = engine.evaluate(starts, "start");
  res.start = start_evals.front();
  res.initial_misfit = res.start->misfit;

  // 2. Optimiser runs, concurrent over starts; threads split between concurrent runs.
  const long budget = std::max<long>(1, opt.max_evaluations / static_cast<long>(starts.size()));
  const int concurrent = std::max(1, std::min<int>(spec.threads, static_cast<int>(starts.size())));
  const int per_run_threads = std::max(1, spec.threads / concurrent);
  res.runs.resize(starts.size());
  std::atomic<size_t> next{0};
  auto worker = [&] {
    for (size_t k = next++; k < starts.size(); k = next++) {
      const std::string stage = opt.name + " start " + std::to_string(k);
      // The record of a start that was not optimised: it ends at its start point.
      auto not_run = [&](double misfit, const std::string& status, const std::string& message) {
        LocalRun r = local_run_from(opt.name, stage, starts[k]);
        r.u = starts[k];
        r.misfit = misfit;
        r.status = status;
        r.message = message;
        return r;
      };
      if (const auto stop = engine.stop_request(); stop.requested()) {
        // Stopped before this start's run began.
        res.runs[k] = not_run(start_evals[k]->misfit, stop.status, stop.message + "; this start was not run");
        continue;
      }
      if (!start_evals[k]->ok && !global) {
        // A local optimiser cannot start from a failed point: record and move on.
        res.runs[k] = not_run(std::numeric_limits<double>::infinity(), "failed",
                              "start point failed: " + start_evals[k]->reason);
        continue;
      }
      try {
        res.runs[k] = is_ceres_optimizer(opt.name)
                          ? run_ceres(engine, starts[k], opt, budget, stage, per_run_threads)
                          : run_nlopt(engine, starts[k], opt, budget, stage, per_run_threads);
      } catch (const std::exception& e) {  // an optimiser error is a failed run, not a crash
        res.runs[k] = not_run(std::numeric_limits<double>::infinity(), "failed", e.what());
      }
    }
  };
  if (concurrent == 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < concurrent; ++t) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
  }

  // 3. The best point evaluated, and the status of the run that got closest to it.
  res.best = engine.best();
  const LocalRun* best_run = nullptr;
  for (const auto& r : res.runs)
    if (!best_run || r.misfit < best_run->misfit) best_run = &r;
  if (!res.best) {
    res.status = "failed";
    res.message = "no successful evaluation";
    if (best_run) res.message += "; " + best_run->message;
    res.u = starts.front();
    res.x = space.to_physical(res.u);
    res.misfit = std::numeric_limits<double>::infinity();
    res.ident.message = "no successful evaluation, so no Jacobian at an optimum";
  } else {
    res.u = res.best->u;
    res.x = res.best->x;
    res.misfit = res.best->misfit;
    res.status = best_run ? best_run->status : "failed";
    res.message = best_run ? best_run->message : "";
    if (res.status == "failed") res.status = "stopped";  // a usable point exists
    // 4. How well determined, at the best point (not after a signal: the user wants out now).
    const double h = opt.covariance_fd_step > 0 ? opt.covariance_fd_step : opt.fd_step;
    if (ro.interrupt && ro.interrupt->load() != 0)
      res.ident.message = "skipped: " + engine.stop_request().message;
    else
      res.ident = analyse_identifiability(engine, res.u, h, opt.svd_flag_ratio, spec.threads);
    if (res.ident.ok && res.ident.jacobian_method == "exact" && !(ro.interrupt && ro.interrupt->load() != 0)) {
      // The central-difference analysis beside the exact one (2n + 1 more points).
      const auto jc = engine.central_jacobian(res.u, h, "covariance (central differences, for comparison)",
                                              spec.threads);
      if (jc.ok && jc.failed_columns == 0) {
        res.ident_central = identifiability_from_jacobian(space, res.u, jc.J, jc.r, opt.svd_flag_ratio);
        res.jacobian_exact_vs_central =
            (res.ident.jacobian - jc.J).cwiseAbs().maxCoeff() / std::max(jc.J.cwiseAbs().maxCoeff(), 1e-300);
      }
    }
  }
  progress.finish_at(static_cast<double>(engine.points()), "best misfit " + fmt(res.misfit, 6));
  res.history = engine.history();
  res.points = engine.points();
  res.case_solves = engine.case_solves();
  res.exact_jacobians = engine.exact_jacobians();
  res.fallback_jacobians = engine.fallback_jacobians();
  res.first_fallback_reason = engine.first_fallback_reason();
  res.case_cache_hits = engine.case_cache_hits();
  res.point_cache_hits = engine.point_cache_hits();
  res.failed_points = engine.failed_points();
  res.wall_time_s = engine.elapsed_s();
  res.observer_error = engine.observer_error();
  return res;
}

}  // namespace drumcal::inverse
