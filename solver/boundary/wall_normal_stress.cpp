#include "boundary/wall_normal_stress.hpp"

namespace drumcal {

NormalStressSource wall_normal_stress_source(const std::string& friction_model) {
  return friction_model == "johnson_jackson" ? NormalStressSource::kFrictionalPressure
                                             : NormalStressSource::kGranularPressure;
}

}  // namespace drumcal
