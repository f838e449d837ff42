#pragma once
/// \file analytic_models.hpp
/// ANALYTIC TEST MODELS for the fitting engine. They are closed-form functions behind the same
/// ForwardModel interface as the drum solver, used by the tests and demos of `drumcal fit`; they
/// are NOT models of the drum and their outputs are not predictions (CaseResult::mode =
/// "analytic", name() says "analytic test model").
///
///  - "rosenbrock": parameters rosenbrock.x, rosenbrock.y. Outputs carry the two Rosenbrock
///    residuals: angle_of_repose_deg = 10 (y - x^2), one profile sample (r/R = 0.5,
///    u_t = 1 - x). Fitted against targets angle = 0 +- 1, u_t(0.5) = 0 +- 1, the misfit is
///    0.5 [100 (y - x^2)^2 + (1 - x)^2] with its minimum 0 at (1, 1). It gives its outputs'
///    exact derivatives when asked (Case::derivative_keys), for optimizer.derivatives = "exact".
///
///  - "drum_surrogate": a smooth stand-in with the drum's parameter keys
///    models.friction.k_lo [s], models.friction.k_hi [s], wall.specularity (phi) and
///    wall.friction_angle_deg (delta). Its outputs depend on phi and delta only through the wall
///    drive W = c(rpm) phi + tan(delta) with c = (rpm/20)^(-1/2): at one speed the pair is
///    exactly unidentifiable, several speeds separate it (a designed trade-off for the SVD
///    diagnostics; it mimics the study's phi/delta trade-off only qualitatively).
///      D = W / (W + 0.25)
///      angle = 18 + 10 D + 30 sqrt(Fr) (k_lo/0.35)^0.25 (k_hi/0.2)^0.1  [deg],  Fr = w^2 R / g
///      profile for r/R = rho in [0.2, 1] (rho_s = 0.2 the surface):
///        u(rho) = u_p(rho) + (U_s - u_p(rho_s)) exp(-(rho - rho_s)/lambda)
///        u_p = w R rho (1 - 0.15 (1 - D) rho^6)               (passive layer with wall slip)
///        lambda = 0.12 s^0.2 (k_lo/0.35)^0.35 (0.2/k_hi)^0.15,  s = rpm/20
///        U_s = -0.25 s^0.6 (0.35/k_lo)^0.3 (0.5 + D)  [m/s]
///      active layer: R (rho_0 - rho_s) with u(rho_0) = 0.
///    Fixed scene overrides accepted at construction: wall.collisional / wall.frictional
///    ("true"/"false": drop the phi or the tan(delta) term of W, as the study's cases 05 and 07
///    do) and any of the four parameter keys (their default values: 0.35, 0.2, 0.015, 30).
///
///  - "failing_surrogate": drum_surrogate that returns ok = false (reason given) where
///    wall.specularity > 0.5, standing in for a forward solve that diverges in part of the
///    parameter space.
///
///  - "speed_polynomial": outputs as closed functions of the speed, for tests of the adequacy
///    report, of leave-one-speed-out fits and of predictions. Parameters (all optional, fixed
///    values as overrides; defaults 0 except poly.h = 0.01):
///      angle_of_repose_deg = poly.c0 + poly.c1 rpm + poly.c2 rpm^2
///      profile: u_t(r/R) = poly.u0 + poly.u1 r/R at r/R = 0.2, 0.25, ..., 1.0   [m/s]
///      active layer = poly.h [m]
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "forward/forward_model.hpp"

namespace drumcal::inverse {

const std::vector<std::string>& analytic_model_names();

/// Throws std::invalid_argument for an unknown name or a bad override.
std::unique_ptr<ForwardModel> make_analytic_model(
    const std::string& name, const std::vector<std::pair<std::string, std::string>>& overrides = {});

}  // namespace drumcal::inverse
