#pragma once
/// \file smooth_bounds.hpp
/// Smooth forms of min(x, c) and max(x, f) with a named width; w = 0 is the sharp form.
#include <cmath>

namespace drumcal {

/// Smooth cap and floor of a non-negative quantity, `numerics.regularisation.coupled_cap_width`
/// (w), as p-norms with n = 1 / w:
///   cap_w(x; c)   = (x^-n + c^-n)^(-1/n)   (for min(x, c)),
///   floor_w(x; f) = (x^n + f^n)^(1/n)      (for max(x, f)),
/// C-infinity for x > 0; they are 2^(-w) c and 2^w f at the bound and relatively close to the
/// sharp forms away from it (1 - cap_w / x ~ (x / c)^n / n for x << c), so a quantity many
/// decades below its cap (Theta ~ 1e-8 under a 0.1 cap) is not shifted; w -> 0 is min and max.
/// The coupled step uses them, with w = `numerics.regularisation.coupled_cap_width`, for the
/// frictional viscosity cap mu_fr_max_pas (FrictionalParameters::mu_cap_width) and for the
/// algebraic Theta's floor theta_min_m2s2 and cap theta_max_m2s2; the segregated step keeps w = 0.
inline double smooth_cap(double x, double c, double w) {
  if (w <= 0.0 || x <= 0.0) return c < x ? c : x;  // std::min(x, c), NaN passed on as it does
  const double n = 1.0 / w, lo = x < c ? x : c, hi = x < c ? c : x;
  return lo / std::pow(1.0 + std::pow(lo / hi, n), w);
}
inline double smooth_floor(double x, double f, double w) {
  if (w <= 0.0 || x <= 0.0) return x > f ? x : f;
  const double n = 1.0 / w, lo = x < f ? x : f, hi = x < f ? f : x;
  return hi * std::pow(1.0 + std::pow(lo / hi, n), w);
}

}  // namespace drumcal
