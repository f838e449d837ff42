#include "fit_adequacy.hpp"

#include <nlohmann/json.hpp>

#include <Eigen/Dense>

#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "common/number_format.hpp"

namespace drumcal::inverse {

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string g(double v, int prec = 4) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", prec, v);
  return buf;
}

const char* const kKinds[] = {"angle", "profile", "active_layer"};

/// Weighted least-squares line y = a + b x; returns (a, b, se of b from the weights alone).
struct Line {
  double a = 0, b = 0, se_b = 0;
};
Line weighted_line(const std::vector<double>& x, const std::vector<double>& y,
                   const std::vector<double>& w) {
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < x.size(); ++i) {
    const Eigen::Vector2d row(1.0, x[i]);
    A += w[i] * row * row.transpose();
    rhs += w[i] * y[i] * row;
  }
  const Eigen::Matrix2d cov = A.inverse();
  const Eigen::Vector2d c = cov * rhs;
  return {c(0), c(1), std::sqrt(cov(1, 1))};
}

}  // namespace

std::vector<GroupChi2> group_chi2(const std::vector<ResidualInfo>& info,
                                  const std::vector<double>& residuals) {
  std::vector<double> speeds;
  for (const auto& ri : info)
    if (speeds.empty() || speeds.back() != ri.rpm) speeds.push_back(ri.rpm);
  auto sum = [&](const std::string& kind, std::optional<double> rpm) {
    GroupChi2 gc;
    gc.kind = kind;
    gc.rpm = rpm;
    for (size_t k = 0; k < info.size() && k < residuals.size(); ++k) {
      const auto& ri = info[k];
      if ((kind != "all" && ri.kind != kind) || (rpm && ri.rpm != *rpm)) continue;
      const double z = residuals[k] / ri.weight;  // (sim - target) / sigma
      ++gc.n;
      gc.chi2 += z * z;
      gc.misfit += 0.5 * residuals[k] * residuals[k];
    }
    gc.reduced = gc.n > 0 ? gc.chi2 / gc.n : std::nan("");
    return gc;
  };
  std::vector<GroupChi2> out;
  for (const char* kind : kKinds) {
    GroupChi2 gc = sum(kind, std::nullopt);
    if (gc.n > 0) out.push_back(gc);
  }
  for (const char* kind : kKinds)
    for (double rpm : speeds) {
      GroupChi2 gc = sum(kind, rpm);
      if (gc.n > 0) out.push_back(gc);
    }
  for (double rpm : speeds) out.push_back(sum("all", rpm));
  return out;
}

SpeedTrend speed_trend(const std::vector<ResidualInfo>& info, const std::vector<double>& residuals,
                       double slope_sigmas) {
  SpeedTrend t;
  std::vector<double> tan_m, tan_t, w;
  for (size_t k = 0; k < info.size() && k < residuals.size(); ++k) {
    const auto& ri = info[k];
    if (ri.kind != "angle") continue;
    const double sim = ri.target + residuals[k] * ri.sigma / ri.weight;
    t.rpm.push_back(ri.rpm);
    t.angle_model_deg.push_back(sim);
    t.angle_target_deg.push_back(ri.target);
    t.sigma_deg.push_back(ri.sigma);
    const double a = ri.target * kPi / 180.0;
    const double sigma_tan = ri.sigma * kPi / 180.0 / (std::cos(a) * std::cos(a));
    tan_m.push_back(std::tan(sim * kPi / 180.0));
    tan_t.push_back(std::tan(a));
    w.push_back(1.0 / (sigma_tan * sigma_tan));
  }
  if (t.rpm.size() < 2) {
    t.why_not = "needs angle targets at two speeds or more (the fit has " +
                std::to_string(t.rpm.size()) + ")";
    return t;
  }
  const Line lm = weighted_line(t.rpm, tan_m, w);
  const Line lt = weighted_line(t.rpm, tan_t, w);
  t.ok = true;
  t.slope_model = lm.b;
  t.intercept_model = lm.a;
  t.slope_target = lt.b;
  t.intercept_target = lt.a;
  t.slope_target_se = lt.se_b;
  t.ratio = lm.b / lt.b;
  t.difference_in_se = std::fabs(lm.b - lt.b) / lt.se_b;
  t.flagged = t.difference_in_se > slope_sigmas;
  return t;
}

Adequacy assess_adequacy(const std::vector<ResidualInfo>& info,
                         const std::vector<double>& residuals, double threshold,
                         double slope_sigmas) {
  Adequacy a;
  a.threshold = threshold;
  a.slope_sigmas = slope_sigmas;
  a.groups = group_chi2(info, residuals);
  a.trend = speed_trend(info, residuals, slope_sigmas);
  for (const auto& gc : a.groups) {
    if (gc.rpm || !(gc.reduced > threshold)) continue;
    a.adequate = false;
    std::string worst;
    double wr = -1;
    for (const auto& s : a.groups)
      if (s.kind == gc.kind && s.rpm && s.reduced > wr) wr = s.reduced, worst = g(*s.rpm) + " rpm";
    a.findings.push_back("The model cannot represent the " + gc.kind + " targets: their chi^2 / n is " +
                         g(gc.reduced) + " (chi^2 " + g(gc.chi2) + " over " + std::to_string(gc.n) +
                         " residuals), above the threshold " + g(threshold) +
                         "; the fitted values miss them by more than their stated uncertainty" +
                         (worst.empty() ? "" : " (worst at " + worst + ", chi^2 / n " + g(wr) + ")") + ".");
  }
  if (a.trend.ok && a.trend.flagged) {
    a.adequate = false;
    a.findings.push_back(
        "The model's speed dependence is not the targets': over " + std::to_string(a.trend.rpm.size()) +
        " speeds, tan(angle) rises by " + g(a.trend.slope_model) + " per rpm in the model against " +
        g(a.trend.slope_target) + " +- " + g(a.trend.slope_target_se, 2) +
        " in the targets (ratio " + g(a.trend.ratio, 3) + ", " + g(a.trend.difference_in_se, 3) +
        " standard errors apart, more than " + g(slope_sigmas) +
        "); at 0 rpm the lines give " + g(a.trend.intercept_model) + " and " +
        g(a.trend.intercept_target) + ".");
  }
  if (a.adequate)
    a.findings.push_back("No group's chi^2 / n exceeds " + g(threshold) +
                         (a.trend.ok ? " and the tan(angle)-rpm slopes agree within " + g(slope_sigmas) +
                                           " standard errors (ratio " + g(a.trend.ratio, 3) + ")"
                                     : std::string(" (speed trend not assessed: ") + a.trend.why_not + ")") +
                         ": the model represents the targets within their stated uncertainty.");
  return a;
}

std::string adequacy_text(const Adequacy& a) {
  std::ostringstream os;
  os << "\n  chi^2 per group (chi^2 = sum ((sim - target)/sigma)^2; misfit = its share of the "
        "fit's weighted misfit):\n";
  char line[200];
  std::snprintf(line, sizeof line, "    %-13s %7s %5s %12s %10s %12s\n", "group", "rpm", "n", "chi^2",
                "chi^2/n", "misfit");
  os << line;
  for (const auto& gc : a.groups) {
    std::snprintf(line, sizeof line, "    %-13s %7s %5d %12s %10s %12s\n", gc.kind.c_str(),
                  gc.rpm ? g(*gc.rpm).c_str() : "all", gc.n, g(gc.chi2, 5).c_str(),
                  g(gc.reduced, 4).c_str(), g(gc.misfit, 5).c_str());
    os << line;
  }
  if (a.trend.ok) {
    os << "\n  tan(angle) against rpm (weighted straight lines):  model slope " << g(a.trend.slope_model)
       << ", targets " << g(a.trend.slope_target) << " +- " << g(a.trend.slope_target_se, 2)
       << " per rpm, ratio " << g(a.trend.ratio, 3) << "; at 0 rpm " << g(a.trend.intercept_model)
       << " and " << g(a.trend.intercept_target) << "\n";
  }
  os << "\n  model adequacy (" << (a.adequate ? "ADEQUATE" : "NOT ADEQUATE") << "):\n";
  for (const auto& f : a.findings) os << "    - " << f << "\n";
  return os.str();
}

std::string adequacy_json(const Adequacy& a) {
  nlohmann::json j;
  j["adequate"] = a.adequate;
  j["reduced_chi2_threshold"] = a.threshold;
  j["slope_sigmas"] = a.slope_sigmas;
  j["findings"] = a.findings;
  nlohmann::json groups = nlohmann::json::array();
  for (const auto& gc : a.groups)
    groups.push_back({{"group", gc.kind},
                      {"rpm", gc.rpm ? nlohmann::json(*gc.rpm) : nlohmann::json(nullptr)},
                      {"n", gc.n},
                      {"chi2", json_number(gc.chi2)},
                      {"reduced_chi2", json_number(gc.reduced)},
                      {"misfit", json_number(gc.misfit)}});
  j["chi2_groups"] = groups;
  nlohmann::json t;
  t["assessed"] = a.trend.ok;
  if (!a.trend.ok) {
    t["why_not"] = a.trend.why_not;
  } else {
    t["definition"] = "weighted least-squares lines tan(angle) = intercept + slope * rpm, weights "
                      "1/sigma_tan^2 with sigma_tan = sigma_angle / cos^2(target angle)";
    t["rpm"] = a.trend.rpm;
    t["angle_model_deg"] = a.trend.angle_model_deg;
    t["angle_target_deg"] = a.trend.angle_target_deg;
    t["slope_model_per_rpm"] = json_number(a.trend.slope_model);
    t["slope_target_per_rpm"] = json_number(a.trend.slope_target);
    t["slope_target_se_per_rpm"] = json_number(a.trend.slope_target_se);
    t["slope_ratio_model_over_target"] = json_number(a.trend.ratio);
    t["slope_difference_in_se"] = json_number(a.trend.difference_in_se);
    t["intercept_model"] = json_number(a.trend.intercept_model);
    t["intercept_target"] = json_number(a.trend.intercept_target);
    t["flagged"] = a.trend.flagged;
  }
  j["speed_trend"] = t;
  return j.dump();
}

}  // namespace drumcal::inverse
