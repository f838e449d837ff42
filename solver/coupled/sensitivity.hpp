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

/// The steady Jacobian at x (fresh coloured differences, volume row exact) and its LU.
class SteadyLinearisation {
 public:
  /// false (reason set) when J is singular at x.
  bool factorise(const Residual& residual, const Eigen::VectorXd& x);
  const Eigen::SparseMatrix<double>& jacobian() const { return J_; }
  /// dx/dp = -J^-1 dF/dp, one back-substitution per column. Empty when a solve failed.
  Eigen::MatrixXd forward(const Eigen::MatrixXd& dF_dp);
  /// dg/dp = -(J^-T dg/dx)^T dF/dp for the outputs whose gradients dg/dx are the columns of
  /// dg_dx (one transposed solve per output); rows: outputs, columns: parameters.
  Eigen::MatrixXd adjoint(const Eigen::MatrixXd& dg_dx, const Eigen::MatrixXd& dF_dp);
  double jacobian_s = 0, factorisation_s = 0, solve_s = 0;
  int solves = 0;
  std::string reason;

 private:
  Eigen::SparseMatrix<double> J_;
  KluRefactorLU lu_;
};

}  // namespace drumcal::coupled
