#include "forward/closure_report.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "boundary/wall_model.hpp"
#include "boundary/wall_normal_stress.hpp"
#include "closures/drag.hpp"
#include "closures/frictional_viscosity.hpp"
#include "closures/ktgf.hpp"
#include "scene/schema.hpp"

namespace drumcal {

namespace {

/// The mu(I) rheology's intermediate values, from the same pure functions the model calls.
nlohmann::json mu_i_values(const Scene& s, double i2d, double p_s, double mu_fr) {
  const auto& reg = s.numerics.regularisation;
  const double d = s.particles.diameter_m, rho = s.particles.density_kgm3;
  const auto& f = s.models.friction;
  const double gd = mu_i_shear_rate(i2d, reg.i2d_floor_s2);
  const double I = inertial_number(gd, d, p_s, rho);
  const MuIValue jop = mu_i_jop(I, f.mu_s, f.mu_2, f.I_0);
  nlohmann::json m = {{"shear_rate", gd},
                      {"I", std::isfinite(I) ? nlohmann::json(I) : nlohmann::json(nullptr)},
                      {"mu_jop", jop.mu},
                      {"mu_I", jop.mu},
                      {"dmu_dI", jop.dmu_dI},
                      {"mu_fr", mu_fr},
                      {"barker_gray", reg.mu_i_barker_gray}};
  if (reg.mu_i_barker_gray) {
    const BarkerGrayJunction bj = barker_gray_junction(f.mu_s, f.mu_2, f.I_0, reg.mu_i_barker_gray_alpha);
    const MuIValue bg = mu_i_barker_gray(I, f.mu_s, f.mu_2, f.I_0, reg.mu_i_barker_gray_alpha, bj);
    m["mu_I"] = bg.mu;
    m["dmu_dI"] = bg.dmu_dI;
    m["I_1N"] = bj.I_1;
    m["A_minus"] = bj.A_minus;
  }
  return m;
}

/// The parameters the closures use, in file units.
nlohmann::json closure_parameters(const Scene& s) {
  const auto& p = s.particles;
  const auto& reg = s.numerics.regularisation;
  const auto& f = s.models.friction;
  const auto& wl = s.wall;
  const double d = p.diameter_m, rho = p.density_kgm3, e = p.restitution;
  return {
      {"d_s", d},
      {"rho_s", rho},
      {"rho_g", s.gas.density_kgm3},
      {"mu_g", s.gas.viscosity_pas},
      {"e_s", e},
      {"alpha_max", p.alpha_max},
      {"k_lo", f.k_lo},
      {"k_hi", f.k_hi},
      {"alpha_split", f.alpha_split},
      {"blend_width", f.blend_width},
      {"internal_friction_angle_deg", key_number(s, *find_key("models.friction.internal_friction_angle_deg"))},
      {"alpha_min", f.alpha_min},
      {"jj_fr_pa", f.jj_fr_pa},
      {"jj_n", f.jj_n},
      {"jj_p", f.jj_p},
      {"mu_s", f.mu_s},
      {"mu_2", f.mu_2},
      {"I_0", f.I_0},
      {"mu_i_barker_gray", reg.mu_i_barker_gray},
      {"mu_i_barker_gray_alpha", reg.mu_i_barker_gray_alpha},
      {"collisional", wl.collisional},
      {"specularity", wl.specularity},
      {"frictional", wl.frictional},
      {"friction_angle_deg", key_number(s, *find_key("wall.friction_angle_deg"))},
      {"e_w", wl.restitution},
      {"g0_alpha_ratio", reg.g0_alpha_ratio},
      {"i2d_floor_s2", reg.i2d_floor_s2},
      {"mu_fr_max_pas", reg.mu_fr_max_pas},
      {"theta_min_m2s2", reg.theta_min_m2s2},
      {"slip_smoothing_ms", reg.slip_smoothing_ms},
      {"plastic_pressure_pa", reg.plastic_pressure_pa},
      {"plastic_onset", reg.plastic_onset},
      {"plastic_exponent", reg.plastic_exponent}};
}

}  // namespace

nlohmann::json closure_report(const Scene& s, const ClosureState& st) {
  const auto& p = s.particles;
  const auto& reg = s.numerics.regularisation;
  const double a = st.alpha, rho = p.density_kgm3, d = p.diameter_m, e = p.restitution;
  const double theta = ktgf::theta_floored(st.theta, reg.theta_min_m2s2);
  const ktgf::ValueSlope g = ktgf::g0_ogawa_regularised(a, p.alpha_max, reg.g0_alpha_ratio);

  nlohmann::json j;
  j["scene"] = s.source_file;
  j["state"] = {{"alpha_s", a},       {"theta_input", st.theta}, {"theta_used", theta},
                {"i2d", st.i2d},       {"div_u", st.div_u},       {"slip", st.slip},
                {"wall_slip", st.wall_slip}, {"rpm", s.operation.rpm}};
  j["g0"] = g.value;
  j["dg0_dalpha"] = g.slope;
  j["g0_unregularised"] =
      a < p.alpha_max ? nlohmann::json(ktgf::g0_ogawa(a, p.alpha_max)) : nlohmann::json(nullptr);
  // The granular pressure as the two-fluid step composes it: Eq. 17 plus the plastic packing
  // pressure (numerics.regularisation.plastic_*); the frictional model and the wall see the sum.
  const double p_kc = ktgf::solids_pressure(a, rho, e, g.value, theta);
  const ktgf::ValueSlope pl =
      ktgf::plastic_pressure(a, reg.plastic_pressure_pa, reg.plastic_onset, p.alpha_max, reg.plastic_exponent);
  const double p_s = p_kc + pl.value;
  j["p_s_kinetic_collisional"] = p_kc;
  j["p_plastic"] = pl.value;
  j["p_s"] = p_s;
  j["dp_s_dalpha"] = ktgf::dsolids_pressure_dalpha(a, rho, e, g.value, g.slope, theta) + pl.slope;
  const double mu_col = ktgf::mu_s_collisional(a, rho, d, e, g.value, theta);
  const double mu_kin = ktgf::mu_s_kinetic(a, rho, d, e, g.value, theta);
  j["mu_s_col"] = mu_col;
  j["mu_s_kin"] = mu_kin;
  j["lambda_s"] = ktgf::lambda_s(a, rho, d, e, g.value, theta);
  j["k_theta"] = ktgf::k_theta(a, rho, d, e, g.value, theta);
  j["gamma_theta"] = ktgf::gamma_theta(a, rho, d, e, g.value, theta, st.div_u);

  const auto drag = make_drag_model(s.models.drag.model);
  const double K = drag->K(a, s.gas.density_kgm3, s.gas.viscosity_pas, d, st.slip);
  j["K_sg"] = K;
  j["phi_gs"] = ktgf::phi_gs(K, theta);

  const auto fr = make_frictional_viscosity(s.models.friction.model,
                                            FrictionalParameters{p.alpha_max, s.models.friction, reg, d, rho});
  const FrictionalStress fs = fr->evaluate(FrictionalInput{a, p_s, st.i2d});
  j["mu_fr"] = fs.mu_fr;
  j["p_fr"] = fs.p_fr;
  j["dp_fr_dalpha"] = fs.dp_fr_dalpha;
  j["mu_s"] = mu_col + mu_kin + fs.mu_fr;  // Eq. 22 with Eq. 8's kinetic-collisional part
  if (s.models.friction.model == "mu_i") j["mu_i"] = mu_i_values(s, st.i2d, p_s, fs.mu_fr);

  // Algebraic Theta for the strain rate D = [[div/2, Dxy], [Dxy, div/2]] with Dxy chosen so that
  // I2D(D) = --i2d (i2d_planar gives div^2/12 + Dxy^2); Dxy = 0 if --i2d is below div^2/12.
  const double dxx = 0.5 * st.div_u;
  const double dxy = std::sqrt(std::max(0.0, st.i2d - st.div_u * st.div_u / 12.0));
  j["theta_algebraic"] = ktgf::theta_algebraic(a, rho, d, e, g.value, K,
                                               2.0 * dxx * dxx + 2.0 * dxy * dxy, st.div_u);

  const double n_f = wall_normal_stress(s.models.friction.model, p_s, fs.p_fr);
  const auto wall = make_wall_model(s.wall.solids, WallParameters{p.alpha_max, rho, s.wall, reg});
  const WallResponse w = wall->evaluate(WallState{a, g.value, theta, st.wall_slip, n_f});
  j["wall_normal_stress"] = n_f;
  j["wall_no_slip"] = w.no_slip;
  j["tau_wall_collisional"] = w.tau_collisional;
  j["tau_wall_frictional"] = w.tau_frictional;
  j["tau_wall"] = w.tau;
  j["dtau_wall_dslip"] = w.dtau_dslip;
  j["wall_theta_flux"] = w.theta_flux;

  const auto& f = s.models.friction;
  const auto& wl = s.wall;
  j["models"] = {{"drag", s.models.drag.model},
                 {"radial_distribution", s.models.radial_distribution.model},
                 {"granular_temperature", s.models.granular_temperature.model},
                 {"friction", f.model},
                 {"wall_solids", wl.solids},
                 {"wall_theta_flux", wl.theta_flux},
                 {"wall_normal_stress", fr->has_frictional_pressure() ? "p_fr" : "p_s"}};
  j["parameters"] = closure_parameters(s);
  return j;
}

}  // namespace drumcal
