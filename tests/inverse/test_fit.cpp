// The fitting engine and optimisers on analytic test models through the ForwardModel interface:
// synthetic twin on drum_surrogate (Ceres LM and BOBYQA recover the truth within 2 %), Rosenbrock
// to (1,1), a model failing in part of the space, the cache, warm starts, the covariance of a
// linear model against (J^T J)^-1, and the SVD flag of an unidentifiable combination.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <sstream>
#include <map>
#include <mutex>
#include <string>

#include "analytic_models.hpp"
#include "engine.hpp"
#include "fit.hpp"
#include "fit_output.hpp"
#include "fit_spec.hpp"
#include "targets.hpp"

using namespace drumcal;
using namespace drumcal::inverse;

namespace {

ParameterSpec param(const std::string& key, double lo, double hi, Scale sc, std::vector<double> start,
                    bool per_speed = false) {
  ParameterSpec p;
  p.key = key;
  p.lo = lo;
  p.hi = hi;
  p.scale = sc;
  p.start = std::move(start);
  p.per_speed = per_speed;
  return p;
}

/// Targets with the profile points of the DEM data (r/R from 0.21 to 1), sigmas as the policy.
Targets placeholder_targets(const std::vector<double>& speeds) {
  Targets t;
  t.file = "synthetic";
  t.provenance.source = "synthetic twin";
  for (double rpm : speeds) {
    SpeedTarget s;
    s.rpm = rpm;
    s.angle_sigma_deg = 0.5;
    for (int i = 4; i <= 19; ++i) s.profile.push_back({i / 19.0, 0.0, 0.01});
    t.speeds.push_back(s);
  }
  return t;
}

/// Replaces the target values by the model's outputs at physical parameters x_true.
Targets twin_targets(const ForwardModel& model, const FitSpec& spec, const std::vector<double>& x_true) {
  Targets t = placeholder_targets(spec.speeds);
  ParameterSpace space(spec);
  Engine engine(model, spec.fidelity, t, spec, space, 1);
  std::vector<double> u(space.size());
  for (size_t i = 0; i < u.size(); ++i) u[i] = space[i].to_scaled(x_true[i]);
  const auto ev = engine.evaluate(u, "truth");
  EXPECT_TRUE(ev->ok) << ev->reason;
  size_t k = 0;
  for (size_t s = 0; s < t.speeds.size(); ++s) {
    t.speeds[s].angle_deg = ev->residuals[k++] * 0.5;
    for (auto& p : t.speeds[s].profile) p.u_t = ev->residuals[k++] * 0.01;
  }
  return t;
}

FitSpec surrogate_spec(std::vector<double> speeds, const std::string& optimizer) {
  FitSpec s;
  s.file = "test-spec";
  s.model = "drum_surrogate";
  s.speeds = std::move(speeds);
  s.threads = 2;
  // Distant start: every parameter far from the truth (0.35, 0.2, 0.3, 25).
  s.parameters = {param("models.friction.k_lo", 0.05, 2.0, Scale::kLog, {0.9}),
                  param("models.friction.k_hi", 0.02, 2.0, Scale::kLog, {0.6}),
                  param("wall.specularity", 0.001, 1.0, Scale::kLog, {0.05}),
                  param("wall.friction_angle_deg", 10, 60, Scale::kLinear, {45})};
  s.optimizer.name = optimizer;
  s.optimizer.max_evaluations = 3000;
  s.optimizer.function_tolerance = 1e-14;
  s.optimizer.parameter_tolerance = 1e-10;
  return s;
}

const std::vector<double> kTruth = {0.35, 0.2, 0.3, 25.0};

/// Counts evaluate_case calls per (rpm, parameter point); optionally hands out state tokens and
/// records the warm start each call received.
class CountingModel final : public ForwardModel {
 public:
  explicit CountingModel(const ForwardModel& inner, bool tokens = false) : inner_(inner), tokens_(tokens) {}
  CaseResult evaluate_case(const Case& c, const Fidelity& f) const override {
    CaseResult r = inner_.evaluate_case(c, f);
    std::lock_guard<std::mutex> lock(m_);
    ++counts_[{c.rpm, c.parameters}];
    if (tokens_) {
      auto id = std::make_shared<int>(static_cast<int>(ids_.size()));
      ids_.push_back(id);
      // Aliasing constructor: an opaque token (SolverState is never dereferenced by the engine).
      r.state = std::shared_ptr<const SolverState>(id, reinterpret_cast<const SolverState*>(id.get()));
      received_.push_back(c.warm_start ? *reinterpret_cast<const int*>(c.warm_start.get()) : -1);
    }
    return r;
  }
  std::vector<std::string> parameter_keys() const override { return inner_.parameter_keys(); }
  std::string name() const override { return "counting(" + inner_.name() + ")"; }
  std::map<std::pair<double, ParameterPoint>, int> counts() const {
    std::lock_guard<std::mutex> lock(m_);
    return counts_;
  }
  std::vector<int> received() const {
    std::lock_guard<std::mutex> lock(m_);
    return received_;
  }

 private:
  const ForwardModel& inner_;
  bool tokens_;
  mutable std::mutex m_;
  mutable std::map<std::pair<double, ParameterPoint>, int> counts_;
  mutable std::vector<std::shared_ptr<int>> ids_;
  mutable std::vector<int> received_;
};

/// Linear test model: angle = 3a - b + 0.5c, profile u(r) = a r + s b r^2 + c (1 - r) with
/// s = rpm/20; `degenerate` makes c enter exactly like a (only a + c is identifiable).
class LinearModel final : public ForwardModel {
 public:
  explicit LinearModel(bool degenerate = false) : degenerate_(degenerate) {}
  CaseResult evaluate_case(const Case& c, const Fidelity&) const override {
    const double a = c.parameters.at("lin.a"), b = c.parameters.at("lin.b"),
                 cc = c.parameters.at("lin.c");
    const double s = c.rpm / 20.0;
    CaseResult r;
    r.rpm = c.rpm;
    r.ok = true;
    r.mode = "analytic";
    if (degenerate_) {
      r.angle_of_repose_deg = 3 * (a + cc) - b;
      for (double x : {0.25, 0.5, 0.75, 1.0}) r.profile.push_back({x, (a + cc) * x + s * b * x * x});
    } else {
      r.angle_of_repose_deg = 3 * a - b + 0.5 * cc;
      for (double x : {0.25, 0.5, 0.75, 1.0})
        r.profile.push_back({x, a * x + s * b * x * x + cc * (1 - x)});
    }
    return r;
  }
  std::vector<std::string> parameter_keys() const override { return {"lin.a", "lin.b", "lin.c"}; }
  std::string name() const override { return "linear (test model)"; }

 private:
  bool degenerate_;
};

FitSpec linear_spec() {
  FitSpec s;
  s.file = "linear-spec";
  s.speeds = {20, 40};
  s.threads = 1;
  s.parameters = {param("lin.a", -5, 5, Scale::kLinear, {1.0}), param("lin.b", -5, 5, Scale::kLinear, {-1.0}),
                  param("lin.c", -5, 5, Scale::kLinear, {0.5})};
  s.optimizer.name = "ceres_lm";
  s.optimizer.max_evaluations = 200;
  return s;
}

Targets linear_targets(const std::vector<double>& speeds) {
  Targets t;
  t.file = "linear-targets";
  for (double rpm : speeds) {
    SpeedTarget s;
    s.rpm = rpm;
    s.angle_deg = 1.5;
    s.angle_sigma_deg = 0.7;
    const double sig[4] = {0.1, 0.2, 0.05, 0.3};
    const double val[4] = {0.3, -0.2, 0.4, 0.9};
    for (int i = 0; i < 4; ++i) s.profile.push_back({0.25 * (i + 1), val[i] * rpm / 20, sig[i]});
    t.speeds.push_back(s);
  }
  return t;
}

/// Rosenbrock's targets (angle 0 +- 1, u_t(0.5) = 0 +- 1) and a spec from (-1.2, 1) in [-2, 2]^2.
Targets rosenbrock_targets() {
  Targets t;
  t.file = "rosenbrock-targets";
  SpeedTarget s;
  s.rpm = 20;
  s.angle_deg = 0;
  s.angle_sigma_deg = 1;
  s.profile = {{0.5, 0.0, 1.0}};
  t.speeds = {s};
  return t;
}
FitSpec rosenbrock_spec(const std::string& optimizer, const std::string& derivatives = "central") {
  FitSpec spec;
  spec.file = "rosenbrock-spec";
  spec.speeds = {20};
  spec.threads = 1;
  spec.parameters = {param("rosenbrock.x", -2, 2, Scale::kLinear, {-1.2}),
                     param("rosenbrock.y", -2, 2, Scale::kLinear, {1.0})};
  spec.optimizer.name = optimizer;
  spec.optimizer.max_evaluations = 4000;
  spec.optimizer.function_tolerance = 1e-15;
  spec.optimizer.parameter_tolerance = 1e-12;
  spec.optimizer.derivatives = derivatives;
  return spec;
}

}  // namespace

TEST(InverseFit, SyntheticTwinRecoveredByCeresLmAndBobyqa) {
  const auto model = make_analytic_model("drum_surrogate");
  for (const char* opt : {"ceres_lm", "bobyqa"}) {
    FitSpec spec = surrogate_spec({20, 42, 65}, opt);
    const Targets targets = twin_targets(*model, spec, kTruth);
    FitRunOptions ro;
    ro.progress = false;
    const FitResult r = run_fit(spec, targets, *model, ro);
    EXPECT_NE(r.status, "failed") << opt << ": " << r.message;
    ASSERT_EQ(r.x.size(), 4u);
    for (size_t i = 0; i < 4; ++i)
      EXPECT_NEAR(r.x[i], kTruth[i], 0.02 * kTruth[i]) << opt << " " << r.parameters[i].label();
    EXPECT_LT(r.misfit, 1e-6) << opt;
    EXPECT_GT(r.initial_misfit, 100.0) << opt;  // the start really was distant
    // With three speeds nothing is flagged as poorly determined.
    ASSERT_TRUE(r.ident.ok);
    for (const auto& c : r.ident.combinations) EXPECT_FALSE(c.poorly_determined) << opt << " " << c.text;
    std::printf("[twin %s] points %ld, solves %ld, misfit %.3g, x = %.5f %.5f %.5f %.4f\n", opt, r.points,
                r.case_solves, r.misfit, r.x[0], r.x[1], r.x[2], r.x[3]);
  }
}

TEST(InverseFit, RosenbrockThroughTheSameInterfaceConvergesToOneOne) {
  const auto model = make_analytic_model("rosenbrock");
  const Targets t = rosenbrock_targets();
  for (const char* opt : {"ceres_lm", "ceres_dogleg", "bobyqa", "sbplx"}) {
    const FitSpec spec = rosenbrock_spec(opt);
    FitRunOptions ro;
    ro.progress = false;
    const FitResult r = run_fit(spec, t, *model, ro);
    EXPECT_NEAR(r.x[0], 1.0, 1e-3) << opt;
    EXPECT_NEAR(r.x[1], 1.0, 2e-3) << opt;
    EXPECT_LT(r.misfit, 1e-6) << opt;
    EXPECT_NEAR(r.initial_misfit, 0.5 * (100 * 0.44 * 0.44 + 2.2 * 2.2), 1e-9);
    std::printf("[rosenbrock %s] points %ld, x = (%.6f, %.6f), misfit %.3g\n", opt, r.points, r.x[0],
                r.x[1], r.misfit);
  }
}

TEST(InverseFit, ExactDerivativesGiveTheCentralJacobianAndFewerPoints) {
  // Rosenbrock's closed-form output derivatives through optimizer.derivatives = "exact": the
  // engine's Jacobian (chain rule through the scaled parameters and the profile interpolation)
  // equals the central-difference one, and Ceres converges to (1, 1) on one point per Jacobian.
  const auto model = make_analytic_model("rosenbrock");
  const Targets t = rosenbrock_targets();
  auto spec_with = [](const std::string& derivatives) { return rosenbrock_spec("ceres_lm", derivatives); };
  {
    const FitSpec exact = spec_with("exact"), central = spec_with("central");
    const ParameterSpace space(exact);
    Engine e_exact(*model, Fidelity{}, t, exact, space, 1), e_central(*model, Fidelity{}, t, central, space, 1);
    const std::vector<double> u = {0.3, 0.65};
    const auto je = e_exact.jacobian(u, 1e-4, "test");
    const auto jc = e_central.jacobian(u, 1e-4, "test");
    ASSERT_TRUE(je.ok && jc.ok);
    EXPECT_EQ(je.method, "exact");
    EXPECT_EQ(jc.method, "central differences");
    EXPECT_LT((je.J - jc.J).cwiseAbs().maxCoeff(), 1e-6 * jc.J.cwiseAbs().maxCoeff());
    EXPECT_EQ(e_exact.points(), 1);   // the exact Jacobian costs its point only
    EXPECT_EQ(e_central.points(), 5); // 2n + 1
  }
  FitRunOptions ro;
  ro.progress = false;
  const FitResult re = run_fit(spec_with("exact"), t, *model, ro);
  const FitResult rc = run_fit(spec_with("central"), t, *model, ro);
  EXPECT_NEAR(re.x[0], 1.0, 1e-3);
  EXPECT_NEAR(re.x[1], 1.0, 2e-3);
  EXPECT_GT(re.exact_jacobians, 0);
  EXPECT_EQ(re.fallback_jacobians, 0);
  EXPECT_EQ(rc.exact_jacobians, 0);
  EXPECT_LT(re.points, rc.points);
  EXPECT_EQ(re.ident.jacobian_method, "exact");
  // The central-difference analysis beside the exact one, at the optimum.
  ASSERT_TRUE(re.ident_central.ok);
  EXPECT_LT(re.jacobian_exact_vs_central, 1e-4);
  EXPECT_FALSE(rc.ident_central.ok);
  std::printf("[rosenbrock exact vs central] points %ld vs %ld, x = (%.6f, %.6f)\n", re.points, rc.points, re.x[0],
              re.x[1]);
}

TEST(InverseFit, GradientBasedNloptAlgorithmsConvergeOnRosenbrockWithExactDerivatives) {
  const auto model = make_analytic_model("rosenbrock");
  const Targets t = rosenbrock_targets();
  for (const char* opt : {"slsqp", "mma", "lbfgs"}) {
    const FitSpec spec = rosenbrock_spec(opt, "exact");
    FitRunOptions ro;
    ro.progress = false;
    const FitResult r = run_fit(spec, t, *model, ro);
    std::printf("[rosenbrock %s, exact gradient] points %ld, x = (%.6f, %.6f), misfit %.3g\n", opt, r.points, r.x[0],
                r.x[1], r.misfit);
    EXPECT_NEAR(r.x[0], 1.0, 1e-3) << opt;
    EXPECT_NEAR(r.x[1], 1.0, 2e-3) << opt;
    EXPECT_GT(r.exact_jacobians, 0) << opt;
  }
}

TEST(InverseFit, ExactDerivativesFallBackToCentralDifferencesAndSayWhy) {
  // The drum surrogate gives no derivatives: every Jacobian falls back, and the fit says why.
  const auto model = make_analytic_model("drum_surrogate");
  FitSpec spec = surrogate_spec({20, 42, 65}, "ceres_lm");
  spec.optimizer.derivatives = "exact";
  spec.optimizer.max_evaluations = 40;
  const Targets targets = twin_targets(*model, spec, kTruth);
  FitRunOptions ro;
  ro.progress = false;
  const FitResult r = run_fit(spec, targets, *model, ro);
  EXPECT_EQ(r.exact_jacobians, 0);
  EXPECT_GT(r.fallback_jacobians, 0);
  EXPECT_NE(r.first_fallback_reason.find("gave no derivatives"), std::string::npos) << r.first_fallback_reason;
  EXPECT_NE(r.ident.jacobian_method.find("central differences (exact derivatives not available"), std::string::npos)
      << r.ident.jacobian_method;
}

TEST(InverseFit, FailingModelFitCompletesAndRecordsFailures) {
  const auto model = make_analytic_model("failing_surrogate");
  for (const char* opt : {"ceres_lm", "bobyqa"}) {
    FitSpec spec = surrogate_spec({20, 42, 65}, opt);
    spec.parameters[2] = param("wall.specularity", 0.01, 0.9, Scale::kLinear, {0.495});
    const Targets targets = twin_targets(*model, spec, kTruth);  // phi = 0.3, in the good part
    FitRunOptions ro;
    ro.progress = false;
    // The live history (written as the fit goes) must end up with exactly the final rows.
    const std::string live_path = ::testing::TempDir() + "drumcal_live_history_" + opt + ".csv";
    LiveHistory live(live_path, spec);
    ro.on_point = live.observer();
    const FitResult r = run_fit(spec, targets, *model, ro);
    EXPECT_NE(r.status, "failed") << opt;
    EXPECT_GT(r.failed_points, 0) << opt;
    EXPECT_TRUE(r.observer_error.empty()) << r.observer_error;
    {
      std::ifstream f(live_path);
      std::stringstream ss;
      ss << f.rdbuf();
      EXPECT_EQ(ss.str(), history_csv_text(r, spec)) << opt;
    }
    live.remove();
    EXPECT_FALSE(std::ifstream(live_path).good());
    int with_reason = 0;
    for (const auto& e : r.history)
      if (!e->ok && e->reason.find("analytic failure region") != std::string::npos &&
          !std::isfinite(e->misfit))
        ++with_reason;
    EXPECT_EQ(with_reason, r.failed_points) << opt;
    EXPECT_NEAR(r.x[2], 0.3, 0.02 * 0.3) << opt;
    // history.csv carries the failures with their reason.
    const std::string csv = history_csv_text(r, spec);
    EXPECT_NE(csv.find(",failed,"), std::string::npos);
    EXPECT_NE(csv.find("analytic failure region"), std::string::npos);
    std::printf("[failing %s] points %ld, failed %ld, phi = %.5f\n", opt, r.points, r.failed_points, r.x[2]);
  }
}

TEST(InverseFit, AThrowingPointObserverIsDroppedAndTheFitGoesOn) {
  const auto model = make_analytic_model("drum_surrogate");
  FitSpec spec = surrogate_spec({20, 42, 65}, "ceres_lm");
  const Targets targets = twin_targets(*model, spec, kTruth);
  FitRunOptions ro;
  ro.progress = false;
  int calls = 0;
  std::vector<long> order;
  ro.on_point = [&](const PointEvaluation& e) {
    order.push_back(e.index);
    if (++calls == 3) throw std::runtime_error("disk full");
  };
  const FitResult r = run_fit(spec, targets, *model, ro);
  EXPECT_EQ(calls, 3);
  EXPECT_EQ(order, (std::vector<long>{0, 1, 2}));  // index order
  EXPECT_EQ(r.observer_error, "disk full");
  EXPECT_GT(r.points, 3);
  EXPECT_NE(r.status, "failed");
}

TEST(InverseFit, AnInterruptEndsTheFitAtTheBestPointSoFarWithoutTheAnalysis) {
  // As a SIGINT does through `drumcal fit`: the flag is set while the optimiser runs.
  const auto model = make_analytic_model("drum_surrogate");
  for (const char* opt : {"ceres_lm", "bobyqa"}) {
    FitSpec spec = surrogate_spec({20, 42, 65}, opt);
    const Targets targets = twin_targets(*model, spec, kTruth);
    std::atomic<int> flag{0};
    FitRunOptions ro;
    ro.progress = false;
    ro.interrupt = &flag;
    ro.on_point = [&](const PointEvaluation& e) {
      if (e.index == 12) flag.store(2);
    };
    const FitResult r = run_fit(spec, targets, *model, ro);
    EXPECT_EQ(r.status, "stopped") << opt;
    EXPECT_EQ(r.message, "signal 2 (SIGINT): the best point so far is the result");
    // Ceres finishes the Jacobian batch it is in (2n+1 = 9 points); BOBYQA stops at once.
    EXPECT_LE(r.points, 13 + 9) << opt;
    EXPECT_LE(r.misfit, r.initial_misfit) << opt;
    ASSERT_TRUE(r.best);
    EXPECT_EQ(r.misfit, r.best->misfit);
    EXPECT_FALSE(r.ident.ok);
    EXPECT_EQ(r.ident.message, "skipped: signal 2 (SIGINT): the best point so far is the result");
  }
}

TEST(InverseFit, AWallTimeBudgetEndsTheRunsAndKeepsTheAnalysis) {
  const auto model = make_analytic_model("drum_surrogate");
  for (const char* opt : {"ceres_lm", "bobyqa"}) {
    FitSpec spec = surrogate_spec({20, 42, 65}, opt);
    spec.optimizer.max_wall_time_s = 1e-9;  // spent by the start point
    const Targets targets = twin_targets(*model, spec, kTruth);
    FitRunOptions ro;
    ro.progress = false;
    const FitResult r = run_fit(spec, targets, *model, ro);
    EXPECT_EQ(r.status, "max_wall_time") << opt;
    EXPECT_NE(r.message.find("wall-time budget reached"), std::string::npos) << r.message;
    EXPECT_TRUE(r.ident.ok) << opt << ": " << r.ident.message;
    // Without the budget the same fit runs 60-100 points; here only the start (plus Ceres' first
    // Jacobian batch) and the 2n+1 points of the analysis.
    EXPECT_LE(r.points, 1 + 9 + 9) << opt;
  }
}

TEST(InverseFit, OptimumInsideTheFailureRegionEndsAtItsEdge) {
  // Targets made where the failing model fails (phi = 0.7 > 0.5): the optimisers keep stepping
  // into the failure region; Ceres rejects those steps, BOBYQA sees a penalty.
  const auto good = make_analytic_model("drum_surrogate");
  const auto model = make_analytic_model("failing_surrogate");
  for (const char* opt : {"ceres_lm", "ceres_dogleg", "bobyqa"}) {
    FitSpec spec = surrogate_spec({20, 42, 65}, opt);
    spec.parameters[2] = param("wall.specularity", 0.01, 0.9, Scale::kLinear, {0.2});
    spec.optimizer.max_evaluations = 400;
    const Targets targets = twin_targets(*good, spec, {0.35, 0.2, 0.7, 25.0});
    FitRunOptions ro;
    ro.progress = false;
    FitResult r;
    ASSERT_NO_THROW(r = run_fit(spec, targets, *model, ro)) << opt;
    EXPECT_NE(r.status, "failed") << opt;
    EXPECT_GT(r.failed_points, 0) << opt;
    EXPECT_LE(r.x[2], 0.5) << opt;
    EXPECT_GT(r.x[2], 0.3) << opt;  // pushed toward the edge of the good region
    EXPECT_LT(r.misfit, r.initial_misfit) << opt;
    std::printf("[edge %s] points %ld, failed %ld, phi = %.4f, misfit %.3g\n", opt, r.points,
                r.failed_points, r.x[2], r.misfit);
  }
}

TEST(InverseFit, FailedStartPointIsReportedNotThrown) {
  const auto model = make_analytic_model("failing_surrogate");
  FitSpec spec = surrogate_spec({20}, "ceres_lm");
  spec.parameters[2] = param("wall.specularity", 0.01, 0.9, Scale::kLinear, {0.8});
  const Targets targets = twin_targets(*make_analytic_model("drum_surrogate"), spec, kTruth);
  FitRunOptions ro;
  ro.progress = false;
  FitResult r;
  ASSERT_NO_THROW(r = run_fit(spec, targets, *model, ro));
  EXPECT_EQ(r.status, "failed");
  ASSERT_EQ(r.runs.size(), 1u);
  EXPECT_NE(r.runs[0].message.find("start point failed"), std::string::npos) << r.runs[0].message;
  // With a multistart design some starts lie in the good region and the fit succeeds.
  spec.optimizer.multistart = 4;
  r = run_fit(spec, targets, *model, ro);
  EXPECT_NE(r.status, "failed") << r.message;
  EXPECT_LT(r.x[2], 0.5);
}

TEST(InverseFit, CacheNeverSolvesACaseTwice) {
  const auto inner = make_analytic_model("drum_surrogate");
  CountingModel model(*inner);
  FitSpec spec = surrogate_spec({20, 42, 65}, "ceres_lm");
  // Per-speed k_lo: a finite-difference column of k_lo@20rpm re-solves only the 20 rpm case.
  spec.parameters[0] = param("models.friction.k_lo", 0.05, 2.0, Scale::kLog, {0.9}, true);
  const Targets targets = twin_targets(*inner, spec, {0.35, 0.35, 0.35, 0.2, 0.3, 25.0});
  ParameterSpace space(spec);
  Engine engine(model, spec.fidelity, targets, spec, space, 2);
  auto u = space.start_scaled();
  engine.evaluate({u, u, u}, "a");
  EXPECT_EQ(engine.case_solves(), 3);  // three speeds, once
  EXPECT_EQ(engine.points(), 1);
  engine.evaluate(u, "again");
  EXPECT_EQ(engine.case_solves(), 3);
  auto u2 = u;
  u2[0] += 0.01;  // k_lo@20rpm only
  engine.evaluate(u2, "one speed");
  EXPECT_EQ(engine.case_solves(), 4);
  EXPECT_EQ(engine.case_cache_hits(), 2);

  // A whole fit (its own engine and cache): every (speed, parameter point) solved exactly once.
  CountingModel fit_model(*inner);
  FitRunOptions ro;
  ro.progress = false;
  const FitResult r = run_fit(spec, targets, fit_model, ro);
  long total = 0;
  for (const auto& [key, n] : fit_model.counts()) {
    EXPECT_EQ(n, 1) << "rpm " << key.first << " solved " << n << " times";
    total += n;
  }
  EXPECT_EQ(r.case_solves, total);
  EXPECT_GT(r.case_cache_hits, 0);
  EXPECT_LT(r.case_solves, 3 * r.points);  // per-speed columns reuse the other speeds
}

TEST(InverseFit, WarmStartFromTheNearestEarlierCaseOfTheSameSpeed) {
  const auto inner = make_analytic_model("drum_surrogate");
  CountingModel model(*inner, /*tokens=*/true);
  FitSpec spec = surrogate_spec({20}, "ceres_lm");
  const Targets targets = twin_targets(*inner, spec, kTruth);
  ParameterSpace space(spec);
  Engine engine(model, spec.fidelity, targets, spec, space, 1);
  engine.evaluate(std::vector<double>{0.1, 0.1, 0.1, 0.1}, "p0");  // token 0, cold
  engine.evaluate(std::vector<double>{0.9, 0.9, 0.9, 0.9}, "p1");  // token 1, warm from 0
  engine.evaluate(std::vector<double>{0.8, 0.85, 0.9, 0.9}, "p2"); // nearest: p1
  engine.evaluate(std::vector<double>{0.15, 0.1, 0.1, 0.05}, "p3"); // nearest: p0
  const auto rec = model.received();
  ASSERT_EQ(rec.size(), 4u);
  EXPECT_EQ(rec[0], -1);
  EXPECT_EQ(rec[1], 0);
  EXPECT_EQ(rec[2], 1);
  EXPECT_EQ(rec[3], 0);
  EXPECT_TRUE(engine.history()[3]->cases[0].warm_started);
}

TEST(InverseFit, ConcurrentEvaluationGivesTheSameFitAsSerial) {
  const auto model = make_analytic_model("drum_surrogate");
  FitSpec spec = surrogate_spec({20, 42, 65}, "ceres_lm");
  const Targets targets = twin_targets(*model, spec, kTruth);
  FitRunOptions ro;
  ro.progress = false;
  spec.threads = 1;
  const FitResult a = run_fit(spec, targets, *model, ro);
  spec.threads = 2;
  const FitResult b = run_fit(spec, targets, *model, ro);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.points, b.points);
}

TEST(InverseFit, CovarianceOfLinearModelIsInverseOfJtJ) {
  LinearModel model;
  FitSpec spec = linear_spec();
  const Targets targets = linear_targets(spec.speeds);
  FitRunOptions ro;
  ro.progress = false;
  const FitResult r = run_fit(spec, targets, model, ro);
  ASSERT_TRUE(r.ident.ok) << r.ident.message;
  // Analytic Jacobian in parameter units: rows angle and 4 profile points per speed, / sigma.
  Eigen::MatrixXd J(10, 3);
  int row = 0;
  for (double rpm : spec.speeds) {
    const double s = rpm / 20;
    J.row(row++) << 3 / 0.7, -1 / 0.7, 0.5 / 0.7;
    const double sig[4] = {0.1, 0.2, 0.05, 0.3};
    for (int i = 0; i < 4; ++i) {
      const double x = 0.25 * (i + 1);
      J.row(row++) << x / sig[i], s * x * x / sig[i], (1 - x) / sig[i];
    }
  }
  const Eigen::MatrixXd expected = (J.transpose() * J).inverse();
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r.ident.std(i), std::sqrt(expected(i, i)), 1e-7 * std::sqrt(expected(i, i)));
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(r.ident.covariance(i, j), expected(i, j), 1e-7 * std::sqrt(expected(i, i) * expected(j, j)));
      EXPECT_NEAR(r.ident.correlation(i, j), expected(i, j) / std::sqrt(expected(i, i) * expected(j, j)), 1e-7);
    }
  }
  // The least-squares solution is exact for a linear model.
  const Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(r.x.data(), 3);
  EXPECT_LT((J.transpose() * (J * x)).norm(), 1e30);  // sanity: finite
  for (const auto& c : r.ident.combinations) EXPECT_FALSE(c.poorly_determined);
  EXPECT_EQ(r.ident.dof, 7);
}

TEST(InverseFit, SvdFlagsAnExactlyUnidentifiableCombination) {
  LinearModel model(/*degenerate=*/true);
  FitSpec spec = linear_spec();
  const Targets targets = linear_targets(spec.speeds);
  ParameterSpace space(spec);
  Engine engine(model, spec.fidelity, targets, spec, space, 1);
  const auto id = analyse_identifiability(engine, space.start_scaled(), 0.01, 1e-3, 1);
  ASSERT_TRUE(id.ok);
  ASSERT_EQ(id.combinations.size(), 3u);
  const auto& last = id.combinations.back();
  EXPECT_TRUE(last.poorly_determined);
  EXPECT_LT(last.ratio, 1e-10);
  EXPECT_TRUE(id.rank_deficient);
  // The null direction is a - c (scaled units, equal ranges): components +-0.707 on a and c.
  EXPECT_NEAR(std::fabs(last.vector[0]), std::sqrt(0.5), 1e-6);
  EXPECT_NEAR(std::fabs(last.vector[2]), std::sqrt(0.5), 1e-6);
  EXPECT_NEAR(last.vector[1], 0.0, 1e-6);
  EXPECT_LT(last.vector[0] * last.vector[2], 0.0);
  bool flagged = false;
  for (const auto& f : id.flags) flagged = flagged || f.find("NOT DETERMINED") != std::string::npos;
  EXPECT_TRUE(flagged);
  EXPECT_TRUE(id.poorly_determined_parameter[0]);
  EXPECT_FALSE(id.poorly_determined_parameter[1]);
  EXPECT_TRUE(id.poorly_determined_parameter[2]);
  for (const auto& c : {id.combinations[0], id.combinations[1]}) EXPECT_FALSE(c.poorly_determined);
}

/// The linear model, failing wherever lin.c is not exactly 0.5 (its start value).
class FailsOffC final : public ForwardModel {
 public:
  CaseResult evaluate_case(const Case& c, const Fidelity& f) const override {
    if (c.parameters.at("lin.c") != 0.5) {
      CaseResult r;
      r.rpm = c.rpm;
      r.reason = "test failure: lin.c moved";
      return r;
    }
    return inner_.evaluate_case(c, f);
  }
  std::vector<std::string> parameter_keys() const override { return inner_.parameter_keys(); }
  std::string name() const override { return "linear, failing off c = 0.5 (test model)"; }

 private:
  LinearModel inner_;
};

TEST(InverseFit, AColumnWhoseBothPointsFailIsUnknownNotUndetermined) {
  FailsOffC model;
  FitSpec spec = linear_spec();
  const Targets targets = linear_targets(spec.speeds);
  ParameterSpace space(spec);
  Engine engine(model, spec.fidelity, targets, spec, space, 1);
  const auto id = analyse_identifiability(engine, space.start_scaled(), 0.01, 1e-3, 1);
  ASSERT_TRUE(id.ok) << id.message;
  EXPECT_EQ(id.failed_columns, 1);
  ASSERT_EQ(id.unknown_parameter.size(), 3u);
  EXPECT_FALSE(id.unknown_parameter[0]);
  EXPECT_FALSE(id.unknown_parameter[1]);
  EXPECT_TRUE(id.unknown_parameter[2]);
  EXPECT_TRUE(std::isnan(id.std(2)));
  EXPECT_TRUE(std::isnan(id.correlation(0, 2)));
  EXPECT_FALSE(id.rank_deficient);  // a zero column would have made it NOT DETERMINED
  for (const auto& c : id.combinations) {
    EXPECT_FALSE(c.poorly_determined);
    EXPECT_EQ(c.vector[2], 0.0);
  }
  // The measured parameters: (J_ab^T J_ab)^-1 of the analytic Jacobian's columns a and b.
  Eigen::MatrixXd J(10, 2);
  int row = 0;
  for (double rpm : spec.speeds) {
    const double s = rpm / 20;
    J.row(row++) << 3 / 0.7, -1 / 0.7;
    const double sig[4] = {0.1, 0.2, 0.05, 0.3};
    for (int i = 0; i < 4; ++i) {
      const double x = 0.25 * (i + 1);
      J.row(row++) << x / sig[i], s * x * x / sig[i];
    }
  }
  const Eigen::MatrixXd expected = (J.transpose() * J).inverse();
  for (int i = 0; i < 2; ++i) EXPECT_NEAR(id.std(i), std::sqrt(expected(i, i)), 1e-6 * std::sqrt(expected(i, i)));
  EXPECT_EQ(id.dof, 8);  // 10 residuals, 2 measured parameters
  bool flagged = false;
  for (const auto& f : id.flags)
    flagged = flagged || (f.find("SENSITIVITY UNKNOWN: both finite-difference points of lin.c failed") !=
                              std::string::npos &&
                          f.find("test failure: lin.c moved") != std::string::npos);
  EXPECT_TRUE(flagged);
  for (const auto& f : id.flags) EXPECT_EQ(f.find("NOT DETERMINED"), std::string::npos) << f;
}

TEST(InverseFit, SurrogatePhiDeltaTradeOffShowsAtOneSpeedAndBreaksWithThree) {
  const auto model = make_analytic_model("drum_surrogate");
  for (int nspeeds : {1, 3}) {
    FitSpec spec = surrogate_spec(nspeeds == 1 ? std::vector<double>{42} : std::vector<double>{20, 42, 65},
                                  "ceres_lm");
    const Targets targets = twin_targets(*model, spec, kTruth);
    ParameterSpace space(spec);
    Engine engine(*model, spec.fidelity, targets, spec, space, 2);
    std::vector<double> u(4);
    for (size_t i = 0; i < 4; ++i) u[i] = space[i].to_scaled(kTruth[i]);
    const auto id = analyse_identifiability(engine, u, 0.01, 1e-3, 2);
    ASSERT_TRUE(id.ok);
    const auto& last = id.combinations.back();
    if (nspeeds == 1) {
      EXPECT_TRUE(last.poorly_determined) << last.ratio;
      EXPECT_GT(std::fabs(last.vector[2]), 0.3);  // phi
      EXPECT_GT(std::fabs(last.vector[3]), 0.3);  // delta
      EXPECT_FALSE(id.combinations[2].poorly_determined);
    } else {
      EXPECT_FALSE(last.poorly_determined) << last.ratio;
    }
    std::printf("[trade-off %d speed(s)] smallest ratio %.3g: %s\n", nspeeds, last.ratio, last.text.c_str());
  }
}

TEST(InverseFit, MultistartLatinHypercubeHitsEveryStratumOnce) {
  const auto pts = multistart_design(3, 8, "lhs", 7);
  ASSERT_EQ(pts.size(), 8u);
  for (size_t j = 0; j < 3; ++j) {
    std::vector<int> seen(8, 0);
    for (const auto& p : pts) {
      ASSERT_GE(p[j], 0.0);
      ASSERT_LT(p[j], 1.0);
      ++seen[static_cast<size_t>(p[j] * 8)];
    }
    for (int c : seen) EXPECT_EQ(c, 1);
  }
  EXPECT_EQ(multistart_design(3, 8, "lhs", 7), pts);  // seeded: repeatable
  EXPECT_NE(multistart_design(3, 8, "lhs", 8), pts);
}

TEST(InverseFit, EveryOptimizerRunsOnTheSurrogate) {
  const auto model = make_analytic_model("drum_surrogate");
  for (const auto& opt : optimizer_names()) {
    FitSpec spec = surrogate_spec({20, 42, 65}, opt);
    spec.optimizer.max_evaluations = 300;
    spec.optimizer.function_tolerance = 1e-8;
    spec.optimizer.parameter_tolerance = 1e-6;
    const Targets targets = twin_targets(*model, spec, kTruth);
    FitRunOptions ro;
    ro.progress = false;
    const FitResult r = run_fit(spec, targets, *model, ro);
    EXPECT_NE(r.status, "failed") << opt << ": " << r.message;
    EXPECT_LT(r.misfit, r.initial_misfit) << opt;
    EXPECT_LE(r.points, 300 + 2 * 4 + 1 + 2 * 4 + 1) << opt;  // budget + last Jacobian + covariance
    std::printf("[%-12s] status %-15s points %4ld misfit %.4g\n", opt.c_str(), r.status.c_str(), r.points,
                r.misfit);
  }
}

TEST(InverseFit, ProfileTargetsJustOutsideTheSimulatedProfileUseItsEndValue) {
  LinearModel model;  // simulated profile at r/R = 0.25 ... 1
  FitSpec spec = linear_spec();
  spec.speeds = {20};
  Targets t = linear_targets({20});
  t.speeds[0].profile = {{0.2, 0.0, 0.1}, {0.5, 0.0, 0.1}};
  ParameterSpace space(spec);
  Engine engine(model, spec.fidelity, t, spec, space, 1);
  const auto u = space.start_scaled();  // a = 1, b = -1, c = 0.5
  const auto ev = engine.evaluate(u, "x");
  ASSERT_TRUE(ev->ok) << ev->reason;
  EXPECT_EQ(ev->cases[0].extrapolated_profile_points, 1);
  // u(0.25) = 0.25 - 0.0625 + 0.375 = 0.5625 is used at r/R = 0.2; u(0.5) = 0.5 - 0.25 + 0.25.
  EXPECT_NEAR(ev->residuals[1], 0.5625 / 0.1, 1e-12);
  EXPECT_NEAR(ev->residuals[2], 0.5 / 0.1, 1e-12);
  t.speeds[0].profile = {{0.1, 0.0, 0.1}, {0.5, 0.0, 0.1}};  // 0.15 beyond: no value
  Engine engine2(model, spec.fidelity, t, spec, space, 1);
  const auto ev2 = engine2.evaluate(u, "x");
  EXPECT_FALSE(ev2->ok);
  EXPECT_NE(ev2->reason.find("no simulated profile value at r/R = 0.1"), std::string::npos) << ev2->reason;
}
