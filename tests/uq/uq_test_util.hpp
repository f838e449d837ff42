#pragma once
// Shared helpers of the uq tests: analytic Sobol indices computed from their closed forms.
#include <nlohmann/json.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "study.hpp"
#include "study_spec.hpp"

namespace drumcal::uq::testing {

struct Indices {
  std::vector<double> s1, st;
};

/// Ishigami and Homma (1990), x_i ~ U(-pi, pi):
///   V1 = 1/2 (1 + b pi^4 / 5)^2, V2 = a^2 / 8, V13 = b^2 pi^8 (1/18 - 1/50), V3 = 0,
///   V = a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2;  S1 = (V1, V2, 0)/V, ST = (V1+V13, V2, V13)/V.
inline Indices ishigami_indices(double a, double b) {
  const double pi = 3.14159265358979323846;
  const double v1 = 0.5 * std::pow(1 + b * std::pow(pi, 4) / 5, 2);
  const double v2 = a * a / 8;
  const double v13 = b * b * std::pow(pi, 8) * (1.0 / 18 - 1.0 / 50);
  const double v = a * a / 8 + b * std::pow(pi, 4) / 5 + b * b * std::pow(pi, 8) / 18 + 0.5;
  return {{v1 / v, v2 / v, 0.0}, {(v1 + v13) / v, v2 / v, v13 / v}};
}

/// Sobol G (Saltelli and Sobol 1995), x_i ~ U(0, 1): V_i = 1 / (3 (1 + a_i)^2),
/// V = prod (1 + V_i) - 1, S1_i = V_i / V, ST_i = V_i prod_{j != i} (1 + V_j) / V.
inline Indices sobol_g_indices(const std::vector<double>& a) {
  std::vector<double> vi;
  double prod = 1;
  for (double ai : a) {
    vi.push_back(1.0 / (3 * (1 + ai) * (1 + ai)));
    prod *= 1 + vi.back();
  }
  const double v = prod - 1;
  Indices r;
  for (double x : vi) {
    r.s1.push_back(x / v);
    r.st.push_back(x * prod / (1 + x) / v);
  }
  return r;
}

inline nlohmann::json run_text(const std::string& toml, const ForwardModel& model,
                               std::vector<MemberResult>* results = nullptr) {
  StudySpec spec = parse_study(toml, "test.toml", "");
  StudyInputs in = resolve_inputs(spec, model.parameter_keys());
  Study study(spec, in);
  return nlohmann::json::parse(run_study_in_process(study, model, 2, results));
}

}  // namespace drumcal::uq::testing
