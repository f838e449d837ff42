#include "benchmark_models.hpp"

#include <chrono>
#include <cmath>
#include <stdexcept>

namespace drumcal::uq {

AnalyticModel::AnalyticModel(ModelKind kind, std::vector<double> coefficients, double cost_ms,
                             std::vector<FailRegion> fail_regions)
    : kind_(kind), coef_(std::move(coefficients)), cost_ms_(cost_ms), fail_(std::move(fail_regions)) {
  if (kind_ == ModelKind::kIshigami) {
    if (coef_.size() != 2) throw std::invalid_argument("ishigami needs {a, b}");
    k_ = 3;
  } else if (kind_ == ModelKind::kSobolG) {
    if (coef_.empty()) throw std::invalid_argument("sobol_g needs at least one coefficient");
    k_ = static_cast<int>(coef_.size());
  } else {
    throw std::invalid_argument("AnalyticModel: not an analytic model kind");
  }
}

std::vector<std::string> AnalyticModel::parameter_keys() const {
  std::vector<std::string> keys;
  for (int i = 1; i <= k_; ++i) keys.push_back("x" + std::to_string(i));
  return keys;
}

std::string AnalyticModel::name() const {
  return kind_ == ModelKind::kIshigami ? "ishigami" : "sobol_g";
}

double AnalyticModel::value(const std::vector<double>& x) const {
  if (kind_ == ModelKind::kIshigami) {
    const double a = coef_[0], b = coef_[1];
    const double s2 = std::sin(x[1]);
    return std::sin(x[0]) + a * s2 * s2 + b * std::pow(x[2], 4) * std::sin(x[0]);
  }
  double g = 1.0;
  for (int i = 0; i < k_; ++i) g *= (std::abs(4.0 * x[i] - 2.0) + coef_[i]) / (1.0 + coef_[i]);
  return g;
}

CaseResult AnalyticModel::evaluate_case(const Case& c, const Fidelity&) const {
  const auto t0 = std::chrono::steady_clock::now();
  CaseResult r;
  r.rpm = c.rpm;
  r.mode = "analytic";
  std::vector<double> x(k_);
  for (int i = 0; i < k_; ++i) {
    const auto it = c.parameters.find("x" + std::to_string(i + 1));
    if (it == c.parameters.end())
      throw std::invalid_argument(name() + ": parameter x" + std::to_string(i + 1) + " is missing");
    x[i] = it->second;
  }
  for (const auto& [key, v] : c.parameters)
    if (key.size() < 2 || key[0] != 'x' || std::stoi(key.substr(1)) < 1 || std::stoi(key.substr(1)) > k_)
      throw std::invalid_argument(name() + ": unknown parameter '" + key + "'");
  if (cost_ms_ > 0) {
    // Artificial cost: a busy loop (not a sleep) so that it occupies a core like a real model.
    const auto until = t0 + std::chrono::duration<double, std::milli>(cost_ms_);
    volatile double sink = 0;
    while (std::chrono::steady_clock::now() < until)
      for (int i = 0; i < 64; ++i) sink = sink + 1e-9 * i;
  }
  r.steps = 1;
  for (const auto& f : fail_) {
    const double v = c.parameters.at(f.key);
    if (v >= f.lo && v <= f.hi) {
      r.ok = false;
      r.reason = "analytic fail region: " + f.key + " = " + std::to_string(v) + " in [" +
                 std::to_string(f.lo) + ", " + std::to_string(f.hi) + "]";
      r.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return r;
    }
  }
  r.angle_of_repose_deg = value(x);
  r.ok = std::isfinite(r.angle_of_repose_deg);
  if (!r.ok) r.reason = "non-finite function value";
  r.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

std::unique_ptr<ForwardModel> make_analytic_model(const StudySpec& spec) {
  switch (spec.model) {
    case ModelKind::kIshigami:
      return std::make_unique<AnalyticModel>(ModelKind::kIshigami,
                                             std::vector<double>{spec.ishigami_a, spec.ishigami_b},
                                             spec.cost_ms, spec.fail_regions);
    case ModelKind::kSobolG:
      return std::make_unique<AnalyticModel>(ModelKind::kSobolG, spec.sobol_g_a, spec.cost_ms,
                                             spec.fail_regions);
    case ModelKind::kDrum:
      break;
  }
  throw std::invalid_argument("make_analytic_model: model \"drum\" is not analytic");
}

}  // namespace drumcal::uq
