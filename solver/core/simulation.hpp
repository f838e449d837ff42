#pragma once
/// \file simulation.hpp
/// Transient runs of the two-fluid model: time loop with step control, time averaging over the
/// last N revolutions, per-revolution angle of repose, divergence detection, and the measured
/// outputs (diagnostics/bed_diagnostics.hpp) on the time-averaged field.
#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/coupled_sensitivity.hpp"
#include "core/flow_field.hpp"
#include "core/two_fluid_solver.hpp"
#include "diagnostics/bed_diagnostics.hpp"
#include "scene/scene.hpp"

namespace drumcal {

/// How the coupled step (numerics.step = "coupled", core/coupled_steady.hpp) went in a steady run.
struct CoupledStepReport {
  bool attempted = false;
  bool converged = false;
  std::string route;              ///< "warm Newton" or "march + wall continuation"
  std::string reason;             ///< why it failed (empty on success)
  long newton_iterations = 0;     ///< linear solves of the whole route (march steps, continuation, final Newton)
  long jacobian_evaluations = 0;  ///< fresh Jacobians of the route (fewer than the linear solves with numerics.coupled_jacobian_reuse > 1)
  long continuation_steps = 0;    ///< accepted steps of the wall continuation in s
  long march_steps = 0;           ///< accepted backward-Euler steps of the march
  double scaled_residual = NAN;   ///< max_i |F_i| / row_scale_i of the steady residual at the final state (NAN: not reached)
  double jacobian_s = 0.0, factorisation_s = 0.0, wall_time_s = 0.0;
};

struct RunResult {
  bool ok = false;
  std::string reason;             ///< why it failed (time, cell, quantity) or why outputs are missing
  std::string mode = "transient";
  std::string mode_reason;        ///< why the mode is what it is (e.g. steady requested, transient run)
  std::string steady_note;        ///< numerics.auto_steady: when and why the run stopped (or did not)
  BedDiagnostics diagnostics;     ///< on the time-averaged field
  FlowField last;                 ///< field at the end
  FlowField average;              ///< time average over the averaging window
  std::vector<double> angle_history_deg;  ///< angle of repose of each revolution's average
  double mass_error_rel = 0.0;    ///< (V_s(end) - V_s(0)) / V_s(0)
  double wall_time_s = 0.0;
  int cells = 0;
  long steps = 0;                 ///< accepted time steps
  long rejected_steps = 0;        ///< steps retried with a smaller dt
  long picard_iterations = 0;
  double simulated_time_s = 0.0;
  double averaged_time_s = 0.0;
  double alpha_min = 0.0, alpha_max = 0.0, speed_max = 0.0;
  PhaseTimes phase_times;
  long steady_map_evaluations = 0;  ///< steady mode: pseudo-time map evaluations (spin-up included)
  double steady_residual = 0.0;     ///< steady mode: final max scaled |G(x) - x|
  std::string steady_method;        ///< steady mode: numerics.steady_method used
  long steady_spinup_steps = 0;     ///< steady mode: plain steps before the acceleration
  std::vector<double> steady_residual_history;  ///< steady mode: max scaled |G(x) - x| per accelerated map evaluation
  CoupledStepReport coupled;        ///< steady mode with numerics.step = "coupled"
  /// RunOptions::derivative_keys asked and a coupled steady state found: the steady
  /// sensitivities there (core/coupled_sensitivity.hpp); else null (derivatives_missing_reason).
  std::shared_ptr<const CoupledSensitivities> derivatives;
};

struct RunOptions {
  bool progress = false;                   ///< print a progress line on stderr
  const FlowField* initial = nullptr;      ///< warm start (same mesh), else a flat bed at rest
  /// Scene keys (float) whose derivatives of the outputs are wanted: computed at a coupled steady
  /// state (numerics.mode = "steady", numerics.step = "coupled"); other runs have none.
  std::vector<std::string> derivative_keys;
  /// numerics.step = "coupled" in the steady mode: where the coupled step fails, fall back to the
  /// segregated steady mode (true) or fail the run with the coupled step's reason (false).
  bool coupled_fallback = true;
};

/// Why a run asked for derivatives has none usable: empty when r.derivatives is ok.
std::string derivatives_missing_reason(const RunResult& r);

/// End time of a scene's run [s]: numerics.end_time_s, or revolutions * 60/|rpm|
/// (1 s per "revolution" for a drum at rest).
double scene_end_time(const Scene& s);
double scene_period(const Scene& s);

/// Transient run: time loop, averaging, automatic steadiness. A scene in numerics.mode =
/// "steady" is handed to run_steady (so every caller gets the scene's mode).
RunResult run_transient(const Scene& scene, const RunOptions& options = {});

/// Steady mode. numerics.step = "coupled": Newton on the coupled residual (core/coupled_steady.hpp);
/// where that fails, the segregated route below with the failure in mode_reason. Segregated
/// (core/steady_solver.hpp): KINSOL on the step's pseudo-time map; where it does not
/// converge (no steady state, stall) a transient run with automatic steadiness from the best
/// iterate, with mode = "transient" and the reason in mode_reason.
RunResult run_steady(const Scene& scene, const RunOptions& options = {});

/// The solver's initial state: options.initial (warm start; returns true), or the scene's bed.
bool initialise_run(TwoFluidSolver& solver, const Scene& scene, const RunOptions& options);

}  // namespace drumcal
