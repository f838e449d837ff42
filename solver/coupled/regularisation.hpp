#pragma once
/// \file regularisation.hpp
/// The smooth switches of the coupled residual, one pure function each. Every width is a scene
/// key under numerics.regularisation (docs/coupled-step.md) and has its sharp limit at width 0,
/// which the verification tests check.
#include <cmath>

#include "closures/smooth_bounds.hpp"

namespace drumcal::coupled {

/// Smooth floor of the solids fraction, `numerics.regularisation.coupled_alpha_floor_width` (eps):
///   alpha_+ = (x + sqrt(x^2 + eps^2)) / 2.
/// alpha_+ > 0 for every x, it is C-infinity, and alpha_+ - max(x, 0) lies in (0, eps / 2]
/// (largest at x = 0), so eps -> 0 is max(x, 0). The closures (g0, p_s, mu_s, Theta) and the
/// weight in gravity and inertia see alpha_+; the continuity flux carries x itself, so that a
/// cell nothing flows into keeps exactly x = 0.
inline double smooth_alpha_floor(double x, double eps) {
  if (eps <= 0.0) return x > 0.0 ? x : 0.0;
  return 0.5 * (x + std::sqrt(x * x + eps * eps));
}

/// d alpha_+ / d x of smooth_alpha_floor: (1 + x / sqrt(x^2 + eps^2)) / 2, the step H(x) at eps = 0.
inline double smooth_alpha_floor_slope(double x, double eps) {
  if (eps <= 0.0) return x > 0.0 ? 1.0 : 0.0;
  return 0.5 * (1.0 + x / std::sqrt(x * x + eps * eps));
}

/// Dilute-cell weight, `numerics.regularisation.coupled_dilute_alpha` (alpha_d) and
/// `coupled_dilute_width` (delta):
///   w = (1 + tanh((alpha - alpha_d) / delta)) / 2,
/// 1 in a cell with solids (alpha >> alpha_d), 0 in an empty one. A cell's momentum rows are
/// w (its physical balance) + (1 - w) (the dilute-cell condition), see dilute_velocity_force.
/// delta -> 0 is the step H(alpha - alpha_d) of MFiX's dilute cells (EP_s < DIL_EP_s).
inline double dilute_weight(double alpha, double alpha_d, double delta) {
  if (delta <= 0.0) return alpha > alpha_d ? 1.0 : (alpha < alpha_d ? 0.0 : 0.5);
  return 0.5 * (1.0 + std::tanh((alpha - alpha_d) / delta));
}

/// dw / d alpha of dilute_weight: (1 - tanh^2((alpha - alpha_d) / delta)) / (2 delta); 0 at delta = 0.
inline double dilute_weight_slope(double alpha, double alpha_d, double delta) {
  if (delta <= 0.0) return 0.0;
  const double th = std::tanh((alpha - alpha_d) / delta);
  return 0.5 * (1.0 - th * th) / delta;
}

/// The dilute-cell condition on the solids velocity of cell c, as a force [N m-1]:
///   S (u_target - u_c),  S = rho_s alpha_max g A_c / U_ref,
/// so that a velocity error of U_ref weighs as much as the packed cell's weight in the physical
/// rows (the same row scale). u_target is the mean of the cell's face neighbours' velocities (the
/// wall velocity on a wall face) plus the settling velocity v_t g / |g|
/// (`numerics.regularisation.coupled_settling_ms`, default 0). MFiX sets dilute cells to the
/// neighbours' mean; v_t > 0 makes the freeboard drain downward, but the surface cells then see
/// the freeboard's larger velocities in their strain rates (docs/coupled-step.md, finding 5).
inline double dilute_relaxation_coefficient(double rho_s, double alpha_max, double g, double area, double u_ref) {
  return rho_s * alpha_max * g * area / u_ref;
}

/// Smooth upwind sign of the face velocity U = u_f . n, `numerics.regularisation.coupled_upwind_width_ms` (u_w):
///   s = U / sqrt(U^2 + u_w^2),  s -> sign(U) as u_w -> 0; u_w -> inf is the central scheme.
inline double smooth_upwind_sign(double U, double u_w) {
  if (u_w <= 0.0) return U > 0.0 ? 1.0 : (U < 0.0 ? -1.0 : 0.0);
  return U / std::sqrt(U * U + u_w * u_w);
}

/// Face solids fraction of the continuity flux, owner P -> neighbour N, w the linear
/// interpolation weight of P and s the smooth upwind sign:
///   alpha_f = (1 + s) a_P / 2 + (1 - s) a_N / 2 + (1 - s^2) (w - 1/2) (a_P - a_N),
/// smooth in s; s = 1 gives a_P, s = -1 gives a_N (first-order upwind), s = 0 the linear
/// interpolation w a_P + (1 - w) a_N.
inline double smooth_upwind_alpha(double aP, double aN, double w, double s) {
  return 0.5 * (1.0 + s) * aP + 0.5 * (1.0 - s) * aN + (1.0 - s * s) * (w - 0.5) * (aP - aN);
}


/// Smooth cap and floor: closures/smooth_bounds.hpp (shared with the frictional viscosity's cap).
using drumcal::smooth_cap;
using drumcal::smooth_floor;

}  // namespace drumcal::coupled
