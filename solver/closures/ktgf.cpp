#include "closures/ktgf.hpp"

#include <algorithm>
#include <cmath>

namespace drumcal::ktgf {
namespace {
constexpr double kPi = 3.14159265358979323846;
}

double g0_ogawa(double alpha, double alpha_max) {
  return 1.0 / (1.0 - std::cbrt(alpha / alpha_max));
}

double dg0_ogawa_dalpha(double alpha, double alpha_max) {
  // d/dalpha [1 - (alpha/amax)^(1/3)]^-1 = (1/3) (alpha/amax)^(-2/3) / amax / [..]^2
  if (alpha <= 0.0) return 0.0;  // the slope is singular at 0 only through the cube root
  const double c = std::cbrt(alpha / alpha_max);
  const double den = 1.0 - c;
  return (1.0 / 3.0) / (c * c) / alpha_max / (den * den);
}

ValueSlope g0_ogawa_regularised(double alpha, double alpha_max, double ratio) {
  const double alpha_c = ratio * alpha_max;
  if (alpha <= alpha_c) {
    return {g0_ogawa(std::max(alpha, 0.0), alpha_max), dg0_ogawa_dalpha(std::max(alpha, 0.0), alpha_max)};
  }
  const double gc = g0_ogawa(alpha_c, alpha_max);
  const double sc = dg0_ogawa_dalpha(alpha_c, alpha_max);
  return {gc + sc * (alpha - alpha_c), sc};
}

double theta_dilute_cutoff(double alpha, double a_d, double b, double theta_eq, double theta_min) {
  if (alpha <= a_d) return theta_min;
  if (alpha >= a_d * (1.0 + b)) return theta_eq;
  const double x = (alpha - a_d) / (b * a_d);
  const double s = x * x * (3.0 - 2.0 * x);
  return std::exp(std::log(theta_min) + s * (std::log(theta_eq) - std::log(theta_min)));
}

double theta_floored(double theta, double theta_min) { return std::max(theta, theta_min); }

ValueSlope plastic_pressure(double alpha, double p_pl, double alpha_pl, double alpha_max, double n) {
  if (!(alpha > alpha_pl) || p_pl <= 0.0) return {0.0, 0.0};
  const double w = alpha_max - alpha_pl;
  // y = x / (1 - x), x = (alpha - alpha_pl) / w; continued linearly above x_c = 1 - 1e-6 so that
  // the function stays finite (the solver keeps alpha below alpha_max by damping, never there)
  const double xc = 1.0 - 1e-6;
  const double x = std::min((alpha - alpha_pl) / w, xc);
  const double y = x / (1.0 - x);
  const double p = p_pl * std::pow(y, n);
  const double dp = p_pl * n * std::pow(y, n - 1.0) / ((1.0 - x) * (1.0 - x)) / w;
  const double xr = (alpha - alpha_pl) / w;
  return xr <= xc ? ValueSlope{p, dp} : ValueSlope{p + dp * w * (xr - xc), dp};
}

double solids_pressure(double alpha, double rho, double e, double g0, double theta) {
  return alpha * rho * theta + 2.0 * alpha * alpha * rho * g0 * theta * (1.0 + e);
}

double dsolids_pressure_dalpha(double alpha, double rho, double e, double g0, double dg0,
                               double theta) {
  return rho * theta + 2.0 * rho * theta * (1.0 + e) * (2.0 * alpha * g0 + alpha * alpha * dg0);
}

double mu_s_collisional(double alpha, double rho, double d, double e, double g0, double theta) {
  return 0.8 * alpha * rho * d * g0 * (1.0 + e) * std::sqrt(theta / kPi);
}

double mu_s_kinetic(double alpha, double rho, double d, double e, double g0, double theta) {
  const double b = 1.0 + 0.8 * alpha * g0 * (1.0 + e);
  return 10.0 * rho * d * std::sqrt(theta * kPi) / (96.0 * g0 * (1.0 + e)) * b * b;
}

double lambda_s(double alpha, double rho, double d, double e, double g0, double theta) {
  return (4.0 / 3.0) * alpha * alpha * rho * d * g0 * (1.0 + e) * std::sqrt(theta / kPi);
}

double k_theta(double alpha, double rho, double d, double e, double g0, double theta) {
  const double b = 1.0 + 1.2 * alpha * g0 * (1.0 + e);  // 6/5, not the printed 64/5 (see header)
  return 150.0 * rho * d * std::sqrt(theta * kPi) / (384.0 * g0 * (1.0 + e)) * b * b +
         2.0 * alpha * alpha * rho * d * g0 * (1.0 + e) * std::sqrt(theta / kPi);
}

double gamma_theta(double alpha, double rho, double d, double e, double g0, double theta,
                   double div_u) {
  return 3.0 * (1.0 - e * e) * alpha * alpha * rho * g0 * theta *
         (4.0 / d * std::sqrt(theta / kPi) - div_u);
}

double phi_gs(double K_sg, double theta) { return -3.0 * K_sg * theta; }

double theta_algebraic(double alpha, double rho, double d, double e, double g0, double K_sg,
                       double D_ddot_D, double trace_D) {
  if (alpha <= 0.0) return 0.0;
  // Coefficients of each closure per power of s = sqrt(theta) (evaluated at theta = 1).
  const double mu1 = mu_s_collisional(alpha, rho, d, e, g0, 1.0) + mu_s_kinetic(alpha, rho, d, e, g0, 1.0);
  const double l1 = lambda_s(alpha, rho, d, e, g0, 1.0);
  const double P1 = solids_pressure(alpha, rho, e, g0, 1.0);
  const double Gc = 3.0 * (1.0 - e * e) * alpha * alpha * rho * g0;  // Eq. 15 = Gc s^2 (4/d s/sqrt(pi) - trD)
  const double G = Gc * 4.0 / (d * std::sqrt(kPi));
  const double G2 = Gc;
  const double A = std::max(0.0, alpha * (mu1 * (2.0 * D_ddot_D - (2.0 / 3.0) * trace_D * trace_D) +
                                          l1 * trace_D * trace_D));
  const double B = (P1 - G2) * trace_D + 3.0 * K_sg;
  if (A <= 0.0) return 0.0;  // no production: the non-negative root is s = 0
  if (G <= 0.0) {  // elastic particles (e = 1): no dissipation, balance is linear in s
    if (B <= 0.0) return 0.0;
    const double s = A / B;
    return s * s;
  }
  const double disc = B * B + 4.0 * G * A;
  // Stable form of (-B + sqrt(disc)) / (2G): avoids cancellation when B >> 0.
  const double s = (B >= 0.0) ? 2.0 * A / (B + std::sqrt(disc)) : (-B + std::sqrt(disc)) / (2.0 * G);
  return s * s;
}

}  // namespace drumcal::ktgf
