#pragma once
/// \file residual.hpp
/// The discrete balance equations of the solids phase as one residual F(x) over all unknowns,
/// written as face and cell kernels in flux form (docs/coupled-step.md has the equations).
///
/// State layout: x[3 c + 0] = alpha_s, x[3 c + 1] = u_s,x, x[3 c + 2] = u_s,y of cell c.
/// Residual rows, same layout: [0] solids continuity (volume per time, m2 s-1 per unit depth),
/// [1], [2] solids momentum (force per unit depth, N m-1). Steady problem: row 0 of cell 0 is
/// replaced by the total solids volume constraint sum_c alpha_c A_c - V_s (m2), since the
/// continuity rows of a closed drum sum to zero and every uniform shift of alpha_s is otherwise
/// free. Backward Euler (a non-null BackwardEulerTerms): every continuity row keeps its equation,
/// the accumulation term conserves the volume.
///
/// Nothing in F lags, relaxes or stabilises: every term is evaluated at x.
#include <Eigen/Dense>
#include <Eigen/Sparse>

#include "coupled/discretisation.hpp"

namespace drumcal::coupled {

constexpr int kVars = 3;  ///< unknowns per cell

/// The backward-Euler step F(x; x_old, dt): accumulation (x - x_old) / dt of the volume and,
/// with inertia, of the momentum.
struct BackwardEulerTerms {
  Eigen::VectorXd x_old;
  double dt = 0.0;
};

/// Per-cell closures at a state: Theta, g0, p_s (= p_kin + p_fr, p_kin = Eq. 17 + plastic),
/// c_s = dp_s/dalpha_s at fixed Theta, mu_s (Eqs. 9, 10 + mu_fr), lambda_s (Eq. 11), and the
/// least-squares velocity gradient.
struct CellClosures {
  double theta = 0, g0 = 0, p_s = 0, c_s = 0, p_fr = 0, p_kin = 0, mu = 0, lambda = 0;
  Eigen::Matrix2d grad_u = Eigen::Matrix2d::Zero();  ///< grad_u(i, j) = d u_i / d x_j
  Eigen::Vector2d grad_p = Eigen::Vector2d::Zero();  ///< least-squares gradient of p_s [Pa m-1]
  double a_diag = 0;  ///< momentum diagonal estimate sum_f (alpha mu)_f L_f / d_f + (1 - w) S [kg m-1 s-1]
};

class Residual {
 public:
  /// steady_volume: V_s = sum alpha_c A_c of the steady problem's constraint row (ignored for a
  /// backward-Euler step).
  Residual(const Discretisation& disc, double steady_volume) : d_(disc), volume_(steady_volume) {}

  /// F(x) of the steady problem (be == nullptr) or of the backward-Euler step.
  void evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& F, const BackwardEulerTerms* be = nullptr) const;
  Eigen::VectorXd operator()(const Eigen::VectorXd& x, const BackwardEulerTerms* be = nullptr) const {
    Eigen::VectorXd F;
    evaluate(x, F, be);
    return F;
  }
  /// The backward-Euler accumulation's Jacobian times dt, d(dt F_acc)/dx at x, in the pattern of
  /// `pattern` (a Jacobian of this residual; every entry of a cell's 3x3 diagonal block is in it).
  /// F_acc is the part of the backward-Euler F that carries 1/dt, dilute weighting included:
  /// -(alpha - alpha_old) A on continuity and -w rho A (alpha_+ u - alpha_+,old u_old) on momentum.
  /// So J(x; x_old, dt) = J_rest(x) + accumulation_jacobian(x, x_old) / dt, where J_rest does not
  /// depend on dt or x_old: a Jacobian computed for one step serves the next step's dt exactly
  /// at the same x (modified Newton across the steps of a march, newton.hpp).
  Eigen::SparseMatrix<double> accumulation_jacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& x_old,
                                                    const Eigen::SparseMatrix<double>& pattern) const;
  /// Sets row 0 of J to the steady volume row (A_c on the alpha columns, 0 elsewhere), within J's pattern.
  void set_volume_row(Eigen::SparseMatrix<double>& J) const;
  /// Closures of every cell at x (the first pass of evaluate()).
  std::vector<CellClosures> closures(const Eigen::VectorXd& x) const;
  /// Row scales: F_i / scale_i is dimensionless (momentum by the packed weight rho_s alpha_max g A_c,
  /// continuity by alpha_max U_ref sqrt(A_c), the volume row by alpha_max times the drum area).
  Eigen::VectorXd row_scale(const BackwardEulerTerms* be = nullptr) const;
  /// Unknown scales (alpha_max, U_ref): the finite-difference steps and the Newton update norm.
  Eigen::VectorXd unknown_scale() const;
  /// Whether row i is the steady volume constraint (its Jacobian row is A_c on the alpha columns).
  bool is_volume_row(int i, const BackwardEulerTerms* be) const { return be == nullptr && i == 0; }
  double steady_volume() const { return volume_; }
  const Discretisation& discretisation() const { return d_; }

 private:
  /// The wall faces' forces on their cells' momentum rows (evaluate()'s wall-face kernel).
  void add_wall_forces(const Eigen::VectorXd& x, const std::vector<CellClosures>& k, Eigen::VectorXd& F) const;

  const Discretisation& d_;
  double volume_;
};

/// sum_c alpha_c A_c [m2].
double solids_volume(const DrumMesh& mesh, const Eigen::VectorXd& x);

}  // namespace drumcal::coupled
