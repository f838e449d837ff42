#pragma once
/// \file drag.hpp
/// Gas-solid momentum exchange coefficient K_sg [kg m-3 s-1] (study, Eqs. 4-5; Gidaspow:
/// Ergun for alpha_g <= 0.8, Wen and Yu above, as in Fluent's theory guide).
/// Inputs: alpha_s [-], rho_g [kg m-3], mu_g [Pa s], d_s [m], slip = |v_s - v_g| [m s-1].
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/registry.hpp"

namespace drumcal {

namespace drag {
/// Ergun: K = 150 alpha_s^2 mu_g / (alpha_g d^2) + 1.75 rho_g alpha_s |dv| / d.
double ergun(double alpha_s, double rho_g, double mu_g, double d, double slip);
/// Wen-Yu: K = 3/4 C_D alpha_s alpha_g rho_g |dv| / d alpha_g^-2.65,
/// C_D = 24 / (alpha_g Re) [1 + 0.15 (alpha_g Re)^0.687] for alpha_g Re < 1000, 0.44 above,
/// Re = rho_g d |dv| / mu_g.
/// Finite at zero slip: K -> 18 mu_g alpha_s alpha_g^-2.65 / d^2.
double wen_yu(double alpha_s, double rho_g, double mu_g, double d, double slip);
/// Gidaspow: Ergun for alpha_g <= 0.8, Wen-Yu for alpha_g > 0.8.
double gidaspow(double alpha_s, double rho_g, double mu_g, double d, double slip);
}  // namespace drag

/// Selectable drag law (models.drag.model).
class DragModel {
 public:
  virtual ~DragModel() = default;
  virtual double K(double alpha_s, double rho_g, double mu_g, double d, double slip) const = 0;
  virtual std::string name() const = 0;
};

/// Factory: "gidaspow", "wen_yu", "ergun". Unknown names throw std::invalid_argument listing the
/// valid ones.
std::unique_ptr<DragModel> make_drag_model(const std::string& name);
using DragMaker = std::function<std::unique_ptr<DragModel>()>;
/// Every drag model, by name and alias.
const Registry<DragMaker>& drag_models();
std::vector<std::string> drag_model_names();

}  // namespace drumcal
