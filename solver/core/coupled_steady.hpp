#pragma once
/// \file coupled_steady.hpp
/// The steady mode's coupled route (numerics.step = "coupled", docs/coupled-step.md "Wiring"):
/// Newton on the solids-phase residual of solver/coupled/ (alpha_s, u_s per cell, algebraic Theta,
/// no gas phase).
///
/// Warm start (an initial field on the same mesh): steady Newton on the scene's F directly from
/// it. Cold start, or a warm start that fails: the scene's initial bed turning rigidly with the
/// drum, backward-Euler marching to the steady state of the no-slip wall (wall homotopy s = 0),
/// then natural-parameter continuation in s up to the scene's wall (s = 1), steady Newton at each s.
/// A success is a state whose scaled steady residual at s = 1 is at most kCoupledSteadyTol.
#include <memory>

#include "core/flow_field.hpp"
#include "coupled/newton.hpp"
#include "core/simulation.hpp"
#include "scene/scene.hpp"

namespace drumcal {

/// Scaled residual max_i |F_i| / row_scale_i a coupled steady state must reach.
constexpr double kCoupledSteadyTol = 1e-8;

struct CoupledSteadyOutcome {
  CoupledStepReport report;
  /// The state (on success): alpha_s, u_s; u_g and p zero (the gas phase is not in F); p_s,
  /// Theta and mu_s the closures of the state.
  FlowField field;
  double mass_error_rel = 0.0;  ///< (V_s(state) - V_s(start)) / V_s(start)
  /// The last steady solve's Jacobian cache (its factorised J at an iterate near the state), for
  /// the steady sensitivities (coupled_sensitivities); may not hold a usable factorisation.
  std::shared_ptr<coupled::JacobianCache> jacobian;
};

/// progress: progress lines on stderr for the cold route's march (decades of the steady residual
/// down to the handover) and its wall continuation (s from 0 to 1).
CoupledSteadyOutcome solve_coupled_steady(const Scene& scene, const FlowField* initial, bool progress = false);

/// Steady Newton on F(x; s), s the wall homotopy (coupled::DiscretisationOptions::wall_homotopy),
/// from x in place, with the route's settings: tolerance kCoupledSteadyTol, 15 iterations (30
/// with a reused Jacobian); jacobian_max_age: NewtonOptions::jacobian_max_age, 0 = the scene's
/// numerics.coupled_jacobian_reuse. cache: where the solve keeps its Jacobian (null: a local one).
coupled::NewtonReport coupled_steady_newton(const Scene& scene, const DrumMesh& mesh, double volume,
                                            double wall_homotopy, Eigen::VectorXd& x, int jacobian_max_age = 0,
                                            coupled::JacobianCache* cache = nullptr);

/// The coupled unknowns (alpha_s, u_s,x, u_s,y per cell, coupled/residual.hpp) of a field, and
/// back: a FlowField with alpha_s and u_s set from x and every other field zero.
Eigen::VectorXd coupled_state(const FlowField& f);
FlowField solids_field(const Eigen::VectorXd& x);

/// The cold start: the scene's initial bed (numerics.initial_bed) turning rigidly with the drum,
/// as coupled unknowns (alpha_s, u_s per cell) on d's mesh.
Eigen::VectorXd coupled_cold_start(const Scene& scene, const coupled::Discretisation& d);

}  // namespace drumcal
