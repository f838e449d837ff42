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
#include <string>
#include <vector>

#include "coupled/jacobian.hpp"

namespace drumcal::coupled {

struct NewtonOptions {
  double tol = 1e-10;        ///< on max_i |F_i| / row_scale_i
  int max_iterations = 50;   ///< Newton (or continuation) steps
  double min_step = 1.0 / 64.0;  ///< smallest line-search factor
  bool pseudo_transient = false;
  double ptc_dtau0 = 1e-3;   ///< first pseudo-time step [s]
  double ptc_dtau_max = 1e8; ///< [s]
};

struct NewtonReport {
  bool converged = false;
  int iterations = 0;           ///< linear solves
  int continuation_steps = 0;   ///< iterations taken with a finite dtau
  std::vector<double> residual_history;  ///< scaled max norm of F at every iterate, the start included
  std::vector<double> dtau_history;      ///< pseudo-time step of every accepted continuation step [s]
  double jacobian_s = 0, factorisation_s = 0;
  int colours = 0;
  long residual_evaluations = 0;
  std::string reason;
};

/// Solves F(x) = 0 (steady, be == nullptr, or one backward-Euler step) from x in place.
NewtonReport newton_solve(const Residual& residual, Eigen::VectorXd& x, const NewtonOptions& opt,
                          const BackwardEulerTerms* be = nullptr);

}  // namespace drumcal::coupled
