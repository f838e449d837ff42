#include "analytic_models.hpp"

#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>

#include "common/registry.hpp"

namespace drumcal::inverse {

namespace {

constexpr double kPiA = 3.14159265358979323846;
constexpr double kG = 9.81;

double elapsed_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double parse_double(const std::string& key, const std::string& v) {
  try {
    size_t pos = 0;
    const double d = std::stod(v, &pos);
    if (pos != v.size() || !std::isfinite(d)) throw std::invalid_argument("x");
    return d;
  } catch (const std::exception&) {
    throw std::invalid_argument("override " + key + "=" + v + ": not a number");
  }
}

bool parse_bool(const std::string& key, const std::string& v) {
  if (v == "true" || v == "1") return true;
  if (v == "false" || v == "0") return false;
  throw std::invalid_argument("override " + key + "=" + v + ": must be true or false");
}

class RosenbrockModel final : public ForwardModel {
 public:
  explicit RosenbrockModel(const std::vector<std::pair<std::string, std::string>>& ov) {
    for (const auto& [k, v] : ov) {
      if (k == "rosenbrock.x") x0_ = parse_double(k, v);
      else if (k == "rosenbrock.y") y0_ = parse_double(k, v);
      else throw std::invalid_argument("rosenbrock (analytic test model): unknown key '" + k + "'");
    }
  }
  CaseResult evaluate_case(const Case& c, const Fidelity&) const override {
    const auto t0 = std::chrono::steady_clock::now();
    double x = x0_, y = y0_;
    for (const auto& [k, v] : c.parameters) {
      if (k == "rosenbrock.x") x = v;
      else if (k == "rosenbrock.y") y = v;
      else throw std::invalid_argument("rosenbrock (analytic test model): unknown key '" + k + "'");
    }
    CaseResult r;
    r.rpm = c.rpm;
    r.ok = true;
    r.mode = "analytic";
    r.angle_of_repose_deg = 10.0 * (y - x * x);
    r.profile = {{0.5, 1.0 - x}};
    r.active_layer_thickness_m = 0;
    if (!c.derivative_keys.empty()) {  // exact: d/dx (-20 x, -1, 0), d/dy (10, 0, 0)
      OutputDerivatives& d = r.derivatives;
      d.ok = true;
      d.method = "closed form";
      d.keys = c.derivative_keys;
      d.profile.assign(1, {});
      for (const std::string& k : d.keys) {
        const bool is_x = k == "rosenbrock.x", is_y = k == "rosenbrock.y";
        const double nan = std::numeric_limits<double>::quiet_NaN();
        d.key_status.push_back(is_x || is_y ? "ok" : "not a parameter of this model");
        d.angle_of_repose_deg.push_back(is_x ? -20.0 * x : is_y ? 10.0 : nan);
        d.active_layer_thickness_m.push_back(is_x || is_y ? 0.0 : nan);
        d.profile[0].push_back(is_x ? -1.0 : is_y ? 0.0 : nan);
      }
    }
    r.wall_time_s = elapsed_since(t0);
    return r;
  }
  std::vector<std::string> parameter_keys() const override {
    return {"rosenbrock.x", "rosenbrock.y"};
  }
  std::string name() const override { return "rosenbrock (analytic test model)"; }

 private:
  double x0_ = -1.2, y0_ = 1.0;
};

class SpeedPolynomial final : public ForwardModel {
 public:
  explicit SpeedPolynomial(const std::vector<std::pair<std::string, std::string>>& ov) {
    for (const auto& [k, v] : ov) slot(defaults_, k) = parse_double(k, v);
  }
  CaseResult evaluate_case(const Case& c, const Fidelity&) const override {
    const auto t0 = std::chrono::steady_clock::now();
    Params p = defaults_;
    for (const auto& [k, v] : c.parameters) slot(p, k) = v;
    CaseResult r;
    r.rpm = c.rpm;
    r.ok = true;
    r.mode = "analytic";
    r.angle_of_repose_deg = p.c0 + p.c1 * c.rpm + p.c2 * c.rpm * c.rpm;
    for (int i = 0; i <= 16; ++i) {
      const double rho = 0.2 + 0.05 * i;
      r.profile.push_back({rho, p.u0 + p.u1 * rho});
    }
    r.active_layer_thickness_m = p.h;
    r.wall_time_s = elapsed_since(t0);
    return r;
  }
  std::vector<std::string> parameter_keys() const override {
    return {"poly.c0", "poly.c1", "poly.c2", "poly.u0", "poly.u1", "poly.h"};
  }
  std::string name() const override { return "speed_polynomial (analytic test model)"; }

 private:
  struct Params {
    double c0 = 0, c1 = 0, c2 = 0, u0 = 0, u1 = 0, h = 0.01;
  };
  double& slot(Params& p, const std::string& k) const {
    if (k == "poly.c0") return p.c0;
    if (k == "poly.c1") return p.c1;
    if (k == "poly.c2") return p.c2;
    if (k == "poly.u0") return p.u0;
    if (k == "poly.u1") return p.u1;
    if (k == "poly.h") return p.h;
    throw std::invalid_argument(name() + ": unknown key '" + k +
                                "' (allowed: poly.c0, poly.c1, poly.c2, poly.u0, poly.u1, poly.h)");
  }
  Params defaults_;
};

class DrumSurrogate : public ForwardModel {
 public:
  explicit DrumSurrogate(const std::vector<std::pair<std::string, std::string>>& ov, bool failing)
      : failing_(failing) {
    for (const auto& [k, v] : ov) {
      if (k == "wall.collisional") collisional_ = parse_bool(k, v);
      else if (k == "wall.frictional") frictional_ = parse_bool(k, v);
      else set(defaults_, k, parse_double(k, v));
    }
  }

  CaseResult evaluate_case(const Case& c, const Fidelity&) const override {
    const auto t0 = std::chrono::steady_clock::now();
    Params p = defaults_;
    for (const auto& [k, v] : c.parameters) set(p, k, v);
    CaseResult r;
    r.rpm = c.rpm;
    r.mode = "analytic";
    if (!(c.rpm > 0)) throw std::invalid_argument(name() + ": rpm must be > 0");
    if (!(p.k_lo > 0 && p.k_hi > 0 && p.phi >= 0 && p.delta_deg >= 0 && p.delta_deg < 90)) {
      r.ok = false;
      r.reason = "parameters outside the model's domain (k > 0, phi >= 0, 0 <= delta < 90)";
      return r;
    }
    if (failing_ && p.phi > 0.5) {
      r.ok = false;
      r.reason = "analytic failure region: wall.specularity = " + std::to_string(p.phi) +
                 " > 0.5 (stands in for a diverged forward solve)";
      r.wall_time_s = elapsed_since(t0);
      return r;
    }
    const double s = c.rpm / 20.0;
    const double omega = c.rpm * 2.0 * kPiA / 60.0;
    const double radius = 0.05;
    const double fr = omega * omega * radius / kG;
    const double w = (collisional_ ? std::pow(s, -0.5) * p.phi : 0.0) +
                     (frictional_ ? std::tan(p.delta_deg * kPiA / 180.0) : 0.0);
    const double d = w / (w + 0.25);
    r.angle_of_repose_deg = 18.0 + 10.0 * d +
                            30.0 * std::sqrt(fr) * std::pow(p.k_lo / 0.35, 0.25) *
                                std::pow(p.k_hi / 0.2, 0.1);
    const double rho_s = 0.2;
    const double lambda =
        0.12 * std::pow(s, 0.2) * std::pow(p.k_lo / 0.35, 0.35) * std::pow(0.2 / p.k_hi, 0.15);
    const double u_s = -0.25 * std::pow(s, 0.6) * std::pow(0.35 / p.k_lo, 0.3) * (0.5 + d);
    auto u_p = [&](double rho) {
      return omega * radius * rho * (1.0 - 0.15 * (1.0 - d) * std::pow(rho, 6));
    };
    auto u = [&](double rho) {
      return u_p(rho) + (u_s - u_p(rho_s)) * std::exp(-(rho - rho_s) / lambda);
    };
    const int n = 41;
    for (int i = 0; i < n; ++i) {
      const double rho = rho_s + (1.0 - rho_s) * i / (n - 1);
      r.profile.push_back({rho, u(rho)});
    }
    // Active layer: zero crossing of u by bisection (u(rho_s) = U_s < 0, u(1) > 0 here).
    double a = rho_s, b = 1.0;
    if (u(a) < 0 && u(b) > 0) {
      for (int it = 0; it < 80; ++it) {
        const double m = 0.5 * (a + b);
        (u(m) < 0 ? a : b) = m;
      }
      r.active_layer_thickness_m = radius * (0.5 * (a + b) - rho_s);
    } else {
      r.ok = false;
      r.reason = "no sign change of u_t along the profile (no active layer)";
      return r;
    }
    r.extra["wall_drive_W"] = w;
    r.ok = true;
    r.wall_time_s = elapsed_since(t0);
    return r;
  }

  std::vector<std::string> parameter_keys() const override {
    return {"models.friction.k_lo", "models.friction.k_hi", "wall.specularity",
            "wall.friction_angle_deg"};
  }
  std::string name() const override {
    return failing_ ? "failing_surrogate (analytic test model that fails where phi > 0.5)"
                    : "drum_surrogate (analytic test model, not the drum solver)";
  }

 private:
  struct Params {
    double k_lo = 0.35, k_hi = 0.2, phi = 0.015, delta_deg = 30.0;
  };
  void set(Params& p, const std::string& k, double v) const {
    if (k == "models.friction.k_lo") p.k_lo = v;
    else if (k == "models.friction.k_hi") p.k_hi = v;
    else if (k == "wall.specularity") p.phi = v;
    else if (k == "wall.friction_angle_deg") p.delta_deg = v;
    else
      throw std::invalid_argument(name() + ": unknown key '" + k +
                                  "' (allowed: models.friction.k_lo, models.friction.k_hi, "
                                  "wall.specularity, wall.friction_angle_deg, wall.collisional, "
                                  "wall.frictional)");
  }
  Params defaults_;
  bool collisional_ = true, frictional_ = true;
  bool failing_;
};

}  // namespace

namespace {

using Overrides = std::vector<std::pair<std::string, std::string>>;
using AnalyticMaker = std::function<std::unique_ptr<ForwardModel>(const Overrides&)>;

const Registry<AnalyticMaker>& analytic_models() {
  static const Registry<AnalyticMaker> r(
      "analytic test model",
      {{"drum_surrogate", [](const Overrides& o) { return std::make_unique<DrumSurrogate>(o, false); }},
       {"rosenbrock", [](const Overrides& o) { return std::make_unique<RosenbrockModel>(o); }},
       {"failing_surrogate", [](const Overrides& o) { return std::make_unique<DrumSurrogate>(o, true); }},
       {"speed_polynomial", [](const Overrides& o) { return std::make_unique<SpeedPolynomial>(o); }}});
  return r;
}

}  // namespace

const std::vector<std::string>& analytic_model_names() {
  static const std::vector<std::string> n = analytic_models().names();
  return n;
}

std::unique_ptr<ForwardModel> make_analytic_model(const std::string& name, const Overrides& overrides) {
  return analytic_models().get(name)(overrides);
}

}  // namespace drumcal::inverse
