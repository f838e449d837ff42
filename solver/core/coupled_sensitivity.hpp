#pragma once
/// \file coupled_sensitivity.hpp
/// Derivatives of a coupled steady state and of its measured outputs (the angle of repose, the
/// active layer, each velocity-profile sample) with respect to scene keys
/// (docs/sensitivities.md).
///
///  - State: dx/dp = -J^-1 dF/dp (coupled/sensitivity.hpp), J fresh at the state.
///  - Outputs: the chain rule dg/dp = g'(x) dx/dp. The diagnostics (marching squares on a
///    resampled lattice, an orthogonal line fit, linear roots along the profile line) are
///    piecewise smooth functions of the field with no hand-written derivative, so g'(x) dx/dp is
///    their directional derivative along dx/dp, taken by a central difference of the diagnostic
///    alone (no re-solve) with a state step of kStateStep in the scaled unknowns.
///  - Kinks: where the two one-sided differences disagree by more than kKinkTolerance (relative),
///    the output has a kink at this state (a lattice crossing or a cell entering the fit window,
///    a profile sample at the validity threshold): the output says so and its derivative is a
///    local central difference over kKinkStateStep instead, for that output alone.
#include <Eigen/Dense>
#include <optional>
#include <string>
#include <vector>

#include "core/flow_field.hpp"
#include "scene/scene.hpp"

namespace drumcal {

namespace coupled {
class JacobianCache;
}

/// Scaled state step of the directional differences of the diagnostics (max_i |dx_i| / scale_i).
constexpr double kStateStep = 1e-6;
/// |d+ - d-| > kKinkTolerance * max(|d+|, |d-|) (and above the rounding floor) marks a kink.
constexpr double kKinkTolerance = 1e-2;
/// The scaled state step of the local difference at a kink.
constexpr double kKinkStateStep = 1e-3;

/// One output's values at x - e v, x and x + e v along a state direction v.
struct OutputSamples {
  double minus = 0, centre = 0, plus = 0;
};
/// Smooth at this step: defined on both sides, and the one-sided differences within
/// kKinkTolerance of each other (or a second difference at the rounding floor, 1e-12 (1 + |g|)).
bool output_is_smooth(const OutputSamples& small, double e);
/// The directional derivative from the samples at step e: their central difference where
/// output_is_smooth; else *kink = true, a note with the one-sided values, and the central
/// difference of `big` (the samples at the kink step E) when both its sides are defined, NaN
/// otherwise.
double output_derivative(const OutputSamples& small, double e, const std::optional<OutputSamples>& big, double E,
                         bool* kink, std::string* note);

/// d(output)/d(key) per file unit of each key, one entry per key.
struct OutputDerivative {
  std::string name;
  std::vector<double> d;
  bool kink = false;  ///< at least one key's one-sided differences disagree
  std::string note;   ///< which keys, and by how much
};

struct CoupledSensitivities {
  bool ok = false;
  std::string reason;                   ///< empty when ok
  std::vector<std::string> keys;
  /// Per key: "ok", "one-sided (at the range's end)", or "not in the coupled residual"; a key
  /// that is not in F has no derivative (its entries are NaN, never a silent zero).
  std::vector<std::string> key_status;
  std::vector<double> key_step;         ///< dF/dp difference step, file units
  Eigen::MatrixXd dx_dp;                ///< 3 n x keys: d(alpha_s, u_x, u_y of each cell)/dp
  OutputDerivative angle;               ///< angle_of_repose_deg [deg per unit]
  OutputDerivative active_layer;        ///< active_layer_thickness_m (NaN entries when no layer)
  std::vector<OutputDerivative> profile;  ///< the VALID profile samples, in profile order
  std::vector<double> profile_r_over_R;   ///< their r / R
  int kinks = 0;                         ///< outputs with a kink
  /// How J was had: "fresh Jacobian", or "the solve's Jacobian, N refinement iterations" (the
  /// factorised Jacobian of the last Newton iterate, refined on exact J(x) products), or the
  /// reason a reuse fell back to a fresh one.
  std::string linearisation;
  double wall_time_s = 0, dF_dp_s = 0, jacobian_s = 0, factorisation_s = 0, solve_s = 0, diagnostics_s = 0;
  /// Building the grid's lattice resampling, once per grid and process (0 when it was cached:
  /// every evaluation of a fit but the first).
  double resampler_s = 0;
  double setup_s = 0;  ///< the grid, the discretisation and the state vector
};

/// The derivatives at a steady state of `scene` (numerics.step = "coupled", algebraic Theta)
/// given by its alpha_s and u_s (FlowField of the coupled route). keys: float scene keys.
/// Never throws for a numerical failure (ok = false with the reason); InputError for a bad key.
/// solve_jacobian: the steady solve's Jacobian cache (CoupledSteadyOutcome::jacobian), reused
/// when it holds a steady factorisation (saving the fresh Jacobian: most of the cost); null or
/// unusable: a fresh Jacobian.
CoupledSensitivities coupled_sensitivities(const Scene& scene, const FlowField& steady,
                                           const std::vector<std::string>& keys,
                                           coupled::JacobianCache* solve_jacobian = nullptr);

}  // namespace drumcal
