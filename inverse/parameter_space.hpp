#pragma once
/// \file parameter_space.hpp
/// The fitted parameters, expanded from the spec: a shared parameter is one unknown, a per-speed
/// one is one unknown per speed. Optimisers work in the scaled space u in [0,1]^n:
///   linear: u = (x - lo) / (hi - lo)
///   log:    u = (ln x - ln lo) / (ln hi - ln lo)
/// so one finite-difference step (in u) means the same relative move for every parameter.
#include <optional>
#include <string>
#include <vector>

#include "fit_spec.hpp"
#include "forward/forward_model.hpp"

namespace drumcal::inverse {

struct FitParameter {
  std::string key;            ///< scene key
  std::optional<double> rpm;  ///< the speed it belongs to; empty when shared
  double lo = 0, hi = 1;
  Scale scale = Scale::kLinear;
  double start = 0;           ///< physical start value

  double to_scaled(double x) const;
  double from_scaled(double u) const;
  double dx_du(double u) const;  ///< derivative of from_scaled
  std::string label() const;     ///< "key" or "key@20rpm"
};

class ParameterSpace {
 public:
  explicit ParameterSpace(const FitSpec& spec);
  size_t size() const { return params_.size(); }
  const FitParameter& operator[](size_t i) const { return params_[i]; }
  const std::vector<FitParameter>& parameters() const { return params_; }
  const std::vector<double>& speeds() const { return speeds_; }

  std::vector<double> start_scaled() const;
  std::vector<double> to_physical(const std::vector<double>& u) const;
  /// The scene-key point of one speed (shared parameters plus those of that speed).
  ParameterPoint point_for_speed(const std::vector<double>& u, double rpm) const;
  /// Indices of the unknowns that one speed's case depends on.
  const std::vector<size_t>& indices_for_speed(size_t speed_index) const {
    return per_speed_idx_[speed_index];
  }

 private:
  std::vector<FitParameter> params_;
  std::vector<double> speeds_;
  std::vector<std::vector<size_t>> per_speed_idx_;
};

}  // namespace drumcal::inverse
