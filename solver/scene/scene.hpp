#pragma once
/// \file scene.hpp
/// The scene: everything one forward run needs, as plain structs in SI units.
///
/// Units are converted at the door (scene_toml.cpp): degrees become radians and rpm becomes rad/s
/// when the file is read, never later. The TOML key of each member is given in its comment; the
/// full key list with types, defaults and allowed ranges lives in schema.cpp (`drumcal keys`).
///
/// Sign convention (physics notes, section 4): positive rpm is counter-clockwise seen from the
/// front (+z towards the viewer), x horizontal, y up, origin on the drum axis, so the bed climbs
/// the right-hand wall (x > 0).
#include <map>
#include <string>
#include <vector>

namespace drumcal {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kGravity = 9.81;  ///< m s^-2, acting along -y

struct DrumSpec {
  double diameter_m = 0.1;      ///< drum.diameter_m
  double fill_fraction = 0.35;  ///< drum.fill_fraction: bed area / drum cross-section, in (0,1)
  double radius() const { return 0.5 * diameter_m; }
};

struct ParticleSpec {
  double diameter_m = 3e-3;      ///< particles.diameter_m
  double density_kgm3 = 2500.0;  ///< particles.density_kgm3
  double restitution = 0.9;      ///< particles.restitution (e_s, particle-particle)
  double alpha_max = 0.63;       ///< particles.alpha_max: packing limit
  double alpha_init = 0.6;       ///< particles.alpha_init: solids fraction of the initial flat bed
};

struct GasSpec {
  double density_kgm3 = 1.2;    ///< gas.density_kgm3
  double viscosity_pas = 1.8e-5;  ///< gas.viscosity_pas
};

/// models.drag.model: "gidaspow" (Ergun for alpha_g <= 0.8, Wen-Yu above), "wen_yu", "ergun".
struct DragSpec {
  std::string model = "gidaspow";
};

/// models.radial_distribution.model: "ogawa" (Eq. 18).
struct RadialDistributionSpec {
  std::string model = "ogawa";
};

/// models.granular_temperature.model: "transport" (Eq. 13) or "algebraic" (local equilibrium of
/// production and dissipation, Eq. 13 without its transport terms).
struct GranularTemperatureSpec {
  std::string model = "algebraic";
};

/// models.friction: frictional viscosity model and its parameters.
/// model: "none", "schaeffer" (Eq. 19), "johnson_jackson" (Eqs. 23-24), "proposed" (Eq. 25),
/// "mu_i" (Jop, Forterre & Pouliquen 2006).
struct FrictionSpec {
  std::string model = "proposed";
  double k_lo = 0.35;          ///< models.friction.k_lo [s], proposed model, alpha_s < alpha_split
  double k_hi = 0.2;           ///< models.friction.k_hi [s], proposed model, alpha_s >= alpha_split
  double alpha_split = 0.6;    ///< models.friction.alpha_split
  double blend_width = 0.0;    ///< models.friction.blend_width: 0 = sharp step; > 0 = tanh blend
  double internal_friction_angle_rad = 30.0 * kPi / 180.0;  ///< models.friction.internal_friction_angle_deg (beta)
  double alpha_min = 0.5;      ///< models.friction.alpha_min: frictional onset (Eq. 23)
  double jj_fr_pa = 0.05;      ///< models.friction.jj_fr_pa: Fr of Eq. 23 [Pa]
  double jj_n = 2.0;           ///< models.friction.jj_n: n of Eq. 23
  double jj_p = 5.0;           ///< models.friction.jj_p: p of Eq. 23
  /// mu(I) rheology (mu_i), glass beads of Jop, Forterre & Pouliquen (J. Fluid Mech. 541, 2005):
  /// tan(20.9 deg) = 0.382, tan(32.76 deg) = 0.643, I_0 = 0.279 (mu values rounded to 2 digits).
  double mu_s = 0.38;          ///< models.friction.mu_s: static friction coefficient mu(I -> 0)
  double mu_2 = 0.64;          ///< models.friction.mu_2: limiting friction coefficient mu(I -> inf)
  double I_0 = 0.279;          ///< models.friction.I_0: inertial number where mu = (mu_s + mu_2)/2
};

struct ModelsSpec {
  DragSpec drag;
  RadialDistributionSpec radial_distribution;
  GranularTemperatureSpec granular_temperature;
  FrictionSpec friction;
};

/// wall: the drum wall condition.
struct WallSpec {
  std::string solids = "johnson_jackson";  ///< wall.solids: "no_slip", "free_slip", "johnson_jackson"
  bool collisional = true;                 ///< wall.collisional: Eq. 26 first term on/off
  double specularity = 0.015;              ///< wall.specularity (phi) in [0,1]
  bool frictional = true;                  ///< wall.frictional: Eq. 26 second term on/off
  double friction_angle_rad = 30.0 * kPi / 180.0;  ///< wall.friction_angle_deg (delta) in [0,90)
  double restitution = 0.9;                ///< wall.restitution (e_w, particle-wall)
  std::string theta_flux = "johnson_jackson";  ///< wall.theta_flux: "johnson_jackson" or "zero"
  std::string gas = "no_slip";             ///< wall.gas: "no_slip"
};

struct OperationSpec {
  double rpm = 20.0;  ///< operation.rpm; positive = counter-clockwise seen from the front
  double omega() const { return rpm * 2.0 * kPi / 60.0; }  ///< rad/s
};

/// numerics.regularisation: every regularisation is named here and has a test of its limit.
struct RegularisationSpec {
  /// g0 (Eq. 18) is used as printed up to alpha_c = g0_alpha_ratio * alpha_max and continued
  /// linearly (value and slope matched) above it, so it is finite at alpha_max.
  double g0_alpha_ratio = 0.995;
  double i2d_floor_s2 = 1e-6;      ///< floor on I2D in Eqs. 19 and 24 [s^-2]
  double mu_fr_max_pas = 1e4;      ///< cap on the frictional viscosity [Pa s]
  double theta_min_m2s2 = 1e-8;    ///< floor on the granular temperature [m2 s-2]
  double slip_smoothing_ms = 1e-3; ///< Coulomb slip smoothing U/sqrt(U^2+u_eps^2) [m/s]
  double alpha_momentum_floor = 1e-4;  ///< alpha_s used in solids inertia/division where alpha_s below it
  /// Massless solids (alpha_s below alpha_momentum_floor) take the mean solids velocity of their
  /// neighbours with mass, or the gas velocity when they have none, as MFiX does in its dilute
  /// cells (source_u_s.f, EP_s <= DIL_EP_S). false (the default before 2026-12-17): they keep
  /// their own momentum balance, in which they free-fall with a stale velocity (they carry no
  /// flux; 50 m/s after 4 revolutions at 20 rpm) until solids reach them, and a cell whose alpha_s
  /// then crosses the floor fails the speed bound.
  bool massless_solids_follow_neighbours = true;
  /// Plastic packing pressure added to the granular pressure (ktgf::plastic_pressure):
  /// P_pl ((alpha - alpha_pl) / (alpha_max - alpha_pl))^n above alpha_pl; 0 switches it off.
  /// Algebraic Theta: alpha_s below which Theta = Theta_min (freeboard) [-]
  double theta_dilute_alpha = 0.01;
  double theta_dilute_blend = 0.0;  ///< width b of the smooth cut above theta_dilute_alpha, relative (0 = sharp)
  double theta_max_m2s2 = 0.1;  ///< cap on the algebraic Theta [m2 s-2]
  double plastic_pressure_pa = 1e5;
  double plastic_onset = 0.6;     ///< alpha_pl, must be < alpha_max (0.61 left the initial bed at 0.6 unsupported: 5 mm runs failed within 1 s)
  double plastic_exponent = 2.0;  ///< n
  /// mu_i: Barker & Gray (2017) partial regularisation below I_1^N (false: Jop's curve at every I)
  bool mu_i_barker_gray = true;
  double mu_i_barker_gray_alpha = 1.9;  ///< alpha of the low-I branch sqrt(alpha / ln(A_-/I)) (B&G: 1.9)
  // The coupled step's smooth switches (solver/coupled/regularisation.hpp, docs/coupled-step.md);
  // the segregated step does not read them.
  double coupled_alpha_floor_width = 1e-4;  ///< eps of alpha_+ = (x + sqrt(x^2 + eps^2)) / 2 [-]
  double coupled_dilute_alpha = 1e-3;       ///< alpha_d of the dilute-cell weight [-]
  double coupled_dilute_width = 2.5e-4;     ///< delta of w = (1 + tanh((alpha - alpha_d) / delta)) / 2 [-]
  double coupled_settling_ms = 0.0;         ///< v_t of the dilute cells' target velocity [m s-1]
  double coupled_upwind_width_ms = 1e-3;    ///< u_w of the smooth upwind sign U / sqrt(U^2 + u_w^2) [m s-1]
  double coupled_rhie_chow = 0.0;           ///< factor c of the solids-pressure momentum-interpolation flux (0 = off) [-]
  double coupled_cap_width = 0.05;          ///< w of the smooth caps and floors (mu_fr cap, Theta floor and cap): p-norms, n = 1 / w [-]
};

struct NumericsSpec {
  std::string mode = "transient";  ///< numerics.mode: "transient" or "steady"
  std::string step = "segregated";  ///< numerics.step: "segregated" or "coupled" (steady mode)
  /// numerics.coupled_jacobian_reuse: linear solves one coupled Jacobian may serve (modified
  /// Newton, coupled/newton.hpp; 1 = a fresh Jacobian at every Newton iteration; default 10, as KINSOL's msbset)
  int coupled_jacobian_reuse = 10;
  std::string initial_bed = "uniform";  ///< numerics.initial_bed: "uniform" or "lithostatic"
  double cell_size_m = 5e-3;       ///< numerics.cell_size_m: radial cell size, also the wall arc length
  double dt_s = 1e-3;              ///< numerics.dt_s: (initial) time step
  bool adaptive_dt = false;        ///< numerics.adaptive_dt
  double cfl = 0.5;                ///< numerics.cfl: bound for the adaptive step
  double dt_max_s = 1e-2;          ///< numerics.dt_max_s
  double revolutions = 6.0;        ///< numerics.revolutions: simulated revolutions (if end_time_s == 0)
  double end_time_s = 0.0;         ///< numerics.end_time_s: overrides revolutions when > 0
  double average_revolutions = 3.0;  ///< numerics.average_revolutions: time-average window (last N)
  double nonlinear_tol = 1e-6;     ///< numerics.nonlinear_tol: relative residual per step
  int max_nonlinear_iterations = 20;  ///< numerics.max_nonlinear_iterations: outer correctors per step
  /// Automatic steadiness: stop once two consecutive windows of steady_window_revolutions agree
  /// (angle of repose within steady_angle_tol_deg, profile RMS within steady_profile_tol of its
  /// peak); the last window is then the time average.
  bool auto_steady = false;
  double steady_window_revolutions = 0.5;
  double steady_angle_tol_deg = 0.3;
  double steady_profile_tol = 0.1;
  double relaxation = 1.0;  ///< under-relaxation of the outer iterations after the first (1 = none)
  // Steady mode (numerics.mode = "steady", core/steady_solver.hpp): the steady state of the
  // step's own backward-Euler map x -> G(x) found by SUNDIALS KINSOL.
  double steady_tol = 1e-4;        ///< numerics.steady_tol: max scaled change of the map G(x) - x
  int max_steady_iterations = 400; ///< numerics.max_steady_iterations: map evaluations (KINSOL iterations)
  std::string steady_method = "anderson";  ///< numerics.steady_method: "anderson" or "newton_krylov"
  int steady_anderson_depth = 8;   ///< numerics.steady_anderson_depth: Anderson memory m
  double steady_anderson_damping = 1.0;  ///< numerics.steady_anderson_damping: beta (1 = undamped)
  double steady_pseudo_dt_s = 0.0; ///< numerics.steady_pseudo_dt_s: step of the map (0 = numerics.dt_s)
  /// numerics.warm_start_dt_fraction: a warm-started transient run begins at this fraction of dt_s
  /// and doubles it after every 5 accepted steps (the step controller's ramp) up to dt_s. 1 = no
  /// ramp. Why: on case 05 at k_hi 2 s, phi 1, 5 mm, 20 rpm the first step from the last field of
  /// a run that itself took 1e-3 s steps failed down to dt_s / 64 and needed about 4e-6 s.
  double warm_start_dt_fraction = 1.0 / 256.0;
  double steady_spinup_revolutions = 0.1;  ///< numerics.steady_spinup_revolutions: plain steps before acceleration (cold start)
  /// numerics.steady_stress_stabilisation: beta in the steady map (4 lowered the map's per-step
  /// residual floor ~3x at 10 mm; it moves the steady state by ~5e-5 omega R, see predict_momentum)
  double steady_stress_stabilisation = 4.0;
  /// numerics.stress_stabilisation: beta of the stabilisation of the lagged solids stress parts
  /// (TwoFluidSolver::predict_momentum); nearly cancels at a steady state, changes transients.
  double stress_stabilisation = 0.0;
  /// numerics.convection_scheme: momentum convection, "upwind" (first order) or "linear_upwind"
  /// (second-order upwind as in the study's Fluent set-up: face value from the upwind cell's
  /// Barth-Jespersen-limited gradient, as a deferred correction on the upwind matrix)
  std::string convection_scheme = "upwind";
  /// numerics.lu_refactorisation: factorise the momentum and solids-continuity systems with the
  /// pivot order of an earlier factorisation (klu_refactor, checked by the residual of every
  /// solve; linear/klu_refactor_lu.hpp). false: a pivot search at every factorisation (the
  /// benchmark's baseline). Same answers either way; 1.5x less wall time at 5 mm.
  bool lu_refactorisation = true;
  /// numerics.wall_slip_extrapolation: the Johnson-Jackson slip taken at the wall face (the wall
  /// cell's value extrapolated with its limited gradient; the wall ring's velocity gradient with
  /// the extrapolated wall value) instead of at the wall cell's centre (first order: off by
  /// omega h / 2 in rigid rotation)
  bool wall_slip_extrapolation = true;
  RegularisationSpec regularisation;
};

/// diagnostics: definitions of the measured outputs (physics notes, section 4).
struct DiagnosticsSpec {
  double iso_level = 0.3;          ///< diagnostics.iso_level: bed surface iso-line of alpha_s
  double fit_fraction = 0.6;       ///< diagnostics.fit_fraction: central part of the chord fitted
  double profile_angle_rad = 30.0 * kPi / 180.0;  ///< diagnostics.profile_angle_deg from the downward vertical
  int profile_points = 21;         ///< diagnostics.profile_points from r = 0 to R
};

struct OutputSpec {
  bool vtk = true;   ///< outputs.vtk
  bool png = true;   ///< outputs.png
  bool csv = true;   ///< outputs.csv
};

/// One entry of the scene's [speed_dependent] table: `key = [v1, v2, ...]`, one value per speed
/// of SpeedDependentTable::rpm, in the key's file units (degrees for a _deg key).
struct SpeedDependentValue {
  std::string key;              ///< a float scene key, e.g. "wall.specularity"
  std::vector<double> values;   ///< one per listed speed
  std::string origin;           ///< "file:line" of the array
  /// Set when the key was overridden explicitly (--set, apply_override, apply_parameter) after
  /// the file was read: the explicit value then wins and the table no longer touches the key.
  bool overridden = false;
};

/// [speed_dependent]: values that change with operation.rpm (study, Table 2, cases 05 and 07).
/// Kept raw in the Scene so that apply_override("operation.rpm", ...) re-applies it.
struct SpeedDependentTable {
  std::vector<double> rpm;                   ///< speed_dependent.rpm
  std::vector<SpeedDependentValue> values;   ///< every other entry
  std::string origin;                        ///< "file:line" of the rpm array
  /// speed_dependent.interpolate = "linear": a speed between two listed speeds gets the values
  /// interpolated linearly in rpm; a speed outside [min rpm, max rpm] is an error (never
  /// extrapolated). false ("exact", the default): only the listed speeds are accepted.
  bool linear = false;
  bool empty() const { return rpm.empty(); }
};

struct Scene {
  std::string title;       ///< title
  std::string reference;   ///< reference
  std::string description; ///< description: what this scene is (free text)
  std::string source_file; ///< the file the scene was read from (not a key)
  DrumSpec drum;
  ParticleSpec particles;
  GasSpec gas;
  ModelsSpec models;
  WallSpec wall;
  OperationSpec operation;
  NumericsSpec numerics;
  DiagnosticsSpec diagnostics;
  OutputSpec outputs;
  SpeedDependentTable speed_dependent;  ///< [speed_dependent], applied for operation.rpm
  /// Where each explicitly set key came from ("file:line" or an override's source); keys left
  /// at their default are absent. Used by validate_scene to name the line of a cross-field error.
  std::map<std::string, std::string> key_origin;
};

}  // namespace drumcal
