#pragma once
/// \file wall_model.hpp
/// Solids wall condition family (wall.solids): one object returns the tangential momentum
/// condition *and* the granular-energy flux, so the pair cannot be mismatched.
///
///   no_slip          U_sw = 0 (the solids move with the wall)
///   free_slip        tau_w = 0, zero granular-energy flux
///   johnson_jackson  Eq. (26):
///       tau_w = -(pi/6) sqrt(3) phi (alpha_s/alpha_max) rho_s g0 sqrt(Theta) U_sw     (collisional)
///               - N_f tan(delta) U_sw / sqrt(U_sw^2 + u_eps^2)                      (frictional)
///     with each part switchable (wall.collisional, wall.frictional), and the granular-energy
///     wall flux (physics notes, section 3), into the bed:
///       q_w = (pi/6) sqrt(3) phi (alpha_s/alpha_max) rho_s g0 sqrt(Theta) |U_sw|^2
///             - (pi/4) sqrt(3) (1 - e_w^2) (alpha_s/alpha_max) rho_s g0 Theta^(3/2)
///     or zero (wall.theta_flux = "zero").
///
/// U_sw is the solids slip relative to the moving wall (tangential component, signed), so
/// tau_w opposes it. u_eps is numerics.regularisation.slip_smoothing_ms (Coulomb smoothing):
/// u_eps -> 0 recovers the sign function of Eq. (26).
///
/// N_f: for the johnson_jackson frictional model it is p_fr of Eq. (23); for the proposed model,
/// which uses the granular pressure as its frictional pressure, p_s at the wall is taken. The study
/// does not say which; this is our interpretation (physics notes, section 3), applied by the
/// solver when it builds WallState::normal_stress.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/registry.hpp"
#include "scene/scene.hpp"

namespace drumcal {

struct WallState {
  double alpha_s;        ///< solids fraction in the wall cell [-]
  double g0;             ///< radial distribution in the wall cell [-]
  double theta;          ///< granular temperature in the wall cell (floored) [m2 s-2]
  double slip;           ///< U_sw: solids tangential velocity minus wall velocity [m s-1]
  double normal_stress;  ///< N_f [Pa]
};

struct WallResponse {
  bool no_slip = false;        ///< true: impose slip = 0 (tau and derivative unused)
  double tau = 0.0;            ///< wall shear stress on the solids along the tangent [Pa]
  double dtau_dslip = 0.0;     ///< d tau / d slip [Pa s m-1] (<= 0), for the implicit linearisation
  double tau_collisional = 0.0;  ///< collisional part of tau [Pa]
  double tau_frictional = 0.0;   ///< frictional part of tau [Pa]
  double theta_flux = 0.0;     ///< granular-energy flux into the bed [W m-2]
};

class WallModel {
 public:
  virtual ~WallModel() = default;
  virtual WallResponse evaluate(const WallState& s) const = 0;
  virtual std::string name() const = 0;
  /// True for the no-slip wall: the solids velocity at the wall is the wall's.
  virtual bool imposes_no_slip() const { return false; }
};

struct WallParameters {
  double alpha_max;
  double rho_s;
  WallSpec spec;
  RegularisationSpec reg;
};

std::unique_ptr<WallModel> make_wall_model(const std::string& name, const WallParameters& p);
std::vector<std::string> wall_model_names();
using WallModelMaker = std::function<std::unique_ptr<WallModel>(const WallParameters&)>;
/// Every solids wall model, by name and alias.
const Registry<WallModelMaker>& wall_models();

namespace jj_wall {
/// Collisional part of Eq. (26) [Pa].
double tau_collisional(double phi, double alpha_s, double alpha_max, double rho_s, double g0,
                       double theta, double slip);
/// Frictional part of Eq. (26) with Coulomb smoothing u_eps [Pa].
double tau_frictional(double normal_stress, double tan_delta, double slip, double u_eps);
/// Johnson-Jackson granular-energy wall flux into the bed [W m-2].
double theta_flux(double phi, double e_w, double alpha_s, double alpha_max, double rho_s, double g0,
                  double theta, double slip);
}  // namespace jj_wall

}  // namespace drumcal
