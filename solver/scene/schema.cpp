#include "scene/schema.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <unordered_map>
#include <utility>

#include "boundary/wall_model.hpp"
#include "closures/drag.hpp"
#include "closures/frictional_viscosity.hpp"
#include "common/input_error.hpp"
#include "scene/choices.hpp"

namespace drumcal {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDeg = kPi / 180.0;

struct Range {
  double lo;
  bool lo_open;
  double hi;
  bool hi_open;
};
constexpr Range open01{0.0, true, 1.0, true};            // (0, 1)
constexpr Range closed01{0.0, false, 1.0, false};        // [0, 1]
constexpr Range positive{0.0, true, kInf, false};        // (0, inf)
constexpr Range nonnegative{0.0, false, kInf, false};    // [0, inf)
constexpr Range angle_deg{0.0, false, 90.0, true};       // [0, 90)
constexpr Range unbounded{-kInf, false, kInf, false};

KeyInfo with_range(KeyInfo k, Range r) {
  k.lo = r.lo;
  k.lo_open = r.lo_open;
  k.hi = r.hi;
  k.hi_open = r.hi_open;
  return k;
}

KeyInfo float_key(std::string path, double* (*f)(Scene&), std::string unit, Range r,
                  std::string doc, double to_si = 1.0) {
  KeyInfo k;
  k.path = std::move(path);
  k.type = KeyType::kFloat;
  k.f = f;
  k.unit = std::move(unit);
  k.doc = std::move(doc);
  k.to_si = to_si;
  return with_range(std::move(k), r);
}

KeyInfo int_key(std::string path, int* (*i)(Scene&), Range r, std::string doc) {
  KeyInfo k;
  k.path = std::move(path);
  k.type = KeyType::kInt;
  k.i = i;
  k.unit = "-";
  k.doc = std::move(doc);
  return with_range(std::move(k), r);
}

KeyInfo bool_key(std::string path, bool* (*b)(Scene&), std::string doc) {
  KeyInfo k;
  k.path = std::move(path);
  k.type = KeyType::kBool;
  k.b = b;
  k.unit = "-";
  k.doc = std::move(doc);
  return k;
}

KeyInfo string_key(std::string path, std::string* (*s)(Scene&), std::string doc) {
  KeyInfo k;
  k.path = std::move(path);
  k.type = KeyType::kString;
  k.s = s;
  k.unit = "-";
  k.doc = std::move(doc);
  return k;
}

/// An enum key's names and aliases are those of its registry (common/registry.hpp).
template <class Value>
KeyInfo enum_key(std::string path, std::string* (*s)(Scene&), const Registry<Value>& registry,
                 std::string doc) {
  KeyInfo k = string_key(std::move(path), s, std::move(doc));
  k.type = KeyType::kEnum;
  k.choices = registry.names();
  k.aliases = registry.aliases();
  return k;
}

#define DRUMCAL_MEMBER(expr) [](Scene& s) { return &s.expr; }

// Over 120 lines by design: the table of every scene key, one entry each, read top to bottom.
std::vector<KeyInfo> build_keys() {
  std::vector<KeyInfo> k;
  // --- header -------------------------------------------------------------------------------
  k.push_back(string_key("title", DRUMCAL_MEMBER(title), "one-line title of the scene"));
  k.push_back(string_key("reference", DRUMCAL_MEMBER(reference),
                         "where the configuration comes from (paper, table, figure)"));
  k.push_back(string_key("description", DRUMCAL_MEMBER(description),
                         "what this scene is (free text)"));
  // --- drum ---------------------------------------------------------------------------------
  k.push_back(float_key("drum.diameter_m", DRUMCAL_MEMBER(drum.diameter_m), "m", positive,
                        "drum inner diameter D (study Table 1: 0.1 m)"));
  k.push_back(float_key("drum.fill_fraction", DRUMCAL_MEMBER(drum.fill_fraction), "-", open01,
                        "bed area / drum cross-section of the initial flat bed (Table 1: 0.35)"));
  // --- particles ----------------------------------------------------------------------------
  k.push_back(float_key("particles.diameter_m", DRUMCAL_MEMBER(particles.diameter_m), "m",
                        positive, "particle diameter d_s (Table 1: 3e-3 m)"));
  k.push_back(float_key("particles.density_kgm3", DRUMCAL_MEMBER(particles.density_kgm3),
                        "kg m-3", positive, "particle density rho_s (Table 1: 2500)"));
  k.push_back(float_key("particles.restitution", DRUMCAL_MEMBER(particles.restitution), "-",
                        closed01, "particle-particle restitution e_s, Eqs. 9-17 (Table 1: 0.9)"));
  k.push_back(float_key("particles.alpha_max", DRUMCAL_MEMBER(particles.alpha_max), "-", open01,
                        "packing limit alpha_s,max of Eqs. 18, 23 (study: 0.63)"));
  k.push_back(float_key("particles.alpha_init", DRUMCAL_MEMBER(particles.alpha_init), "-",
                        open01,
                        "solids fraction of the initial flat bed; must be < alpha_max (study: 0.6)"));
  // --- gas ----------------------------------------------------------------------------------
  k.push_back(float_key("gas.density_kgm3", DRUMCAL_MEMBER(gas.density_kgm3), "kg m-3", positive,
                        "gas density rho_g (air: 1.2)"));
  k.push_back(float_key("gas.viscosity_pas", DRUMCAL_MEMBER(gas.viscosity_pas), "Pa s", positive,
                        "gas dynamic viscosity mu_g (air: 1.8e-5)"));
  // --- models -------------------------------------------------------------------------------
  k.push_back(enum_key("models.drag.model", DRUMCAL_MEMBER(models.drag.model), drag_models(),
                       "gas-solid drag K_sg: gidaspow = Ergun for alpha_g <= 0.8, Wen-Yu above "
                       "(Eqs. 4-5)"));
  k.push_back(enum_key("models.radial_distribution.model",
                       DRUMCAL_MEMBER(models.radial_distribution.model), radial_distributions(),
                       "radial distribution g0: ogawa = Eq. 18, regularised near alpha_max (the only "
                       "model; kept so that resolved scenes load)"));
  k.push_back(enum_key("models.granular_temperature.model",
                       DRUMCAL_MEMBER(models.granular_temperature.model),
                       granular_temperature_forms(),
                       "granular temperature: transport = Eq. 13; algebraic = local balance of "
                       "production and dissipation"));
  k.push_back(enum_key("models.friction.model", DRUMCAL_MEMBER(models.friction.model),
                       frictional_viscosities(),
                       "frictional viscosity: none, schaeffer (Eq. 19), johnson_jackson "
                       "(Eqs. 23-24), proposed (Eq. 25), mu_i (mu(I) rheology, Jop et al. 2006)"));
  k.push_back(float_key("models.friction.k_lo", DRUMCAL_MEMBER(models.friction.k_lo), "s",
                        nonnegative,
                        "proposed model k for alpha_s < alpha_split, Eq. 25 (study: 0.35/0.40/0.50 "
                        "s at 20/42/65 rpm)"));
  k.push_back(float_key("models.friction.k_hi", DRUMCAL_MEMBER(models.friction.k_hi), "s",
                        nonnegative,
                        "proposed model k for alpha_s >= alpha_split, Eq. 25 (study: 0.2 s)"));
  k.push_back(float_key("models.friction.alpha_split", DRUMCAL_MEMBER(models.friction.alpha_split),
                        "-", open01,
                        "proposed model branch boundary; must be < alpha_max (study: 0.6)"));
  k.push_back(float_key("models.friction.blend_width", DRUMCAL_MEMBER(models.friction.blend_width),
                        "-", closed01,
                        "proposed model: 0 = sharp step at alpha_split; > 0 = tanh blend of this "
                        "half-width"));
  k.push_back(float_key("models.friction.internal_friction_angle_deg",
                        DRUMCAL_MEMBER(models.friction.internal_friction_angle_rad), "deg",
                        angle_deg, "angle of internal friction beta of Eqs. 19, 24", kDeg));
  k.push_back(float_key("models.friction.alpha_min", DRUMCAL_MEMBER(models.friction.alpha_min),
                        "-", open01,
                        "frictional onset alpha_s,min of Eq. 23 and of Schaeffer; must be < "
                        "alpha_max (study: 0.5)"));
  k.push_back(float_key("models.friction.jj_fr_pa", DRUMCAL_MEMBER(models.friction.jj_fr_pa), "Pa",
                        nonnegative, "Johnson-Jackson material constant Fr of Eq. 23"));
  k.push_back(float_key("models.friction.jj_n", DRUMCAL_MEMBER(models.friction.jj_n), "-",
                        nonnegative, "Johnson-Jackson exponent n of Eq. 23"));
  k.push_back(float_key("models.friction.jj_p", DRUMCAL_MEMBER(models.friction.jj_p), "-",
                        nonnegative, "Johnson-Jackson exponent p of Eq. 23"));
  k.push_back(float_key("models.friction.mu_s", DRUMCAL_MEMBER(models.friction.mu_s), "-", positive,
                        "mu_i: static friction coefficient mu_s = mu(I -> 0); must be < mu_2 (glass "
                        "beads, Jop et al. 2005: tan 20.9 deg = 0.38)"));
  k.push_back(float_key("models.friction.mu_2", DRUMCAL_MEMBER(models.friction.mu_2), "-", positive,
                        "mu_i: limiting friction coefficient mu_2 = mu(I -> inf) (glass beads, Jop "
                        "et al. 2005: tan 32.76 deg = 0.64)"));
  k.push_back(float_key("models.friction.I_0", DRUMCAL_MEMBER(models.friction.I_0), "-", positive,
                        "mu_i: inertial number I_0 of mu(I) = mu_s + (mu_2 - mu_s)/(1 + I_0/I) (glass "
                        "beads, Jop et al. 2005: 0.279)"));
  // --- wall ---------------------------------------------------------------------------------
  k.push_back(enum_key("wall.solids", DRUMCAL_MEMBER(wall.solids), wall_models(),
                       "solids wall condition: no_slip, free_slip, johnson_jackson (Eq. 26)"));
  k.push_back(bool_key("wall.collisional", DRUMCAL_MEMBER(wall.collisional),
                       "johnson_jackson wall: collisional (specularity) part of Eq. 26 on/off"));
  k.push_back(float_key("wall.specularity", DRUMCAL_MEMBER(wall.specularity), "-", closed01,
                        "specularity coefficient phi of Eq. 26 (study: 0.015 to 0.9)"));
  k.push_back(bool_key("wall.frictional", DRUMCAL_MEMBER(wall.frictional),
                       "johnson_jackson wall: frictional (Coulomb) part of Eq. 26 on/off"));
  k.push_back(float_key("wall.friction_angle_deg", DRUMCAL_MEMBER(wall.friction_angle_rad), "deg",
                        angle_deg, "particle-wall friction angle delta of Eq. 26 (study: 30 to 45)",
                        kDeg));
  k.push_back(float_key("wall.restitution", DRUMCAL_MEMBER(wall.restitution), "-", closed01,
                        "particle-wall restitution e_w of the granular-energy wall flux"));
  k.push_back(enum_key("wall.theta_flux", DRUMCAL_MEMBER(wall.theta_flux),
                       wall_theta_fluxes(),
                       "granular-energy wall flux: johnson_jackson or zero"));
  k.push_back(enum_key("wall.gas", DRUMCAL_MEMBER(wall.gas), gas_walls(),
                       "gas wall condition (the only one; kept so that resolved scenes load)"));
  // --- operation ----------------------------------------------------------------------------
  k.push_back(float_key("operation.rpm", DRUMCAL_MEMBER(operation.rpm), "rpm",
                        Range{-200.0, false, 200.0, false},
                        "drum speed; positive = counter-clockwise seen from the front, the bed "
                        "climbs the wall at x > 0 (study: 20, 42, 65)"));
  // --- numerics -----------------------------------------------------------------------------
  k.push_back(enum_key("numerics.mode", DRUMCAL_MEMBER(numerics.mode), run_modes(),
                       "transient (time-averaged run) or steady (direct steady solve)"));
  k.push_back(enum_key("numerics.step", DRUMCAL_MEMBER(numerics.step), step_kinds(),
                       "steady mode: segregated (Picard step, KINSOL on its map) or coupled (Newton on "
                       "the solids-phase residual, no gas phase; needs the algebraic Theta; falls back "
                       "to segregated where it fails)"));
  k.push_back(int_key("numerics.coupled_jacobian_reuse", DRUMCAL_MEMBER(numerics.coupled_jacobian_reuse),
                      Range{1.0, false, 1000.0, false},
                      "coupled step: linear solves one Jacobian and its factorisation may serve across "
                      "Newton iterations and steps (modified Newton; 1 = a fresh Jacobian every iteration); "
                      "refreshed early when a step cuts the residual by less than half"));
  k.push_back(enum_key("numerics.initial_bed", DRUMCAL_MEMBER(numerics.initial_bed),
                       initial_beds(),
                       "initial flat bed: uniform at particles.alpha_init (the study) or in "
                       "equilibrium with its weight, p_s(alpha, Theta_min) = lithostatic load "
                       "(same solids mass)"));
  k.push_back(float_key("numerics.cell_size_m", DRUMCAL_MEMBER(numerics.cell_size_m), "m",
                        positive,
                        "radial cell size, also the wall arc length; must be <= drum radius / 2 "
                        "(study: 5e-3)"));
  k.push_back(float_key("numerics.dt_s", DRUMCAL_MEMBER(numerics.dt_s), "s", positive,
                        "(initial) time step (study: 1e-3)"));
  k.push_back(bool_key("numerics.adaptive_dt", DRUMCAL_MEMBER(numerics.adaptive_dt),
                       "adapt the time step to numerics.cfl, up to numerics.dt_max_s"));
  k.push_back(float_key("numerics.cfl", DRUMCAL_MEMBER(numerics.cfl), "-",
                        Range{0.0, true, 100.0, false}, "Courant number bound of the adaptive step"));
  k.push_back(float_key("numerics.dt_max_s", DRUMCAL_MEMBER(numerics.dt_max_s), "s", positive,
                        "largest adaptive time step"));
  k.push_back(float_key("numerics.revolutions", DRUMCAL_MEMBER(numerics.revolutions), "-",
                        positive,
                        "simulated revolutions, used when end_time_s = 0 (study: 6)"));
  k.push_back(float_key("numerics.end_time_s", DRUMCAL_MEMBER(numerics.end_time_s), "s",
                        nonnegative, "simulated time; > 0 overrides numerics.revolutions"));
  k.push_back(float_key("numerics.average_revolutions",
                        DRUMCAL_MEMBER(numerics.average_revolutions), "-", positive,
                        "time-average window: the last N revolutions; must be <= the simulated "
                        "revolutions"));
  k.push_back(float_key("numerics.nonlinear_tol", DRUMCAL_MEMBER(numerics.nonlinear_tol), "-",
                        open01, "relative residual tolerance of each step's nonlinear solve"));
  k.push_back(int_key("numerics.max_nonlinear_iterations",
                      DRUMCAL_MEMBER(numerics.max_nonlinear_iterations),
                      Range{1.0, false, 1e6, false}, "nonlinear iterations per step"));
  k.push_back(bool_key("numerics.auto_steady", DRUMCAL_MEMBER(numerics.auto_steady),
                       "stop a transient run once two consecutive averaging windows agree "
                       "(numerics.steady_*); numerics.revolutions is then the upper limit"));
  k.push_back(float_key("numerics.steady_window_revolutions",
                        DRUMCAL_MEMBER(numerics.steady_window_revolutions), "-", positive,
                        "auto_steady: window length in revolutions"));
  k.push_back(float_key("numerics.steady_angle_tol_deg", DRUMCAL_MEMBER(numerics.steady_angle_tol_deg),
                        "deg", positive, "auto_steady: angle of repose change between windows"));
  k.push_back(float_key("numerics.steady_profile_tol", DRUMCAL_MEMBER(numerics.steady_profile_tol), "-",
                        positive, "auto_steady: profile RMS change between windows / peak |u_t|"));
  k.push_back(float_key("numerics.relaxation", DRUMCAL_MEMBER(numerics.relaxation), "-",
                        Range{0.0, true, 1.0, false},
                        "under-relaxation of the outer iterations after the first (1 = none)"));
  k.push_back(float_key("numerics.steady_tol", DRUMCAL_MEMBER(numerics.steady_tol), "-", open01,
                        "steady mode: tolerance on the largest scaled change G(x) - x of one "
                        "pseudo-time step (alpha_s / alpha_max, u / (omega R), p / (rho_s g D))"));
  k.push_back(int_key("numerics.max_steady_iterations",
                      DRUMCAL_MEMBER(numerics.max_steady_iterations),
                      Range{1.0, false, 1e9, false}, "steady mode: map evaluations (KINSOL iterations) "
                      "before the run falls back to transient averaging"));
  k.push_back(enum_key("numerics.steady_method", DRUMCAL_MEMBER(numerics.steady_method),
                       steady_methods(),
                       "steady mode: KINSOL Anderson-accelerated fixed point on the pseudo-time map, "
                       "or KINSOL Newton-GMRES on x - G(x)"));
  k.push_back(int_key("numerics.steady_anderson_depth", DRUMCAL_MEMBER(numerics.steady_anderson_depth),
                      Range{0.0, false, 100.0, false}, "steady mode: Anderson memory (0 = plain fixed point)"));
  k.push_back(float_key("numerics.steady_anderson_damping", DRUMCAL_MEMBER(numerics.steady_anderson_damping),
                        "-", Range{0.0, true, 1.0, false}, "steady mode: Anderson damping beta"));
  k.push_back(float_key("numerics.steady_pseudo_dt_s", DRUMCAL_MEMBER(numerics.steady_pseudo_dt_s), "s",
                        Range{0.0, false, 1.0, false}, "steady mode: pseudo-time step of the map (0 = numerics.dt_s)"));
  k.push_back(float_key("numerics.stress_stabilisation", DRUMCAL_MEMBER(numerics.stress_stabilisation), "-",
                        Range{0.0, false, 100.0, false},
                        "beta of the implicit stabilisation of the lagged solids stress parts (both-sides "
                        "diffusion, nearly cancels at a steady state; 0 = none)"));
  k.push_back(enum_key("numerics.convection_scheme", DRUMCAL_MEMBER(numerics.convection_scheme),
                       convection_schemes(),
                       "momentum convection: first-order upwind, or second-order linear upwind (the "
                       "study's 'second order upwind'; limited gradient, deferred correction)"));
  k.push_back(bool_key("numerics.lu_refactorisation", DRUMCAL_MEMBER(numerics.lu_refactorisation),
                       "reuse the pivot order of an earlier sparse LU of the momentum and solids-continuity "
                       "systems (residual-checked; false = a pivot search every time, the benchmark baseline)"));
  k.push_back(bool_key("numerics.wall_slip_extrapolation", DRUMCAL_MEMBER(numerics.wall_slip_extrapolation),
                       "Johnson-Jackson wall slip at the wall face (cell value extrapolated with its "
                       "limited gradient) instead of at the wall cell's centre"));
  k.push_back(float_key("numerics.steady_stress_stabilisation",
                        DRUMCAL_MEMBER(numerics.steady_stress_stabilisation), "-", Range{0.0, false, 100.0, false},
                        "steady mode: numerics.stress_stabilisation used in the pseudo-time map (moves the "
                        "steady state by ~5e-5 omega R on a full packed drum)"));
  k.push_back(float_key("numerics.warm_start_dt_fraction", DRUMCAL_MEMBER(numerics.warm_start_dt_fraction), "-",
                        Range{0.0, true, 1.0, false},
                        "a warm-started transient run begins at this fraction of numerics.dt_s and doubles "
                        "it every 5 accepted steps up to dt_s (1 = no ramp)"));
  k.push_back(float_key("numerics.steady_spinup_revolutions",
                        DRUMCAL_MEMBER(numerics.steady_spinup_revolutions), "-", Range{0.0, false, 100.0, false},
                        "steady mode, cold start: plain pseudo-time steps (revolutions) before the "
                        "acceleration starts"));
  k.push_back(float_key("numerics.regularisation.g0_alpha_ratio",
                        DRUMCAL_MEMBER(numerics.regularisation.g0_alpha_ratio), "-", open01,
                        "g0 (Eq. 18) and the Eq. 23 denominator continued linearly above "
                        "ratio * alpha_max; -> 1 recovers Eq. 18"));
  k.push_back(float_key("numerics.regularisation.i2d_floor_s2",
                        DRUMCAL_MEMBER(numerics.regularisation.i2d_floor_s2), "s-2", positive,
                        "floor on I2D in Eqs. 19 and 24; mu_i: smooth shear rate 2 sqrt(I2D + floor)"));
  k.push_back(float_key("numerics.regularisation.mu_fr_max_pas",
                        DRUMCAL_MEMBER(numerics.regularisation.mu_fr_max_pas), "Pa s", positive,
                        "cap on the frictional viscosity (every model)"));
  k.push_back(float_key("numerics.regularisation.theta_min_m2s2",
                        DRUMCAL_MEMBER(numerics.regularisation.theta_min_m2s2), "m2 s-2",
                        positive, "floor on the granular temperature Theta_s"));
  k.push_back(float_key("numerics.regularisation.slip_smoothing_ms",
                        DRUMCAL_MEMBER(numerics.regularisation.slip_smoothing_ms), "m s-1",
                        positive,
                        "Coulomb slip smoothing u_eps of Eq. 26: U/sqrt(U^2+u_eps^2); -> 0 "
                        "recovers U/|U|"));
  k.push_back(float_key("numerics.regularisation.alpha_momentum_floor",
                        DRUMCAL_MEMBER(numerics.regularisation.alpha_momentum_floor), "-", open01,
                        "alpha_s used in solids inertia and divisions where alpha_s is below it"));
  k.push_back(bool_key("numerics.regularisation.massless_solids_follow_neighbours",
                       DRUMCAL_MEMBER(numerics.regularisation.massless_solids_follow_neighbours),
                       "solids below alpha_momentum_floor take their massive neighbours' mean "
                       "velocity (else the gas's), as MFiX's dilute cells; false: their own "
                       "balance (free fall with a stale velocity)"));
  k.push_back(float_key("numerics.regularisation.theta_dilute_alpha",
                        DRUMCAL_MEMBER(numerics.regularisation.theta_dilute_alpha), "-", open01,
                        "algebraic Theta: below this alpha_s (the freeboard) Theta = Theta_min; "
                        "-> 0 computes the local balance everywhere"));
  k.push_back(float_key("numerics.regularisation.theta_dilute_blend",
                        DRUMCAL_MEMBER(numerics.regularisation.theta_dilute_blend), "-",
                        Range{0.0, false, 100.0, false},
                        "algebraic Theta: smooth (geometric, smoothstep) transition from Theta_min at "
                        "theta_dilute_alpha to the local balance at theta_dilute_alpha (1 + blend); 0 = sharp cut"));
  k.push_back(float_key("numerics.regularisation.theta_max_m2s2",
                        DRUMCAL_MEMBER(numerics.regularisation.theta_max_m2s2), "m2 s-2", positive,
                        "cap on the algebraic Theta (0.1 = fluctuations of 0.3 m/s, the wall "
                        "speed at 65 rpm); -> inf removes it"));
  k.push_back(float_key("numerics.regularisation.coupled_alpha_floor_width",
                        DRUMCAL_MEMBER(numerics.regularisation.coupled_alpha_floor_width), "-", nonnegative,
                        "coupled step: width eps of the smooth floor alpha_+ = (x + sqrt(x^2 + eps^2))/2 "
                        "of alpha_s in the closures; 0 = max(x, 0)"));
  k.push_back(float_key("numerics.regularisation.coupled_dilute_alpha",
                        DRUMCAL_MEMBER(numerics.regularisation.coupled_dilute_alpha), "-", open01,
                        "coupled step: alpha_d of the dilute-cell weight w = (1 + tanh((alpha - "
                        "alpha_d)/delta))/2; momentum rows = w (balance) + (1 - w) (dilute-cell condition)"));
  k.push_back(float_key("numerics.regularisation.coupled_dilute_width",
                        DRUMCAL_MEMBER(numerics.regularisation.coupled_dilute_width), "-", nonnegative,
                        "coupled step: width delta of the dilute-cell weight; 0 = the step at alpha_d"));
  k.push_back(float_key("numerics.regularisation.coupled_settling_ms",
                        DRUMCAL_MEMBER(numerics.regularisation.coupled_settling_ms), "m s-1", nonnegative,
                        "coupled step: settling speed v_t added (along g) to the neighbours' mean "
                        "velocity that dilute cells take; 0 = the mean alone"));
  k.push_back(float_key("numerics.regularisation.coupled_upwind_width_ms",
                        DRUMCAL_MEMBER(numerics.regularisation.coupled_upwind_width_ms), "m s-1", nonnegative,
                        "coupled step: width u_w of the smooth upwind sign U/sqrt(U^2 + u_w^2) of alpha_s "
                        "in the continuity flux; 0 = first-order upwind, -> inf central"));
  k.push_back(float_key("numerics.regularisation.coupled_cap_width",
                        DRUMCAL_MEMBER(numerics.regularisation.coupled_cap_width), "-", Range{0.0, false, 1.0, true},
                        "coupled step: width w of the smooth caps and floors (frictional viscosity cap, algebraic "
                        "Theta floor and cap), p-norms with n = 1/w: (x^-n + c^-n)^(-1/n); 0 = sharp min/max"));
  k.push_back(float_key("numerics.regularisation.coupled_rhie_chow",
                        DRUMCAL_MEMBER(numerics.regularisation.coupled_rhie_chow), "-", nonnegative,
                        "coupled step: factor c of the solids-pressure momentum-interpolation flux "
                        "-c D_f L [(p_N - p_P)/d - mean(grad p_s).e], D_f = A / a_P; 0 = off"));
  k.push_back(float_key("numerics.regularisation.plastic_pressure_pa",
                        DRUMCAL_MEMBER(numerics.regularisation.plastic_pressure_pa), "Pa",
                        nonnegative,
                        "plastic packing pressure P_pl (x/(1-x))^n, x = (alpha-alpha_pl)/(alpha_max-"
                        "alpha_pl), added to p_s above alpha_pl; diverges at alpha_max and carries the "
                        "bed's weight when Theta -> Theta_min; 0 = off, pure KTGF"));
  k.push_back(float_key("numerics.regularisation.plastic_onset",
                        DRUMCAL_MEMBER(numerics.regularisation.plastic_onset), "-", open01,
                        "alpha_pl, onset of the plastic packing pressure; must be < alpha_max"));
  k.push_back(float_key("numerics.regularisation.plastic_exponent",
                        DRUMCAL_MEMBER(numerics.regularisation.plastic_exponent), "-",
                        Range{1.0, false, 100.0, false}, "exponent n of the plastic packing pressure"));
  k.push_back(bool_key("numerics.regularisation.mu_i_barker_gray",
                       DRUMCAL_MEMBER(numerics.regularisation.mu_i_barker_gray),
                       "mu_i: Barker-Gray (2017) partial regularisation, mu = sqrt(alpha/ln(A/I)) below "
                       "the I_1^N where Jop's curve turns ill posed; false = Jop's curve at every I"));
  k.push_back(float_key("numerics.regularisation.mu_i_barker_gray_alpha",
                        DRUMCAL_MEMBER(numerics.regularisation.mu_i_barker_gray_alpha), "-",
                        Range{0.0, true, 2.0, true},
                        "alpha of the Barker-Gray low-I branch (theirs: 1.9; < 2 keeps it well posed)"));
  // --- diagnostics --------------------------------------------------------------------------
  k.push_back(float_key("diagnostics.iso_level", DRUMCAL_MEMBER(diagnostics.iso_level), "-",
                        open01, "bed surface: iso-line of alpha_s (study: 0.3)"));
  k.push_back(float_key("diagnostics.fit_fraction", DRUMCAL_MEMBER(diagnostics.fit_fraction), "-",
                        Range{0.0, true, 1.0, false},
                        "central part of the surface chord fitted for the angle of repose"));
  k.push_back(float_key("diagnostics.profile_angle_deg",
                        DRUMCAL_MEMBER(diagnostics.profile_angle_rad), "deg", angle_deg,
                        "velocity-profile line, from the downward vertical toward the rising "
                        "wall (study: 30)",
                        kDeg));
  k.push_back(int_key("diagnostics.profile_points", DRUMCAL_MEMBER(diagnostics.profile_points),
                      Range{2.0, false, 10000.0, false},
                      "points of the velocity profile from r = 0 to R"));
  // --- outputs ------------------------------------------------------------------------------
  k.push_back(bool_key("outputs.vtk", DRUMCAL_MEMBER(outputs.vtk), "write VTK fields"));
  k.push_back(bool_key("outputs.png", DRUMCAL_MEMBER(outputs.png),
                       "write PNG plots (skipped with a warning without gnuplot)"));
  k.push_back(bool_key("outputs.csv", DRUMCAL_MEMBER(outputs.csv), "write CSV data"));
  return k;
}

#undef DRUMCAL_MEMBER

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

/// A TOML basic string: the quotation mark, the backslash and every control character other than
/// tab (U+0000-U+001F, U+007F, which TOML 1.0 does not allow raw in a basic string) escaped. Bytes
/// of 0x80 and above (UTF-8) pass unchanged. Written by hand because this file stays free of the
/// TOML library (scene_toml.cpp holds it).
std::string toml_quote(const std::string& s) {
  std::string out = "\"";
  for (char ch : s) {
    const unsigned char c = static_cast<unsigned char>(ch);
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      default:
        if (c < 0x20 || c == 0x7f) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04X", c);
          out += buf;
        } else {
          out += ch;
        }
    }
  }
  return out + "\"";
}

}  // namespace

const char* KeyValue::kind_name() const {
  switch (kind) {
    case Kind::kFloat: return "float";
    case Kind::kInt: return "integer";
    case Kind::kBool: return "boolean";
    case Kind::kString: return "string";
  }
  return "?";
}

std::string KeyValue::text() const {
  switch (kind) {
    case Kind::kFloat: return format_double(f);
    case Kind::kInt: return std::to_string(i);
    case Kind::kBool: return b ? "true" : "false";
    case Kind::kString: return toml_quote(s);
  }
  return "?";
}

std::string format_double(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  int prec = 1;
  for (; prec <= 17; ++prec) {
    std::snprintf(buf, sizeof buf, "%.*g", prec, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  std::string s = buf;
  const double a = std::fabs(v);
  if (s.find('e') != std::string::npos && a >= 1.0 && a < 1e16) {
    // %g chose an exponent for a plain number such as 2500: print it in fixed notation.
    std::snprintf(buf, sizeof buf, "%.0f", v);
    if (std::strtod(buf, nullptr) == v) s = buf;
  }
  const auto e = s.find('e');
  if (e != std::string::npos) {  // "1e-06" -> "1e-6", "1e+20" -> "1e20"
    std::string mant = s.substr(0, e), ex = s.substr(e + 1);
    std::string sign;
    if (!ex.empty() && (ex[0] == '+' || ex[0] == '-')) {
      if (ex[0] == '-') sign = "-";
      ex = ex.substr(1);
    }
    while (ex.size() > 1 && ex[0] == '0') ex = ex.substr(1);
    s = mant + "e" + sign + ex;
  }
  if (s.find_first_of(".en") == std::string::npos) s += ".0";
  return s;
}

const char* KeyInfo::type_name() const {
  switch (type) {
    case KeyType::kFloat: return "float";
    case KeyType::kInt: return "int";
    case KeyType::kBool: return "bool";
    case KeyType::kString: return "string";
    case KeyType::kEnum: return "enum";
  }
  return "?";
}

bool KeyInfo::in_range(double v) const {
  if (std::isnan(v)) return false;
  const bool lo_ok = lo_open ? v > lo : v >= lo;
  const bool hi_ok = hi_open ? v < hi : v <= hi;
  return lo_ok && hi_ok;
}

std::string KeyInfo::range_text() const {
  switch (type) {
    case KeyType::kBool: return "true or false";
    case KeyType::kString: return "any string";
    case KeyType::kEnum: return "one of: " + join(choices);
    default: break;
  }
  auto num = [&](double v) {
    if (std::isinf(v)) return std::string(v > 0 ? "inf" : "-inf");
    std::string t = format_double(v);
    if (t.size() > 2 && t.compare(t.size() - 2, 2, ".0") == 0) t.resize(t.size() - 2);
    return t;
  };
  std::string s = (lo_open || std::isinf(lo)) ? "(" : "[";
  s += num(lo) + ", " + num(hi);
  s += (hi_open || std::isinf(hi)) ? ")" : "]";
  if (!unit.empty() && unit != "-") s += " " + unit;
  return s;
}

std::string KeyInfo::default_text() const {
  static const Scene defaults{};
  return key_value_text(defaults, *this);
}

const std::vector<KeyInfo>& scene_keys() {
  static const std::vector<KeyInfo> keys = build_keys();  // thread-safe static init
  return keys;
}

const KeyInfo* find_key(const std::string& path) {
  static const std::unordered_map<std::string, const KeyInfo*> index = [] {
    std::unordered_map<std::string, const KeyInfo*> m;
    for (const auto& k : scene_keys()) m.emplace(k.path, &k);
    return m;
  }();
  const auto it = index.find(path);
  return it == index.end() ? nullptr : it->second;
}

size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t sub = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

namespace {

/// The nearest key and whether it is near enough to suggest: a matching suffix, a truncated key
/// or the right leaf under a wrong table always are; otherwise the edit distance must be at most
/// max(2, a quarter of the key's length), so that an unrelated word gets no suggestion.
std::pair<std::string, bool> nearest_key_and_closeness(const std::string& path) {
  // A key this long is no typo of a scene key (the longest is under 70 characters), and the
  // edit distances below cost O(length) each: no suggestion.
  constexpr size_t kLongestHintedKey = 256;
  if (path.size() > kLongestHintedKey) return {std::string(), false};
  std::string best;
  bool best_near = false;
  size_t best_d = std::numeric_limits<size_t>::max();
  const size_t plain_limit = std::max<size_t>(2, path.size() / 4);
  for (const auto& k : scene_keys()) {
    size_t d = edit_distance(path, k.path);
    bool near = d <= plain_limit;
    // A missing table prefix ("friction.k_lo" for "models.friction.k_lo") counts as close.
    if (k.path.size() > path.size() &&
        k.path.compare(k.path.size() - path.size(), path.size(), path) == 0 &&
        k.path[k.path.size() - path.size() - 1] == '.') {
      d = 1;
      near = true;
    }
    // A truncated key ("drum.fill" for "drum.fill_fraction").
    if (k.path.size() > path.size() && k.path.compare(0, path.size(), path) == 0 && path.size() >= 3) {
      d = std::min<size_t>(d, 2);
      near = true;
    }
    // The right leaf under a wrong table ("drum.rpm" for "operation.rpm").
    const auto leaf_of = [](const std::string& p) { return p.substr(p.rfind('.') + 1); };
    if (path.find('.') != std::string::npos && leaf_of(path) == leaf_of(k.path)) {
      d = std::min(d, edit_distance(path, k.path) / 2 + 1);
      near = true;
    }
    // A bare leaf ("specularity" for "wall.specularity").
    if (path.find('.') == std::string::npos) {
      const size_t dl = edit_distance(path, leaf_of(k.path)) + 1;
      if (dl < d) {
        d = dl;
        near = dl <= plain_limit;
      }
    }
    if (d < best_d) {
      best_d = d;
      best = k.path;
      best_near = near;
    }
  }
  return {best, best_near};
}

}  // namespace

std::string nearest_key(const std::string& path) { return nearest_key_and_closeness(path).first; }

std::string key_hint(const std::string& path) {
  const auto [best, near] = nearest_key_and_closeness(path);
  if (!near) return "'drumcal keys' lists all";
  return "did you mean '" + best + "'? 'drumcal keys' lists all";
}

void assign_key(Scene& scene, const KeyInfo& key, const KeyValue& v, const std::string& where) {
  const std::string loc = input_location(where, 0, key.path) + ": ";
  auto type_error = [&](const char* expected) {
    throw InputError(loc + "expected " + expected + ", got " + v.kind_name() + " " + v.text() +
                     " (allowed: " + key.range_text() + ")");
  };
  switch (key.type) {
    case KeyType::kFloat: {
      double x;
      if (v.kind == KeyValue::Kind::kFloat)
        x = v.f;
      else if (v.kind == KeyValue::Kind::kInt)
        x = static_cast<double>(v.i);
      else
        type_error("a number");
      if (!std::isfinite(x) || !key.in_range(x))
        throw InputError(loc + "value " + format_double(x) + " is outside the allowed range " +
                         key.range_text() + " (" + key.doc + ")");
      *key.f(scene) = x * key.to_si;
      break;
    }
    case KeyType::kInt: {
      long long x = 0;
      if (v.kind == KeyValue::Kind::kInt)
        x = v.i;
      else if (v.kind == KeyValue::Kind::kFloat && std::isfinite(v.f) && std::floor(v.f) == v.f &&
               std::fabs(v.f) < 1e15)
        x = static_cast<long long>(v.f);
      else
        type_error("an integer");
      if (!key.in_range(static_cast<double>(x)))
        throw InputError(loc + "value " + std::to_string(x) + " is outside the allowed range " +
                         key.range_text() + " (" + key.doc + ")");
      *key.i(scene) = static_cast<int>(x);
      break;
    }
    case KeyType::kBool:
      if (v.kind != KeyValue::Kind::kBool) type_error("true or false");
      *key.b(scene) = v.b;
      break;
    case KeyType::kString:
      if (v.kind != KeyValue::Kind::kString) type_error("a string");
      *key.s(scene) = v.s;
      break;
    case KeyType::kEnum: {
      if (v.kind != KeyValue::Kind::kString) type_error("a name (string)");
      // an alias is stored as its canonical name, so resolved scenes and results name the model
      // one way
      std::string name = v.s;
      for (const auto& [alias, canonical] : key.aliases)
        if (name == alias) name = canonical;
      if (std::find(key.choices.begin(), key.choices.end(), name) == key.choices.end())
        throw InputError(loc + "unknown name '" + v.s + "' (allowed: " + join(key.choices) + ")");
      *key.s(scene) = name;
    }
      break;
  }
}

double key_number(const Scene& scene, const KeyInfo& key) {
  Scene& s = const_cast<Scene&>(scene);  // the accessors only take the member's address
  if (key.type == KeyType::kInt) return *key.i(s);
  if (key.type != KeyType::kFloat) throw InputError("key '" + key.path + "' is not numeric");
  double v = *key.f(s) / key.to_si;
  // Undo the rounding of the deg -> rad -> deg round trip (30 deg must come back as 30).
  if (key.to_si != 1.0) {
    const double r = std::round(v * 1e9) / 1e9;
    if (std::fabs(r - v) <= 1e-12 * std::max(1.0, std::fabs(v))) v = r;
  }
  return v;
}

std::string key_value_text(const Scene& scene, const KeyInfo& key) {
  Scene& s = const_cast<Scene&>(scene);  // the accessors only take the member's address
  switch (key.type) {
    case KeyType::kFloat: return format_double(key_number(scene, key));
    case KeyType::kInt: return std::to_string(*key.i(s));
    case KeyType::kBool: return *key.b(s) ? "true" : "false";
    case KeyType::kString:
    case KeyType::kEnum: return toml_quote(*key.s(s));
  }
  return "?";
}

}  // namespace drumcal
