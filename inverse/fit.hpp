#pragma once
/// \file fit.hpp
/// The fit driver: start points (the spec's start plus a seeded multistart design), local or
/// global optimiser runs on the evaluation engine (concurrent over starts), and the
/// identifiability analysis at the best point found.
///
/// How well determined (analyse_identifiability):
///   J = d r / d u, the Jacobian of the scaled residuals r = w (sim - target)/sigma with respect
///   to the scaled parameters u, by central differences through the engine at the optimum.
///   Covariance in u: (J^T J)^-1 from ceres::Covariance (DENSE_SVD; a pseudo-inverse when J is
///   rank-deficient), the Gauss-Newton (Laplace) approximation for misfit = 0.5 |r|^2 when the
///   sigmas are the data's standard deviations and the weights are 1. It is NOT rescaled by the
///   reduced chi^2 (reported separately). In parameter units: C_x = D C_u D, D = diag(dx/du).
///   SVD J = U S V^T (Eigen::JacobiSVD): each singular value s_i belongs to the parameter
///   combination V(:, i) (scaled units); s_i / s_max < svd_flag_ratio is flagged as poorly
///   determined: moving 1/s_i (in scaled units) along it raises the misfit by only 0.5.
#include <Eigen/Dense>

#include <atomic>
#include <string>
#include <vector>

#include "engine.hpp"
#include "fit_spec.hpp"
#include "optimizers.hpp"
#include "parameter_space.hpp"
#include "targets.hpp"

namespace drumcal::inverse {

struct Combination {
  double singular_value = 0;
  double ratio = 0;                 ///< s_i / s_max
  std::vector<double> vector;       ///< right-singular vector (scaled parameters, unit norm)
  std::string text;                 ///< "+0.71 wall.specularity -0.70 wall.friction_angle_deg"
  bool poorly_determined = false;
};

struct Identifiability {
  bool ok = false;
  std::string message;
  Eigen::MatrixXd jacobian;        ///< m x n, scaled residuals w.r.t. scaled parameters
  std::vector<Combination> combinations;  ///< by decreasing singular value
  Eigen::MatrixXd covariance_scaled;
  Eigen::MatrixXd covariance;      ///< parameter units
  Eigen::VectorXd std;             ///< parameter units
  Eigen::MatrixXd correlation;
  std::string covariance_method;
  /// How the Jacobian of the analysis was taken: "exact" (the model's derivatives) or "central
  /// differences" (with the reason when exact ones were asked for and not available).
  std::string jacobian_method = "central differences";
  bool rank_deficient = false;
  std::vector<bool> poorly_determined_parameter;  ///< weight > 0.3 in a flagged combination
  /// True where both finite-difference points of the column failed: the parameter's sensitivity
  /// is unknown, so the analysis leaves it out (its std, covariance and correlation are NaN and
  /// its entries in the combinations 0). A zero column would have called it NOT DETERMINED.
  std::vector<bool> unknown_parameter;
  std::vector<std::string> flags;  ///< plain-language findings
  int one_sided_columns = 0, failed_columns = 0;
  int dof = 0;
  double reduced_chi2 = 0;          ///< 2 misfit / (m - n), NaN when m <= n
};

/// From a given Jacobian and residual vector at u (used by analyse_identifiability and tests).
Identifiability identifiability_from_jacobian(const ParameterSpace& space,
                                              const std::vector<double>& u,
                                              const Eigen::MatrixXd& J, const Eigen::VectorXd& r,
                                              double flag_ratio);
/// The same for the parameters given (J's columns, in order).
Identifiability identifiability_from_jacobian(const std::vector<FitParameter>& parameters,
                                              const std::vector<double>& u,
                                              const Eigen::MatrixXd& J, const Eigen::VectorXd& r,
                                              double flag_ratio);
/// The analysis `k` of the parameters `known` (indices among n) expanded to all n: NaN standard
/// deviation, covariance and correlation for the others, and 0 in the combinations.
Identifiability expand_identifiability(const Identifiability& k, const std::vector<Eigen::Index>& known,
                                       Eigen::Index n);

/// Central-difference Jacobian through the engine at u, then identifiability_from_jacobian.
Identifiability analyse_identifiability(Engine& engine, const std::vector<double>& u, double h,
                                        double flag_ratio, int threads);

struct FitResult {
  std::string status;   ///< converged | max_evaluations | max_iterations | max_wall_time | stopped | failed
  std::string message;
  std::string optimizer;
  std::string model_name;
  std::vector<FitParameter> parameters;
  std::vector<double> u, x;        ///< best point (scaled, physical)
  double misfit = 0, initial_misfit = 0;
  Engine::EvalPtr best, start;
  Identifiability ident;
  /// optimizer.derivatives = "exact" and an exact Jacobian at the optimum: the same analysis on
  /// the central-difference Jacobian there (fd_step), for comparison; not ok otherwise.
  Identifiability ident_central;
  double jacobian_exact_vs_central = 0;  ///< max |J_exact - J_central| / max |J_central|
  std::vector<ResidualInfo> residual_info;
  std::vector<LocalRun> runs;
  std::vector<Engine::EvalPtr> history;
  long points = 0, case_solves = 0, case_cache_hits = 0, point_cache_hits = 0, failed_points = 0;
  /// Jacobians from the model's exact derivatives, and those that fell back to central
  /// differences although exact ones were asked for (optimizer.derivatives = "exact").
  long exact_jacobians = 0, fallback_jacobians = 0;
  std::string first_fallback_reason;  ///< why the first fallback happened
  double wall_time_s = 0;
  std::string observer_error;  ///< why on_point stopped being called (empty: it never failed)
  int threads = 1;
};

struct FitRunOptions {
  bool progress = true;          ///< progress line on stderr
  std::string optimizer;         ///< overrides spec.optimizer.name when not empty
  Engine::PointObserver on_point;  ///< sees each new point as it completes (e.g. LiveHistory)
  /// Set (to the signal number) from outside, e.g. by a SIGINT handler: the optimiser runs end
  /// after the evaluations running then, with status "stopped", the identifiability analysis is
  /// skipped, and the best point so far is the result. Null: no external stop.
  const std::atomic<int>* interrupt = nullptr;
};

/// Runs the fit. Throws InputError for inconsistent inputs (missing speed, unknown key), never for
/// a failed forward evaluation (that is recorded and handled).
FitResult run_fit(const FitSpec& spec, const Targets& targets, const ForwardModel& model,
                  const FitRunOptions& ro = {});

/// Seeded multistart design in [0,1]^n: "lhs" (Latin hypercube) or "random".
std::vector<std::vector<double>> multistart_design(size_t n, size_t count, const std::string& kind,
                                                   unsigned seed);

bool is_global_optimizer(const std::string& canonical);

}  // namespace drumcal::inverse
