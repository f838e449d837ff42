#pragma once
/// \file wall_normal_stress.hpp
/// N_f, the normal frictional stress of the Johnson-Jackson wall condition, Eq. (26).
///
/// The study does not say which stress N_f is. Our interpretation (physics notes, section 3):
/// for the johnson_jackson frictional model it is that model's frictional pressure p_fr, Eq. (23);
/// for every other frictional model (proposed, which uses the granular pressure as its frictional
/// pressure, Eq. 25; mu_i, whose mu(I) p_s is built on the same granular pressure; schaeffer, whose
/// Eq. 19 is also built on p_s; none) it is the granular pressure p_s, Eq. (17) plus the plastic
/// packing pressure, in the wall cell. The solver and `drumcal closures` both call this one
/// function, so they cannot disagree.
#include <string>

namespace drumcal {

/// Which stress N_f is, resolved once from the frictional model's name.
enum class NormalStressSource { kGranularPressure, kFrictionalPressure };
/// kFrictionalPressure for friction_model == "johnson_jackson", else kGranularPressure.
NormalStressSource wall_normal_stress_source(const std::string& friction_model);
/// p_fr or p_s [Pa], as `source` says.
inline double wall_normal_stress(NormalStressSource source, double p_s, double p_fr) {
  return source == NormalStressSource::kFrictionalPressure ? p_fr : p_s;
}
/// p_fr when friction_model == "johnson_jackson", else p_s [Pa].
inline double wall_normal_stress(const std::string& friction_model, double p_s, double p_fr) {
  return wall_normal_stress(wall_normal_stress_source(friction_model), p_s, p_fr);
}

}  // namespace drumcal
