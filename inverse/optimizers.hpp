#pragma once
/// \file optimizers.hpp
/// Local runs of the optimisers on an Engine, in the scaled space [0,1]^n. Ceres lives in
/// fit_ceres.cpp (the only file including ceres.h), NLopt in fit_nlopt.cpp (the only file
/// including nlopt.hpp).
#include <Eigen/Dense>

#include <atomic>
#include <string>
#include <vector>

#include "engine.hpp"
#include "fit_spec.hpp"

namespace drumcal::inverse {

struct LocalRun {
  std::string optimizer;
  std::string stage;
  std::vector<double> u0, u;  ///< scaled start and end
  double misfit = 0;          ///< at u (+inf if no ok point)
  std::string status;         ///< converged | max_evaluations | max_iterations | max_wall_time | stopped | failed
  std::string message;        ///< the optimiser's own words
  int iterations = 0;
  long points_requested = 0;  ///< parameter points asked for (cache hits included)
};

/// The record of a run of `optimizer` in `stage` from the scaled start u0, before its first step.
inline LocalRun local_run_from(const std::string& optimizer, const std::string& stage,
                               const std::vector<double>& u0) {
  LocalRun run;
  run.optimizer = optimizer;
  run.stage = stage;
  run.u0 = u0;
  return run;
}

/// Ceres trust-region run (Levenberg-Marquardt or dogleg) with bounds [0,1] on every scaled
/// parameter and a cost function that evaluates the 2n+1 central-difference points of its
/// Jacobian as one concurrent batch. A failed point makes the cost function return false, so
/// Ceres rejects the step. `budget` limits the points requested.
LocalRun run_ceres(Engine& engine, const std::vector<double>& u0, const OptimizerOptions& opt,
                   long budget, const std::string& stage, int threads);

/// NLopt run (bobyqa, cobyla, sbplx, direct_l, crs2_lm, isres, mlsl_lds; gradient-based slsqp,
/// mma, lbfgs with the gradient J^T r from Engine::jacobian) minimising the misfit; a failed
/// point costs failure_penalty_factor * max(1, worst ok misfit so far).
LocalRun run_nlopt(Engine& engine, const std::vector<double>& u0, const OptimizerOptions& opt,
                   long budget, const std::string& stage, int threads);

/// ceres::Covariance (DENSE_SVD, rank-revealing: null_space_rank = -1, so directions with
/// lambda_i/lambda_max < min_reciprocal_condition_number are dropped = pseudo-inverse) of a
/// least-squares problem whose Jacobian at the optimum is J (m x n, scaled parameters).
/// Returns false with a message if Ceres could not compute it.
bool ceres_covariance(const Eigen::MatrixXd& J, const Eigen::VectorXd& r, Eigen::MatrixXd* cov,
                      std::string* message);

}  // namespace drumcal::inverse
