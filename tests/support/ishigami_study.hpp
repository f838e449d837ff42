#pragma once
/// \file ishigami_study.hpp
/// The inputs of the Ishigami test studies, as TOML to put between a study's [model] and
/// [method] tables: x1, x2, x3 ~ U(-pi, pi) and the one output (the analytic model's value,
/// reported as the angle of repose; the model ignores the speed).
#include <string>

namespace test_support {

inline const std::string kIshigamiInputs = R"([[parameter]]
key = "x1"
distribution = "uniform"
lo = -3.141592653589793
hi = 3.141592653589793
[[parameter]]
key = "x2"
distribution = "uniform"
lo = -3.141592653589793
hi = 3.141592653589793
[[parameter]]
key = "x3"
distribution = "uniform"
lo = -3.141592653589793
hi = 3.141592653589793
[outputs]
speeds_rpm = [20]
)";

}  // namespace test_support
