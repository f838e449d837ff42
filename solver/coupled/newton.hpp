#pragma once
/// \file newton.hpp
/// Damped Newton on the coupled residual with the project's KLU (linear/klu_refactor_lu), and
/// pseudo-transient continuation for cold starts.
///
/// Why not KINSOL here: KINSOL's line search needs the same residual and Jacobian; the Jacobian
/// comes from the colouring (jacobian.hpp) and KLU with pivot reuse is already the project's
/// sparse LU, so the loop below is a few lines and reports exactly what the tests assert (the
/// residual of every iterate). Continuation: switched evolution relaxation (Mulder and van Leer,
/// 1985), each step solves (V / dtau + J) dx = -F with V the accumulation weights of a backward
/// Euler step (A_c on continuity, rho_s alpha_max A_c on momentum, 0 on the volume row), and
/// dtau_{k+1} = dtau_k ||F_k|| / ||F_{k+1}|| (capped at ptc_dtau_max; dtau -> inf is Newton).
#include <functional>
#include <string>
#include <vector>

#include "coupled/jacobian.hpp"
#include "linear/klu_refactor_lu.hpp"

namespace drumcal::coupled {

struct NewtonOptions {
  double tol = 1e-10;        ///< on max_i |F_i| / row_scale_i
  int max_iterations = 50;   ///< Newton (or continuation) steps
  double min_step = 1.0 / 64.0;  ///< smallest line-search factor
  bool pseudo_transient = false;
  double ptc_dtau0 = 1e-3;   ///< first pseudo-time step [s]
  double ptc_dtau_max = 1e8; ///< [s]
  /// Modified Newton, as KINSOL's msbset: one Jacobian and its factorisation serve up to this many
  /// linear solves (1 = Newton, a fresh Jacobian at every iteration). A reused Jacobian is
  /// refreshed early after a step that cut the residual by less than jacobian_refresh_ratio, and a
  /// failed line search on a reused Jacobian retries with a fresh one. With a JacobianCache the
  /// age runs across solves (the steps of a march and its final steady solve). Pseudo-transient
  /// continuation iterations always take a fresh Jacobian.
  int jacobian_max_age = 1;
  double jacobian_refresh_ratio = 0.5;
};


struct NewtonReport {
  bool converged = false;
  int iterations = 0;           ///< linear solves
  int continuation_steps = 0;   ///< iterations taken with a finite dtau
  std::vector<double> residual_history;  ///< scaled max norm of F at every iterate, the start included
  std::vector<double> dtau_history;      ///< pseudo-time step of every accepted continuation step [s]
  std::vector<double> step_history;      ///< line-search factor of every accepted Newton step
  std::vector<int> worst_row_history;    ///< row of the largest scaled |F| at every iterate
  double jacobian_s = 0, factorisation_s = 0;
  int colours = 0;
  long residual_evaluations = 0;
  int jacobian_evaluations = 0;  ///< fresh coloured Jacobians
  int factorisations = 0;        ///< LU factorisations (a reused Jacobian at a new dt needs one)
  std::string reason;
};

/// A Jacobian kept between Newton solves: the Jacobian at x_J without its backward-Euler
/// accumulation (Residual::accumulation_jacobian), so it serves a later step's dt and x_old
/// exactly at x_J, and a steady solve after a march (row 0 made the volume row); plus the matrix
/// last factorised and its LU. One cache belongs to one sequence of solves on one mesh.
class JacobianCache {
 public:
  /// Forget the Jacobian (after a failed solve, whose last Jacobian may be far from the next start).
  void clear() {
    valid_ = false;
    steady_factorised_ = false;
  }
  /// Whether the LU holds a steady Jacobian (volume row set, no pseudo-time shift): that of the
  /// last steady solve, at jacobian_state(). The steady sensitivities reuse it (sensitivity.hpp).
  bool holds_steady_factorisation() const { return valid_ && steady_factorised_; }
  const Eigen::VectorXd& jacobian_state() const { return x_J_; }
  /// Solves with the factorised matrix (holds_steady_factorisation() first); empty if singular.
  Eigen::VectorXd solve(const Eigen::VectorXd& b) { return lu_.solve(b); }

 private:
  friend NewtonReport newton_solve(const Residual&, Eigen::VectorXd&, const NewtonOptions&, const BackwardEulerTerms*,
                                   JacobianCache*);
  bool valid_ = false;
  bool rest_is_steady_ = false;        ///< rest_ came from a steady solve (row 0 is the volume row)
  Eigen::SparseMatrix<double> rest_;   ///< J(x_J) minus the accumulation part
  Eigen::VectorXd x_J_;
  Eigen::SparseMatrix<double> matrix_; ///< the matrix last factorised (KLU's contract: alive while solving)
  KluRefactorLU lu_;
  int age_ = 0;
  bool steady_factorised_ = false;     ///< lu_ holds matrix_ of a steady solve without a pseudo-time shift
};

/// Solves F(x) = 0 (steady, be == nullptr, or one backward-Euler step) from x in place. cache:
/// the Jacobian of earlier solves (NewtonOptions::jacobian_max_age), updated in place.
NewtonReport newton_solve(const Residual& residual, Eigen::VectorXd& x, const NewtonOptions& opt,
                          const BackwardEulerTerms* be = nullptr, JacobianCache* cache = nullptr);

struct MarchReport;

/// Time marching to the steady state: backward-Euler steps F(x; x_old, dt) = 0, each solved by
/// Newton to step_tol, dt multiplied by grow after a step that took at most easy_iterations and
/// halved after a failed one; once the steady residual of a step's result is below
/// handover_residual, steady Newton (dtau = inf) finishes to tol.
struct MarchOptions {
  double dt0 = 1e-3;            ///< first step [s]
  double dt_min = 1e-7;         ///< give up below this step [s]
  double dt_max = 1e3;          ///< [s]
  double grow = 1.5;
  int easy_iterations = 4;
  double step_tol = 1e-8;       ///< Newton tolerance of each step (scaled max norm)
  int step_max_iterations = 8;
  int max_steps = 2000;
  double handover_residual = 1e-4;  ///< steady scaled residual at which steady Newton takes over
  double tol = 1e-8;            ///< final steady tolerance
  int steady_max_iterations = 20;
  /// NewtonOptions::jacobian_max_age of the steps and the final steady solve, one JacobianCache
  /// over the whole march (1 = a fresh Jacobian at every Newton iteration).
  int jacobian_max_age = 1;
  /// Called after every accepted step (progress lines): the report so far (steps, time_s, dt,
  /// steady_residual) and the first steady residual, before any step.
  std::function<void(const MarchReport&, double initial_residual)> on_step;
};

struct MarchReport {
  bool converged = false;
  int steps = 0, rejected_steps = 0, step_newton_iterations = 0;
  double time_s = 0;                       ///< physical time marched [s]
  std::vector<double> steady_residual;     ///< steady scaled residual after every accepted step
  std::vector<double> dt;                  ///< size of every accepted step [s]
  NewtonReport steady;                     ///< the final steady Newton solve
  double jacobian_s = 0, factorisation_s = 0;
  int jacobian_evaluations = 0, factorisations = 0;  ///< over the steps and the final solve
  std::string reason;
};

MarchReport march_to_steady(const Residual& residual, Eigen::VectorXd& x, const MarchOptions& opt);

/// Natural-parameter continuation of a steady state in a scalar s from s0 to s1: each step solves
/// F(x; s) = 0 by steady Newton from the secant predictor x_k + (x_k - x_{k-1}) ds / ds_prev;
/// ds grows by `grow` after a step of at most easy_iterations and halves after a failed one.
/// `solve(s, x)` runs Newton on the residual at s from x in place. It stops at s1 or when
/// ds < ds_min (a fold or a basin limit of the branch: the report keeps the last s reached).
struct ContinuationOptions {
  double s0 = 0.0, s1 = 1.0;
  double ds0 = 0.05, ds_min = 1e-4, ds_max = 0.25;
  double grow = 1.5;
  int easy_iterations = 6;
  int max_steps = 200;
  /// Called after every accepted step with the s reached and the accepted steps so far.
  std::function<void(double s, int steps)> on_step;
};
struct ContinuationReport {
  bool converged = false;         ///< reached s1
  std::vector<double> s;          ///< every accepted parameter value, s0 included
  std::vector<int> iterations;    ///< Newton iterations of every accepted step
  int failed_steps = 0, newton_iterations = 0;
  double jacobian_s = 0, factorisation_s = 0;
  std::string reason;
};
/// Pseudo-arclength continuation (Keller 1977) along an affine homotopy F(x; s) = (1 - s) F0(x) +
/// s F1(x), e.g. the wall homotopy (F0 at wall_homotopy 0, F1 at 1), from s of the two converged
/// points (x_prev, s_prev) and (x, s) to s = s_end. The arclength is measured in the scaled unknowns
/// (x / unknown_scale, s). Each step predicts along the secant tangent t and corrects with Newton
/// on the bordered system [J, dF/ds; t_x^T, t_s] so the branch can turn at a fold (where
/// natural-parameter continuation stalls). When a step crosses s_end, steady Newton at s_end
/// starts from the interpolated state. x holds the last converged state, s_out its s.
struct ArclengthOptions {
  double ds0 = 1e-3, ds_min = 1e-6, ds_max = 0.05;  ///< arclength step in scaled units
  double grow = 1.5;
  int easy_iterations = 5, max_corrector_iterations = 10, max_steps = 400;
  double tol = 1e-8;  ///< scaled max norm of F
};
struct ArclengthReport {
  bool converged = false;          ///< reached s_end with F(x; s_end) = 0
  std::vector<double> s;           ///< s of every accepted point
  int failed_steps = 0, newton_iterations = 0, turning_points = 0;  ///< turning points: sign changes of ds
  double s_out = 0, jacobian_s = 0, factorisation_s = 0;
  std::string reason;
};
ArclengthReport continue_affine_homotopy(const Residual& F0, const Residual& F1, Eigen::VectorXd& x, double s,
                                         const Eigen::VectorXd& x_prev, double s_prev, double s_end,
                                         const ArclengthOptions& opt);

ContinuationReport continue_in_parameter(const std::function<NewtonReport(double s, Eigen::VectorXd& x)>& solve,
                                         Eigen::VectorXd& x, const ContinuationOptions& opt);

}  // namespace drumcal::coupled
