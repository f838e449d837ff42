#pragma once
/// \file steady_solver.hpp
/// Steady mode (numerics.mode = "steady", issue 4): the steady state of the transient solver's
/// own backward-Euler step, found with SUNDIALS KINSOL.
///
/// The map. One pseudo-time step of the segregated two-fluid step (two_fluid_solver.hpp) takes
/// the state x = (alpha_s, u_s, u_g, p, Theta per cell; the phase fluxes per face) to G(x). A
/// fixed point x = G(x) has zero time derivative in every discrete equation of the step (the
/// step starts its outer iterations from x, which then already satisfies them), so it is a steady
/// solution of the same discrete equations the transient run integrates: same grid, closures and
/// wall conditions. The step is the preconditioner: its implicit stiff terms (drag, stresses,
/// the solids-pressure response) make G contractive where the raw steady residual is not.
///
/// Two KINSOL strategies (numerics.steady_method), kept because they win in different places:
///  - "anderson": KINSOL's fixed-point iteration with Anderson acceleration (memory
///    numerics.steady_anderson_depth) on G. One map evaluation per iteration.
///  - "newton_krylov": KINSOL's inexact Newton on F(x) = x - G(x) with GMRES (SPGMR) and
///    difference-quotient Jacobian-vector products, line search. Each GMRES iteration costs one
///    map evaluation.
///
/// Bounds and mass. Anderson extrapolates; an iterate may leave [0, alpha_max). Before each map
/// evaluation alpha_s is projected into [0, alpha_max (1 - 1e-6)] and the volume the projection
/// changed is returned to (or taken from) the cells with room, proportionally, so the map always
/// starts from a conserving, admissible state (Anderson's affine combinations with weights
/// summing to 1 conserve the solids volume of conserving iterates by themselves).
///
/// Where no steady state exists (an oscillating surface, slumping), the iteration stalls:
/// solve_steady reports it and the caller (run_scene) falls back to transient averaging from the
/// best iterate, saying so in result.json.
#include <string>
#include <vector>

#include "core/two_fluid_solver.hpp"
#include "scene/scene.hpp"

namespace drumcal {

struct SteadyReport {
  bool converged = false;
  std::string method;            ///< "anderson" or "newton_krylov"
  std::string reason;            ///< why it stopped (KINSOL flag, stall, a failed map evaluation)
  long iterations = 0;           ///< KINSOL nonlinear iterations
  long map_evaluations = 0;      ///< pseudo-time steps taken (spin-up included)
  long spinup_steps = 0;         ///< plain steps before the acceleration
  double residual = 0.0;         ///< final max scaled |G(x) - x|
  std::vector<double> residual_history;  ///< per map evaluation, max scaled |G(x) - x|
};

/// Drives the solver's field to the steady state of its pseudo-time map (see above). warm: the
/// field is a previous solution (no spin-up). On return the solver holds the best iterate found
/// (the converged one if converged).
SteadyReport solve_steady(TwoFluidSolver& solver, bool warm, bool progress);

}  // namespace drumcal
