#include "boundary/wall_normal_stress.hpp"

namespace drumcal {

double wall_normal_stress(const std::string& friction_model, double p_s, double p_fr) {
  return friction_model == "johnson_jackson" ? p_fr : p_s;
}

}  // namespace drumcal
