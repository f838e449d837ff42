/// \file fit_ceres.cpp
/// The only translation unit that includes ceres.h.
#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "optimizers.hpp"

namespace drumcal::inverse {

namespace {

/// Residuals and Jacobian through the Engine: the model's exact derivatives with
/// optimizer.derivatives = "exact" (an analytic cost function: one point per Jacobian), else
/// central differences. Written by hand instead of ceres::DynamicNumericDiffCostFunction because
/// that evaluates the 2n+1 stencil points one after the other; here they go to the forward model
/// as one concurrent batch (and through the engine's cache and warm starts).
class BatchedCentralDiffCost final : public ceres::CostFunction {
 public:
  BatchedCentralDiffCost(Engine& engine, double h, std::string stage, int threads,
                         std::atomic<long>* requested)
      : engine_(engine), h_(h), stage_(std::move(stage)), threads_(threads), requested_(requested) {
    set_num_residuals(static_cast<int>(engine.residual_count()));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(engine.space().size()));
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const size_t n = engine_.space().size();
    std::vector<double> u(parameters[0], parameters[0] + n);
    for (double& v : u) v = std::clamp(v, 0.0, 1.0);  // Ceres keeps inside; guard round-off
    const size_t m = engine_.residual_count();
    if (!jacobians || !jacobians[0]) {
      ++*requested_;
      const auto ev = engine_.evaluate(u, stage_, threads_);
      if (!ev->ok) return false;  // Ceres rejects the step and shrinks the trust region
      std::copy(ev->residuals.begin(), ev->residuals.end(), residuals);
      return true;
    }
    const auto jac = engine_.jacobian(u, h_, stage_ + " (jacobian)", threads_);
    *requested_ += jac.method == "exact" ? 1L : static_cast<long>(2 * n + 1);
    if (!jac.ok) return false;
    for (size_t i = 0; i < m; ++i) {
      residuals[i] = jac.r(static_cast<Eigen::Index>(i));
      for (size_t j = 0; j < n; ++j)
        jacobians[0][i * n + j] = jac.J(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j));
    }
    return true;
  }

 private:
  Engine& engine_;
  double h_;
  std::string stage_;
  int threads_;
  std::atomic<long>* requested_;
};

/// Ends the run (Ceres keeps its best accepted point) once the point budget is spent or the
/// engine's stop check asks for it (a wall-time budget, a signal).
class BudgetCallback final : public ceres::IterationCallback {
 public:
  BudgetCallback(const Engine& engine, const std::atomic<long>* requested, long budget, bool* hit,
                 Engine::StopRequest* stop)
      : engine_(engine), requested_(requested), budget_(budget), hit_(hit), stop_(stop) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
    if (requested_->load() >= budget_) {
      *hit_ = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    *stop_ = engine_.stop_request();
    return stop_->requested() ? ceres::SOLVER_TERMINATE_SUCCESSFULLY : ceres::SOLVER_CONTINUE;
  }

 private:
  const Engine& engine_;
  const std::atomic<long>* requested_;
  long budget_;
  bool* hit_;
  Engine::StopRequest* stop_;
};

/// A fixed linearisation r + J du, so ceres::Covariance sees exactly the Jacobian computed (by
/// central differences through the engine) at the optimum.
class FixedLinearCost final : public ceres::CostFunction {
 public:
  FixedLinearCost(const Eigen::MatrixXd& J, const Eigen::VectorXd& r) : J_(J), r_(r) {
    set_num_residuals(static_cast<int>(J.rows()));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(J.cols()));
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const Eigen::Map<const Eigen::VectorXd> du(parameters[0], J_.cols());
    Eigen::Map<Eigen::VectorXd>(residuals, J_.rows()) = r_ + J_ * du;
    if (jacobians && jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          jacobians[0], J_.rows(), J_.cols()) = J_;
    }
    return true;
  }

 private:
  Eigen::MatrixXd J_;
  Eigen::VectorXd r_;
};

}  // namespace

LocalRun run_ceres(Engine& engine, const std::vector<double>& u0, const OptimizerOptions& opt,
                   long budget, const std::string& stage, int threads) {
  LocalRun run = local_run_from(opt.name, stage, u0);
  std::vector<double> u = u0;
  std::atomic<long> requested{0};
  bool budget_hit = false;

  ceres::Problem::Options popt;
  popt.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(popt);
  problem.AddResidualBlock(
      new BatchedCentralDiffCost(engine, opt.fd_step, stage, threads, &requested), nullptr,
      u.data());
  for (int j = 0; j < static_cast<int>(u.size()); ++j) {
    problem.SetParameterLowerBound(u.data(), j, 0.0);
    problem.SetParameterUpperBound(u.data(), j, 1.0);
  }
  ceres::Solver::Options so;
  so.trust_region_strategy_type =
      opt.name == "ceres_dogleg" ? ceres::DOGLEG : ceres::LEVENBERG_MARQUARDT;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = opt.max_iterations;
  so.initial_trust_region_radius = opt.initial_trust_region_radius;
  so.function_tolerance = opt.function_tolerance;
  so.parameter_tolerance = opt.parameter_tolerance;
  so.gradient_tolerance = opt.gradient_tolerance;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.num_threads = 1;  // one residual block; the concurrency is inside the cost function
  // With bounds, Ceres' trust-region minimizer follows each step with a projected line search
  // that evaluates the gradient (here a full 2n+1-point finite-difference Jacobian) at every
  // trial point; on an expensive model that multiplies the cost per iteration, so it is off
  // unless asked for ([optimizer] bounds_line_search = true).
  so.max_num_line_search_step_size_iterations = opt.bounds_line_search ? 20 : 0;
  Engine::StopRequest stop;
  BudgetCallback cb(engine, &requested, budget, &budget_hit, &stop);
  so.callbacks.push_back(&cb);
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);

  run.u = u;
  run.iterations = static_cast<int>(summary.iterations.size());
  run.points_requested = requested.load();
  run.message = summary.message;
  switch (summary.termination_type) {
    case ceres::CONVERGENCE: run.status = "converged"; break;
    case ceres::NO_CONVERGENCE: run.status = "max_iterations"; break;
    case ceres::USER_SUCCESS: run.status = budget_hit ? "max_evaluations" : "stopped"; break;
    default: run.status = "failed"; break;
  }
  if (budget_hit) run.message = "evaluation budget reached (" + std::to_string(budget) + " points)";
  if (stop.requested() && !budget_hit) {
    run.status = stop.status;
    run.message = stop.message;
  }
  const auto ev = engine.evaluate(u, stage);  // cached: Ceres evaluated its final point
  run.misfit = ev->ok ? ev->misfit : std::numeric_limits<double>::infinity();
  if (!summary.IsSolutionUsable() && run.status != "failed") run.status = "failed";
  return run;
}

bool ceres_covariance(const Eigen::MatrixXd& J, const Eigen::VectorXd& r, Eigen::MatrixXd* cov,
                      std::string* message) {
  const int n = static_cast<int>(J.cols());
  std::vector<double> du(static_cast<size_t>(n), 0.0);
  ceres::Problem::Options popt;
  popt.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(popt);
  problem.AddResidualBlock(new FixedLinearCost(J, r), nullptr, du.data());
  ceres::Covariance::Options copt;
  copt.algorithm_type = ceres::DENSE_SVD;
  copt.null_space_rank = -1;  // pseudo-inverse: drop directions with lambda/lambda_max < 1e-14
  copt.min_reciprocal_condition_number = 1e-14;
  ceres::Covariance covariance(copt);
  std::vector<std::pair<const double*, const double*>> blocks = {{du.data(), du.data()}};
  if (!covariance.Compute(blocks, &problem)) {
    *message = "ceres::Covariance::Compute failed";
    return false;
  }
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c(n, n);
  if (!covariance.GetCovarianceBlock(du.data(), du.data(), c.data())) {
    *message = "ceres::Covariance::GetCovarianceBlock failed";
    return false;
  }
  *cov = c;
  *message = "ceres::Covariance (DENSE_SVD, pseudo-inverse of J^T J)";
  return true;
}

}  // namespace drumcal::inverse
