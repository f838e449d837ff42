#include "parameter_space.hpp"

#include <cmath>
#include <sstream>

namespace drumcal::inverse {

double FitParameter::to_scaled(double x) const {
  if (scale == Scale::kLog) return (std::log(x) - std::log(lo)) / (std::log(hi) - std::log(lo));
  return (x - lo) / (hi - lo);
}

double FitParameter::from_scaled(double u) const {
  if (scale == Scale::kLog) return std::exp(std::log(lo) + u * (std::log(hi) - std::log(lo)));
  return lo + u * (hi - lo);
}

double FitParameter::dx_du(double u) const {
  if (scale == Scale::kLog) return from_scaled(u) * (std::log(hi) - std::log(lo));
  return hi - lo;
}

std::string FitParameter::label() const {
  if (!rpm) return key;
  std::ostringstream os;
  os << key << "@" << *rpm << "rpm";
  return os.str();
}

ParameterSpace::ParameterSpace(const FitSpec& spec) : speeds_(spec.speeds) {
  for (const auto& p : spec.parameters) {
    if (!p.per_speed) {
      params_.push_back({p.key, std::nullopt, p.lo, p.hi, p.scale, p.start.at(0)});
    } else {
      for (size_t s = 0; s < speeds_.size(); ++s)
        params_.push_back({p.key, speeds_[s], p.lo, p.hi, p.scale,
                           p.start.size() == 1 ? p.start[0] : p.start.at(s)});
    }
  }
  per_speed_idx_.resize(speeds_.size());
  for (size_t s = 0; s < speeds_.size(); ++s)
    for (size_t i = 0; i < params_.size(); ++i)
      if (!params_[i].rpm || std::fabs(*params_[i].rpm - speeds_[s]) < 1e-12)
        per_speed_idx_[s].push_back(i);
}

std::vector<double> ParameterSpace::start_scaled() const {
  std::vector<double> u(params_.size());
  for (size_t i = 0; i < u.size(); ++i) u[i] = params_[i].to_scaled(params_[i].start);
  return u;
}

std::vector<double> ParameterSpace::to_physical(const std::vector<double>& u) const {
  std::vector<double> x(params_.size());
  for (size_t i = 0; i < x.size(); ++i) x[i] = params_[i].from_scaled(u[i]);
  return x;
}

ParameterPoint ParameterSpace::point_for_speed(const std::vector<double>& u, double rpm) const {
  ParameterPoint p;
  for (size_t i = 0; i < params_.size(); ++i)
    if (!params_[i].rpm || std::fabs(*params_[i].rpm - rpm) < 1e-12)
      p[params_[i].key] = params_[i].from_scaled(u[i]);
  return p;
}

}  // namespace drumcal::inverse
