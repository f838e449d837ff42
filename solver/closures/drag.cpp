#include "closures/drag.hpp"

#include <cmath>
#include <functional>
#include <stdexcept>

namespace drumcal {
namespace drag {

double ergun(double alpha_s, double rho_g, double mu_g, double d, double slip) {
  const double alpha_g = 1.0 - alpha_s;
  return 150.0 * alpha_s * alpha_s * mu_g / (alpha_g * d * d) + 1.75 * rho_g * alpha_s * slip / d;
}

double wen_yu(double alpha_s, double rho_g, double mu_g, double d, double slip) {
  const double alpha_g = 1.0 - alpha_s;
  const double re = rho_g * d * slip / mu_g;
  const double are = alpha_g * re;
  // 3/4 C_D ... |dv| with C_D = 24/(a Re)(1 + 0.15 (a Re)^0.687) written without dividing by Re,
  // so it stays finite at zero slip: 3/4 * 24 mu_g/(alpha_g rho_g d) (1+...) * alpha_s alpha_g rho_g / d
  // Above alpha_g Re = 1000 the drag coefficient is the Newton value C_D = 0.44 (Wen and Yu;
  // Fluent theory guide, Gidaspow model); C_D |dv| = 0.44 |dv| there.
  const double cd_re_slip = are < 1000.0 ? 24.0 * mu_g / (alpha_g * rho_g * d) *
                                                (1.0 + 0.15 * std::pow(are, 0.687))
                                         : 0.44 * slip;
  return 0.75 * cd_re_slip * alpha_s * alpha_g * rho_g / d * std::pow(alpha_g, -2.65);
}

double gidaspow(double alpha_s, double rho_g, double mu_g, double d, double slip) {
  return (1.0 - alpha_s) > 0.8 ? wen_yu(alpha_s, rho_g, mu_g, d, slip)
                               : ergun(alpha_s, rho_g, mu_g, d, slip);
}

}  // namespace drag

namespace {
class GidaspowDrag final : public DragModel {
 public:
  double K(double a, double rg, double mg, double d, double s) const override {
    return drag::gidaspow(a, rg, mg, d, s);
  }
  std::string name() const override { return "gidaspow"; }
};
class WenYuDrag final : public DragModel {
 public:
  double K(double a, double rg, double mg, double d, double s) const override {
    return drag::wen_yu(a, rg, mg, d, s);
  }
  std::string name() const override { return "wen_yu"; }
};
class ErgunDrag final : public DragModel {
 public:
  double K(double a, double rg, double mg, double d, double s) const override {
    return drag::ergun(a, rg, mg, d, s);
  }
  std::string name() const override { return "ergun"; }
};

}  // namespace

const Registry<DragMaker>& drag_models() {
  static const Registry<DragMaker> r(
      "drag model", {{"ergun", [] { return std::make_unique<ErgunDrag>(); }},
                     {"gidaspow", [] { return std::make_unique<GidaspowDrag>(); }},
                     {"wen_yu", [] { return std::make_unique<WenYuDrag>(); }, {"wen-yu"}}});
  return r;
}

std::vector<std::string> drag_model_names() { return drag_models().names(); }

std::unique_ptr<DragModel> make_drag_model(const std::string& name) { return drag_models().get(name)(); }

}  // namespace drumcal
