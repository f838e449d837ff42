#pragma once
/// \file benchmark_models.hpp
/// Analytic benchmark models with known Sobol indices, exposed as ForwardModels so that the
/// whole UQ chain (design, ensemble, estimators, outputs) can be checked against exact answers.
///
/// Mapping onto the forward-model interface: parameters are named "x1".."xk" (scene keys of
/// the benchmark); the function value is returned as CaseResult::angle_of_repose_deg (mode
/// "analytic"); the speed (Case::rpm) is ignored; active layer and profile are empty.
///
///  - Ishigami and Homma (1990): f = sin x1 + a sin^2 x2 + b x3^4 sin x1, x_i ~ U(-pi, pi).
///    With a = 7, b = 0.1: S1 = (0.3139, 0.4424, 0), ST = (0.5576, 0.4424, 0.2437).
///  - Sobol G (Saltelli and Sobol 1995): G = prod_i (|4 x_i - 2| + a_i) / (1 + a_i),
///    x_i ~ U(0, 1); V_i = 1 / (3 (1 + a_i)^2), S1_i = V_i / V, ST_i = V_i prod_{j!=i}(1+V_j) / V,
///    V = prod_i (1 + V_i) - 1.
///
/// Test and benchmark hooks (documented, off by default): `cost_ms` spins a busy loop of that
/// many milliseconds per case (an artificial model cost, to separate the ensemble layer's
/// overhead); `fail_regions` make a case fail (ok = false, with a reason) when a parameter lies
/// in [lo, hi], to exercise the failure handling.
#include <memory>
#include <string>
#include <vector>

#include "forward/forward_model.hpp"
#include "study_spec.hpp"

namespace drumcal::uq {

class AnalyticModel final : public ForwardModel {
 public:
  AnalyticModel(ModelKind kind, std::vector<double> coefficients, double cost_ms,
                std::vector<FailRegion> fail_regions);
  CaseResult evaluate_case(const Case& c, const Fidelity& f) const override;
  std::vector<std::string> parameter_keys() const override;
  std::string name() const override;
  /// The function value at x (size k).
  double value(const std::vector<double>& x) const;

 private:
  ModelKind kind_;
  std::vector<double> coef_;  ///< ishigami: {a, b}; sobol_g: a_i
  double cost_ms_;
  std::vector<FailRegion> fail_;
  int k_;
};

/// The analytic model a study names (throws std::invalid_argument for model "drum").
std::unique_ptr<ForwardModel> make_analytic_model(const StudySpec& spec);

}  // namespace drumcal::uq
