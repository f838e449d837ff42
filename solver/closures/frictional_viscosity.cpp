#include "closures/frictional_viscosity.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>

#include "closures/smooth_bounds.hpp"

namespace drumcal {

double i2d_planar(double Dxx, double Dyy, double Dxy) {
  return ((Dxx - Dyy) * (Dxx - Dyy) + Dyy * Dyy + Dxx * Dxx) / 6.0 + Dxy * Dxy;
}

double proposed_k(double alpha_s, double k_lo, double k_hi, double alpha_split, double blend_width) {
  if (blend_width <= 0.0) return alpha_s < alpha_split ? k_lo : k_hi;
  const double w = 0.5 * (1.0 + std::tanh((alpha_s - alpha_split) / blend_width));
  return k_lo + (k_hi - k_lo) * w;
}

PfrValue johnson_jackson_p_fr(double alpha_s, double alpha_min, double alpha_max, double fr_pa,
                              double n, double p, double packing_ratio) {
  if (alpha_s <= alpha_min) return {0.0, 0.0};
  // Denominator (alpha_max - alpha)^p, continued linearly (value and slope) above alpha_c.
  const double alpha_c = packing_ratio * alpha_max;
  auto raw = [&](double a) { return fr_pa * std::pow(a - alpha_min, n) / std::pow(alpha_max - a, p); };
  auto draw = [&](double a) {
    return raw(a) * (n / (a - alpha_min) + p / (alpha_max - a));
  };
  if (alpha_s <= alpha_c || alpha_c <= alpha_min) return {raw(alpha_s), draw(alpha_s)};
  const double vc = raw(alpha_c), sc = draw(alpha_c);
  return {vc + sc * (alpha_s - alpha_c), sc};
}

double coulomb_frictional_viscosity(double p, double sin_beta, double i2d, double i2d_floor,
                                    double mu_max, double cap_width) {
  const double mu = p * sin_beta / (2.0 * std::sqrt(std::max(i2d, i2d_floor)));
  return smooth_cap(mu, mu_max, cap_width);
}

double mu_i_shear_rate(double i2d, double i2d_floor) {
  return 2.0 * std::sqrt(std::max(i2d, 0.0) + i2d_floor);
}

double inertial_number(double shear_rate, double d_s, double p, double rho_s) {
  if (p <= 0.0) return shear_rate > 0.0 ? std::numeric_limits<double>::infinity() : 0.0;
  return shear_rate * d_s / std::sqrt(p / rho_s);
}

MuIValue mu_i_jop(double I, double mu_s, double mu_2, double I_0) {
  if (std::isinf(I)) return {mu_2, 0.0};
  const double s = I_0 + I;
  return {mu_s + (mu_2 - mu_s) * I / s, (mu_2 - mu_s) * I_0 / (s * s)};
}

double mu_i_well_posedness(double mu, double nu) {
  return 4.0 * nu * nu - 4.0 * nu + mu * mu * (1.0 - 0.5 * nu) * (1.0 - 0.5 * nu);
}

namespace {
double jop_well_posedness(double I, double mu_s, double mu_2, double I_0) {
  const MuIValue m = mu_i_jop(I, mu_s, mu_2, I_0);
  return mu_i_well_posedness(m.mu, I * m.dmu_dI / m.mu);
}
}  // namespace

BarkerGrayJunction barker_gray_junction(double mu_s, double mu_2, double I_0, double alpha_bg) {
  // Upper end of the bracket: the I where Jop's mu is the tangent of the mean friction angle,
  // mu_s + (mu_2 - mu_s) I / (I_0 + I) = tan_m, i.e. I = I_0 (tan_m - mu_s) / (mu_2 - tan_m).
  const double tan_m = std::tan(0.5 * (std::atan(mu_s) + std::atan(mu_2)));
  const double I_hi0 = I_0 * (tan_m - mu_s) / (mu_2 - tan_m);
  if (!(mu_2 > mu_s) || !(jop_well_posedness(I_hi0, mu_s, mu_2, I_0) < 0.0))
    throw std::invalid_argument(
        "mu(I): Jop's curve with mu_s = " + std::to_string(mu_s) + ", mu_2 = " + std::to_string(mu_2) +
        ", I_0 = " + std::to_string(I_0) +
        " has no well-posed range to join the Barker-Gray regularisation to (mu_2 - mu_s too small)");
  // Bisection in ln I: C > 0 at the lower end (Jop is ill posed as I -> 0, C -> mu_s^2), C < 0 at
  // the upper end; it stops at a width of 1e-15 in ln I (about 56 halvings). Written by hand: a
  // bracketed sign change once per scene, and none of the linked libraries offers a 1-D root finder.
  double lo = std::log(1e-12), hi = std::log(I_hi0);
  for (int it = 0; it < 200 && hi - lo > 1e-15; ++it) {
    const double mid = 0.5 * (lo + hi);
    (jop_well_posedness(std::exp(mid), mu_s, mu_2, I_0) < 0.0 ? hi : lo) = mid;
  }
  const double I_1 = std::exp(hi);
  const double mu_1 = mu_i_jop(I_1, mu_s, mu_2, I_0).mu;
  return {I_1, I_1 * std::exp(alpha_bg / (mu_1 * mu_1))};
}

MuIValue mu_i_barker_gray(double I, double mu_s, double mu_2, double I_0, double alpha_bg,
                          const BarkerGrayJunction& j) {
  if (I >= j.I_1) return mu_i_jop(I, mu_s, mu_2, I_0);
  if (I <= 0.0) return {0.0, std::numeric_limits<double>::infinity()};
  // mu^2 = alpha / ln(A/I): d mu / d I = mu^3 / (2 alpha I).
  const double mu = std::sqrt(alpha_bg / std::log(j.A_minus / I));
  return {mu, mu * mu * mu / (2.0 * alpha_bg * I)};
}

double mu_i_frictional_viscosity(double alpha_s, double p, double i2d, double d_s, double rho_s,
                                 double mu_s, double mu_2, double I_0, double i2d_floor,
                                 double mu_max, const BarkerGrayJunction* barker_gray,
                                 double alpha_bg, double cap_width) {
  if (alpha_s <= 0.0 || p <= 0.0) return 0.0;
  const double gd = mu_i_shear_rate(i2d, i2d_floor);
  const double I = inertial_number(gd, d_s, p, rho_s);
  const double mu = barker_gray ? mu_i_barker_gray(I, mu_s, mu_2, I_0, alpha_bg, *barker_gray).mu
                                : mu_i_jop(I, mu_s, mu_2, I_0).mu;
  return smooth_cap(mu * p / (alpha_s * gd), mu_max, cap_width);
}

namespace {

class NoFrictionalViscosity final : public FrictionalViscosity {
 public:
  FrictionalStress evaluate(const FrictionalInput&) const override { return {}; }
  std::string name() const override { return "none"; }
};

class SchaefferViscosity final : public FrictionalViscosity {
 public:
  explicit SchaefferViscosity(const FrictionalParameters& p) : p_(p), sin_beta_(std::sin(p.spec.internal_friction_angle_rad)) {}
  FrictionalStress evaluate(const FrictionalInput& in) const override {
    FrictionalStress out;
    if (in.alpha_s > p_.spec.alpha_min)
      out.mu_fr = coulomb_frictional_viscosity(in.p_s, sin_beta_, in.i2d, p_.reg.i2d_floor_s2,
                                               p_.reg.mu_fr_max_pas, p_.mu_cap_width);
    return out;
  }
  std::string name() const override { return "schaeffer"; }

 private:
  FrictionalParameters p_;
  double sin_beta_;
};

class JohnsonJacksonViscosity final : public FrictionalViscosity {
 public:
  explicit JohnsonJacksonViscosity(const FrictionalParameters& p) : p_(p), sin_beta_(std::sin(p.spec.internal_friction_angle_rad)) {}
  FrictionalStress evaluate(const FrictionalInput& in) const override {
    FrictionalStress out;
    const PfrValue pf = johnson_jackson_p_fr(in.alpha_s, p_.spec.alpha_min, p_.alpha_max,
                                             p_.spec.jj_fr_pa, p_.spec.jj_n, p_.spec.jj_p,
                                             p_.reg.g0_alpha_ratio);
    out.p_fr = pf.p_fr;
    out.dp_fr_dalpha = pf.dp_fr_dalpha;
    out.mu_fr = coulomb_frictional_viscosity(pf.p_fr, sin_beta_, in.i2d, p_.reg.i2d_floor_s2,
                                             p_.reg.mu_fr_max_pas, p_.mu_cap_width);
    return out;
  }
  std::string name() const override { return "johnson_jackson"; }
  bool has_frictional_pressure() const override { return true; }

 private:
  FrictionalParameters p_;
  double sin_beta_;
};

class ProposedViscosity final : public FrictionalViscosity {
 public:
  explicit ProposedViscosity(const FrictionalParameters& p) : p_(p) {}
  FrictionalStress evaluate(const FrictionalInput& in) const override {
    FrictionalStress out;
    const double k = proposed_k(in.alpha_s, p_.spec.k_lo, p_.spec.k_hi, p_.spec.alpha_split,
                                p_.spec.blend_width);
    out.mu_fr = smooth_cap(k * in.p_s, p_.reg.mu_fr_max_pas, p_.mu_cap_width);
    return out;
  }
  std::string name() const override { return "proposed"; }

 private:
  FrictionalParameters p_;
};

class MuIViscosity final : public FrictionalViscosity {
 public:
  explicit MuIViscosity(const FrictionalParameters& p) : p_(p) {
    if (p_.reg.mu_i_barker_gray)
      junction_ = barker_gray_junction(p_.spec.mu_s, p_.spec.mu_2, p_.spec.I_0,
                                       p_.reg.mu_i_barker_gray_alpha);
  }
  FrictionalStress evaluate(const FrictionalInput& in) const override {
    FrictionalStress out;
    out.mu_fr = mu_i_frictional_viscosity(in.alpha_s, in.p_s, in.i2d, p_.d_s, p_.rho_s,
                                          p_.spec.mu_s, p_.spec.mu_2, p_.spec.I_0,
                                          p_.reg.i2d_floor_s2, p_.reg.mu_fr_max_pas,
                                          p_.reg.mu_i_barker_gray ? &junction_ : nullptr,
                                          p_.reg.mu_i_barker_gray_alpha, p_.mu_cap_width);
    return out;
  }
  std::string name() const override { return "mu_i"; }

 private:
  FrictionalParameters p_;
  BarkerGrayJunction junction_{0.0, 0.0};
};

}  // namespace

const Registry<FrictionalViscosityMaker>& frictional_viscosities() {
  using P = const FrictionalParameters&;
  static const Registry<FrictionalViscosityMaker> r(
      "frictional viscosity model",
      {{"johnson_jackson", [](P p) { return std::make_unique<JohnsonJacksonViscosity>(p); }, {"johnson-jackson"}},
       {"mu_i", [](P p) { return std::make_unique<MuIViscosity>(p); }, {"mu(I)"}},
       {"none", [](P) { return std::make_unique<NoFrictionalViscosity>(); }},
       {"proposed", [](P p) { return std::make_unique<ProposedViscosity>(p); }},
       {"schaeffer", [](P p) { return std::make_unique<SchaefferViscosity>(p); }}});
  return r;
}

std::vector<std::string> frictional_viscosity_names() { return frictional_viscosities().names(); }

std::unique_ptr<FrictionalViscosity> make_frictional_viscosity(const std::string& name,
                                                               const FrictionalParameters& p) {
  return frictional_viscosities().get(name)(p);
}

}  // namespace drumcal
