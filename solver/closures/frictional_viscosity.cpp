#include "closures/frictional_viscosity.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <stdexcept>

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
                                    double mu_max) {
  const double mu = p * sin_beta / (2.0 * std::sqrt(std::max(i2d, i2d_floor)));
  return std::min(mu, mu_max);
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
                                               p_.reg.mu_fr_max_pas);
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
                                             p_.reg.mu_fr_max_pas);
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
    out.mu_fr = std::min(k * in.p_s, p_.reg.mu_fr_max_pas);
    return out;
  }
  std::string name() const override { return "proposed"; }

 private:
  FrictionalParameters p_;
};

using Maker = std::function<std::unique_ptr<FrictionalViscosity>(const FrictionalParameters&)>;
const std::map<std::string, Maker>& registry() {
  static const std::map<std::string, Maker> r = {
      {"none", [](const FrictionalParameters&) { return std::make_unique<NoFrictionalViscosity>(); }},
      {"schaeffer", [](const FrictionalParameters& p) { return std::make_unique<SchaefferViscosity>(p); }},
      {"johnson_jackson", [](const FrictionalParameters& p) { return std::make_unique<JohnsonJacksonViscosity>(p); }},
      {"proposed", [](const FrictionalParameters& p) { return std::make_unique<ProposedViscosity>(p); }},
  };
  return r;
}

}  // namespace

std::vector<std::string> frictional_viscosity_names() {
  std::vector<std::string> n;
  for (const auto& [k, v] : registry()) n.push_back(k);
  return n;
}

std::unique_ptr<FrictionalViscosity> make_frictional_viscosity(const std::string& name,
                                                               const FrictionalParameters& p) {
  const auto it = registry().find(name);
  if (it == registry().end()) {
    std::string valid;
    for (const auto& n : frictional_viscosity_names()) valid += (valid.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown frictional viscosity model '" + name + "' (valid: " + valid + ")");
  }
  return it->second(p);
}

}  // namespace drumcal
