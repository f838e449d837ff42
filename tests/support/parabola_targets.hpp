#pragma once
/// \file parabola_targets.hpp
/// Calibration targets whose fits by the speed_polynomial analytic test model have closed-form
/// answers: angles of repose on the parabola 20 + 0.01 rpm^2 deg (sigma 0.5) at 20, 40 and 60 rpm;
/// with `layer_and_profile`, also an active layer of 10, 12, 14 mm (sigma 2 mm) and the profile
/// u_t = 0.1, 0.2, 0.4 m/s (sigma 0.05) at r/R = 0.3, 0.6, 0.9 at every speed.
#include <string>

namespace test_support {

inline std::string parabola_targets(bool layer_and_profile) {
  struct Speed {
    const char *rpm, *angle_deg, *active_layer_m;
  };
  std::string t = "\n[provenance]\nsource = \"test\"\nhow = \"closed-form values\"\n";
  for (const Speed& s : {Speed{"20", "24.0", "0.010"}, Speed{"40", "36.0", "0.012"}, Speed{"60", "56.0", "0.014"}}) {
    t += std::string("[[speed]]\nrpm = ") + s.rpm + "\nangle_of_repose_deg = " + s.angle_deg +
         "\nangle_sigma_deg = 0.5\n";
    if (layer_and_profile)
      t += std::string("active_layer_m = ") + s.active_layer_m +
           "\nactive_layer_sigma_m = 0.002\nprofile = [[0.3, 0.1, 0.05], [0.6, 0.2, 0.05], [0.9, 0.4, 0.05]]\n";
  }
  return t;
}

}  // namespace test_support
