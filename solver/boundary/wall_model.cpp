#include "boundary/wall_model.hpp"

#include "scene/choices.hpp"

#include <cmath>
#include <functional>
#include <stdexcept>

namespace drumcal {
namespace jj_wall {
namespace {
constexpr double kPiLocal = 3.14159265358979323846;
const double kSqrt3 = std::sqrt(3.0);
}  // namespace

double tau_collisional(double phi, double alpha_s, double alpha_max, double rho_s, double g0,
                       double theta, double slip) {
  return -(kPiLocal / 6.0) * kSqrt3 * phi * (alpha_s / alpha_max) * rho_s * g0 * std::sqrt(theta) * slip;
}

double tau_frictional(double normal_stress, double tan_delta, double slip, double u_eps) {
  return -normal_stress * tan_delta * slip / std::sqrt(slip * slip + u_eps * u_eps);
}

double theta_flux(double phi, double e_w, double alpha_s, double alpha_max, double rho_s, double g0,
                  double theta, double slip) {
  const double c = (alpha_s / alpha_max) * rho_s * g0 * kSqrt3;
  return (kPiLocal / 6.0) * phi * c * std::sqrt(theta) * slip * slip -
         (kPiLocal / 4.0) * (1.0 - e_w * e_w) * c * theta * std::sqrt(theta);
}
}  // namespace jj_wall

namespace {

class NoSlipWall final : public WallModel {
 public:
  WallResponse evaluate(const WallState&) const override {
    WallResponse r;
    r.no_slip = true;
    return r;
  }
  std::string name() const override { return "no_slip"; }
  bool imposes_no_slip() const override { return true; }
};

class FreeSlipWall final : public WallModel {
 public:
  WallResponse evaluate(const WallState&) const override { return {}; }
  std::string name() const override { return "free_slip"; }
};

class JohnsonJacksonWall final : public WallModel {
 public:
  explicit JohnsonJacksonWall(const WallParameters& p)
      : p_(p),
        tan_delta_(std::tan(p.spec.friction_angle_rad)),
        theta_flux_(wall_theta_fluxes().get(p.spec.theta_flux)) {}
  WallResponse evaluate(const WallState& s) const override {
    WallResponse r;
    const double u_eps = p_.reg.slip_smoothing_ms;
    if (p_.spec.collisional) {
      r.tau_collisional = jj_wall::tau_collisional(p_.spec.specularity, s.alpha_s, p_.alpha_max,
                                                   p_.rho_s, s.g0, s.theta, s.slip);
      r.dtau_dslip += jj_wall::tau_collisional(p_.spec.specularity, s.alpha_s, p_.alpha_max,
                                               p_.rho_s, s.g0, s.theta, 1.0);
    }
    if (p_.spec.frictional) {
      r.tau_frictional = jj_wall::tau_frictional(s.normal_stress, tan_delta_, s.slip, u_eps);
      // d/dU [U / sqrt(U^2+eps^2)] = eps^2 / (U^2+eps^2)^(3/2)
      const double q = s.slip * s.slip + u_eps * u_eps;
      r.dtau_dslip += -s.normal_stress * tan_delta_ * u_eps * u_eps / (q * std::sqrt(q));
    }
    r.tau = r.tau_collisional + r.tau_frictional;
    if (theta_flux_ == WallThetaFlux::kJohnsonJackson) {
      // With the collisional part off (phi taken as 0 in the production term) only the
      // dissipation by inelastic wall collisions remains.
      const double phi = p_.spec.collisional ? p_.spec.specularity : 0.0;
      r.theta_flux = jj_wall::theta_flux(phi, p_.spec.restitution, s.alpha_s, p_.alpha_max,
                                         p_.rho_s, s.g0, s.theta, s.slip);
    }
    return r;
  }
  std::string name() const override { return "johnson_jackson"; }

 private:
  WallParameters p_;
  double tan_delta_;
  WallThetaFlux theta_flux_;
};

}  // namespace

const Registry<WallModelMaker>& wall_models() {
  using P = const WallParameters&;
  static const Registry<WallModelMaker> r(
      "wall model",
      {{"free_slip", [](P) { return std::make_unique<FreeSlipWall>(); }, {"free-slip"}},
       {"johnson_jackson", [](P p) { return std::make_unique<JohnsonJacksonWall>(p); }, {"johnson-jackson"}},
       {"no_slip", [](P) { return std::make_unique<NoSlipWall>(); }, {"no-slip"}}});
  return r;
}

std::vector<std::string> wall_model_names() { return wall_models().names(); }

std::unique_ptr<WallModel> make_wall_model(const std::string& name, const WallParameters& p) {
  return wall_models().get(name)(p);
}

}  // namespace drumcal
