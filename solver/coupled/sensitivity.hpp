#pragma once
/// \file sensitivity.hpp
/// Parameter sensitivities of a steady coupled state (docs/sensitivities.md).
///
/// At a steady state x*(p), F(x*(p); p) = 0, so J dx*/dp = -dF/dp with J = dF/dx at x* (the
/// steady Jacobian, row 0 the volume constraint, which no parameter enters). With J factorised
/// once, each parameter costs one back-substitution (forward sensitivities); an output
/// g(x) costs one transposed solve, lambda = J^-T dg/dx, and then dg/dp = -lambda^T dF/dp for
/// every parameter at once (the adjoint).
///
/// dF/dp is taken as the Jacobian is (jacobian.hpp): by central differences of the residual,
/// here in the parameter, with every closure unchanged. A difference of F alone, at a fixed
/// state, is cheap (two residual evaluations per parameter, no solve) and smooth (F has no
/// switches that are not smoothed), so its error is that of the Jacobian's own columns, not the
/// noise of differencing whole solves.
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <string>
#include <vector>

#include "coupled/newton.hpp"
#include "coupled/residual.hpp"
#include "linear/klu_refactor_lu.hpp"
#include "mesh/drum_mesh.hpp"
#include "scene/scene.hpp"

namespace drumcal::coupled {

/// dF/dp of one scene key at a fixed state.
struct ParameterDerivative {
  std::string key;
  double value = 0;          ///< the key's value in file units (degrees for a _deg key)
  double step = 0;           ///< difference step in file units
  bool one_sided = false;    ///< the central stencil left the key's allowed range
  Eigen::VectorXd dF_dp;     ///< per file unit of the key
  /// "ok"; or "not in F" when F did not change at all under the step (the key does not enter the
  /// coupled residual: a gas-phase or numerics key, the transported-Theta model, ...); or
  /// "changes the grid or the solids volume" (drum.diameter_m, numerics.cell_size_m,
  /// drum.fill_fraction: F is differenced on a fixed grid at a fixed volume). Such a key has no
  /// derivative through this route, and callers report it as such.
  std::string status = "ok";
};

/// dF/dp of the steady residual (wall homotopy 1, steady volume `volume`) of `scene` on `mesh`
/// at x, for one scene key. Step: relative_step * max(|p|, 1e-3 * width of the key's range, or
/// 1e-3 if unbounded); a second-order one-sided stencil where p - step or p + step leaves the
/// key's range. Throws InputError for an unknown or non-float key.
ParameterDerivative residual_parameter_derivative(const Scene& scene, const DrumMesh& mesh, double volume,
                                                  const Eigen::VectorXd& x, const std::string& key,
                                                  double relative_step = 1e-6);

/// J(x) v by a central difference of F along v, scaled step 1e-4: F's terms cancel to a small
/// net force, so its rounding error falls as 1/step (the refinement below stalls at a relative
/// residual of 1e-6, 1e-8, 1e-9 with steps 1e-6, 1e-4, 1e-3 on case 06 at 10 mm), while the
/// truncation error grows as step^2.
Eigen::VectorXd jacobian_times(const Residual& residual, const Eigen::VectorXd& x, const Eigen::VectorXd& v);

/// The steady Jacobian at x and its LU: fresh (coloured differences, volume row exact), or the
/// factorised Jacobian a steady Newton solve left in its cache, taken at an iterate x_J near x.
class SteadyLinearisation {
 public:
  /// Fresh J(x) and its LU; false (reason set) when J is singular at x.
  bool factorise(const Residual& residual, const Eigen::VectorXd& x);
  /// Reuses `cache` (holds_steady_factorisation()): forward() then solves J(x) S = -dF/dp by
  /// iterative refinement, S <- S - J(x_J)^-1 (dF/dp + J(x) S) with J(x) S by jacobian_times, until
  /// the scaled residual of every column is below refine_tol (at most max_refinements). false
  /// when the cache holds no steady factorisation of this size.
  bool reuse(const Residual& residual, const Eigen::VectorXd& x, JacobianCache& cache);
  /// dx/dp = -J^-1 dF/dp, one back-substitution per column (and per refinement with reuse()).
  /// Empty when a solve failed or the refinement did not converge (reason set).
  Eigen::MatrixXd forward(const Eigen::MatrixXd& dF_dp);
  bool reused() const { return cache_ != nullptr; }
  int refinements = 0;  ///< refinement iterations of the last forward() with reuse()
  double refine_tol = 1e-7;  ///< relative, in the row-scaled max norm (jacobian_times' floor is about 1e-8)
  int max_refinements = 30;
  /// dg/dp = -(J^-T dg/dx)^T dF/dp for the outputs whose gradients dg/dx are the columns of
  /// dg_dx (one transposed solve per output); rows: outputs, columns: parameters. After
  /// factorise() only (the reused LU is that of J(x_J)).
  Eigen::MatrixXd adjoint(const Eigen::MatrixXd& dg_dx, const Eigen::MatrixXd& dF_dp);
  double jacobian_s = 0, factorisation_s = 0, solve_s = 0;
  int solves = 0;
  std::string reason;

 private:
  Eigen::SparseMatrix<double> J_;
  KluRefactorLU lu_;
  JacobianCache* cache_ = nullptr;
  const Residual* residual_ = nullptr;
  Eigen::VectorXd x_;
};

}  // namespace drumcal::coupled
