#pragma once
/// \file closure_report.hpp
/// Every closure value of a scene's models at one local state (`drumcal closures`), computed by
/// exactly what the solver evaluates: the regularised g0 (Eq. 18 continued above
/// numerics.regularisation.g0_alpha_ratio * alpha_max), the Theta floor, the registries' models
/// and wall_normal_stress() for N_f.
#include <nlohmann/json.hpp>

#include "scene/scene.hpp"

namespace drumcal {

/// The local state the closures are evaluated at, SI units.
struct ClosureState {
  double alpha = 0.0;      ///< solids volume fraction alpha_s, in [0, 1)
  double theta = 0.0;      ///< granular temperature Theta_s [m2 s-2] (floored at theta_min_m2s2)
  double i2d = 0.0;        ///< second invariant of the strain-rate deviator I2D [s-2]
  double div_u = 0.0;      ///< solids velocity divergence [s-1] (Eq. 15)
  double slip = 0.0;       ///< gas-solid slip |v_s - v_g| [m/s], for the drag K_sg
  double wall_slip = 0.0;  ///< solids tangential velocity relative to the wall U_sw [m/s] (Eq. 26)
};

/// Every closure value of `s`'s models at `st`, with the models and parameters used, as the JSON
/// object `drumcal closures` prints (keys in docs/closures.md).
nlohmann::json closure_report(const Scene& s, const ClosureState& st);

}  // namespace drumcal
