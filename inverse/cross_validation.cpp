#include "cross_validation.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <sstream>

#include "common/input_error.hpp"
#include "common/number_format.hpp"

namespace drumcal::inverse {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string g(double v, int prec = 6) { return format_g_or_empty(v, prec); }

/// The fitted model at the left-out speed, through an engine of that speed alone.
void predict_left_out(FoldResult& f, const FitSpec& spec, const Targets& targets,
                      const ForwardModel& model) {
  const SpeedTarget& st = targets.at(f.rpm_left_out, input_location(spec.file, 0, "targets.speeds"));
  FitSpec one = spec;
  one.speeds = {f.rpm_left_out};
  // Every term the targets have, unweighted: the errors are plain (sim - target) / sigma.
  one.weight_active_layer = st.active_layer_m && st.active_layer_sigma_m ? 1.0 : 0.0;
  one.weight_angle = 1.0;
  one.weight_profile = 1.0;
  one.normalise_groups = false;
  ParameterSpace space(one);
  Engine engine(model, one.fidelity, targets, one, space, spec.threads);
  const auto e = engine.evaluate(f.fit.u, "cross-validation");
  if (!e->ok) {
    f.reason = e->reason;
    return;
  }
  f.predicted = true;
  f.angle_target_deg = st.angle_deg;
  f.angle_sigma_deg = st.angle_sigma_deg;
  f.angle_predicted_deg = e->cases[0].result->angle_of_repose_deg;
  f.angle_error_deg = std::isfinite(st.angle_deg) ? f.angle_predicted_deg - st.angle_deg : kNaN;
  double se = 0, sz = 0;
  const auto& info = engine.residual_info();
  for (size_t k = 0; k < info.size(); ++k) {
    if (info[k].kind == "profile") {
      const double z = e->residuals[k] / info[k].weight;
      const double err = z * info[k].sigma;
      se += err * err;
      sz += z * z;
      ++f.profile_points;
      f.profile_peak_m_s = std::max(f.profile_peak_m_s, std::fabs(info[k].target));
    } else if (info[k].kind == "active_layer") {
      f.have_active_layer = true;
      f.active_layer_error_m = e->residuals[k] / info[k].weight * info[k].sigma;
    }
  }
  if (f.profile_points > 0) {
    f.profile_rms_error_m_s = std::sqrt(se / f.profile_points);
    f.profile_rms_z = std::sqrt(sz / f.profile_points);
  }
}

}  // namespace

void check_cross_validation(const FitSpec& spec) {
  if (spec.speeds.size() < 2)
    throw InputError(input_location(spec.file, 0, "targets.speeds") +
                     ": --cross-validate needs two speeds or more (leave one out, fit the others)");
  for (const auto& p : spec.parameters)
    if (p.per_speed)
      throw InputError(input_location(spec.file, p.line, "parameter.per_speed") + ": '" + p.key +
                       "' is fitted per speed, so it has no value at a speed left out; "
                       "--cross-validate needs every parameter shared (allowed: shared = true)");
}

CrossValidation run_cross_validation(const FitSpec& spec, const Targets& targets,
                                     const ForwardModel& model, const FitRunOptions& ro,
                                     const std::function<void(const FoldResult&)>& on_fold) {
  check_cross_validation(spec);
  CrossValidation cv;
  double ss = 0;
  int n = 0;
  for (double rpm : spec.speeds) {
    FoldResult f;
    f.rpm_left_out = rpm;
    FitSpec sub = spec;
    sub.speeds.clear();
    for (double s : spec.speeds)
      if (s != rpm) sub.speeds.push_back(s);
    f.fitted_on = sub.speeds;
    f.fit = run_fit(sub, targets, model, ro);
    if (!f.fit.best) f.reason = "the fit on the other speeds found no successful point: " + f.fit.message;
    else predict_left_out(f, spec, targets, model);
    if (!f.predicted) ++cv.failed_folds;
    if (f.predicted && std::isfinite(f.angle_error_deg)) {
      ss += f.angle_error_deg * f.angle_error_deg;
      ++n;
      cv.angle_max_abs_error_deg = std::max(cv.angle_max_abs_error_deg, std::fabs(f.angle_error_deg));
    }
    if (on_fold) on_fold(f);
    cv.folds.push_back(std::move(f));
    if (ro.interrupt && ro.interrupt->load() != 0) break;
  }
  cv.angle_rms_error_deg = n > 0 ? std::sqrt(ss / n) : kNaN;
  if (n == 0) cv.angle_max_abs_error_deg = kNaN;
  return cv;
}

std::string cross_validation_csv(const CrossValidation& cv) {
  std::ostringstream os;
  os << "rpm_left_out,fitted_on,fit_status,fit_misfit,predicted,angle_target_deg,angle_sigma_deg,"
        "angle_predicted_deg,angle_error_deg,profile_points,profile_rms_error_m_s,profile_rms_z,"
        "profile_rms_over_peak,active_layer_error_m";
  const auto& params = cv.folds.empty() ? std::vector<FitParameter>{} : cv.folds.front().fit.parameters;
  for (const auto& p : params) os << "," << p.label();
  os << ",reason\n";
  for (const auto& f : cv.folds) {
    std::string on;
    for (double s : f.fitted_on) on += (on.empty() ? "" : " ") + g(s);
    os << g(f.rpm_left_out) << "," << on << "," << f.fit.status << "," << g(f.fit.misfit, 10) << ","
       << (f.predicted ? 1 : 0) << "," << g(f.angle_target_deg) << "," << g(f.angle_sigma_deg) << ","
       << (f.predicted ? g(f.angle_predicted_deg, 8) : "") << ","
       << (f.predicted ? g(f.angle_error_deg, 6) : "") << "," << f.profile_points << ","
       << (f.predicted && f.profile_points ? g(f.profile_rms_error_m_s) : "") << ","
       << (f.predicted && f.profile_points ? g(f.profile_rms_z) : "") << ","
       << (f.predicted && f.profile_points && f.profile_peak_m_s > 0 ? g(f.profile_rms_error_m_s / f.profile_peak_m_s) : "")
       << "," << (f.predicted && f.have_active_layer ? g(f.active_layer_error_m) : "");
    for (double x : f.fit.x) os << "," << g(x, 10);
    std::string reason = f.reason;
    std::replace(reason.begin(), reason.end(), ',', ';');
    std::replace(reason.begin(), reason.end(), '\n', ' ');
    os << "," << reason << "\n";
  }
  return os.str();
}

std::string cross_validation_json(const CrossValidation& cv, const FitSpec& spec) {
  nlohmann::json j;
  j["fit_spec"] = spec.file;
  j["title"] = spec.title;
  j["method"] = "leave one speed out: the spec's fit on the other speeds, then the fitted model at "
                "the speed left out against its targets";
  j["angle_rms_error_deg"] = json_number(cv.angle_rms_error_deg);
  j["angle_max_abs_error_deg"] = json_number(cv.angle_max_abs_error_deg);
  j["failed_folds"] = cv.failed_folds;
  nlohmann::json folds = nlohmann::json::array();
  for (const auto& f : cv.folds) {
    nlohmann::json e;
    e["rpm_left_out"] = f.rpm_left_out;
    e["fitted_on"] = f.fitted_on;
    e["fit_status"] = f.fit.status;
    e["fit_misfit"] = json_number(f.fit.misfit);
    nlohmann::json params = nlohmann::json::object();
    for (size_t i = 0; i < f.fit.parameters.size() && i < f.fit.x.size(); ++i) {
      const bool sd = f.fit.ident.ok && static_cast<Eigen::Index>(i) < f.fit.ident.std.size();
      params[f.fit.parameters[i].label()] = {
          {"value", json_number(f.fit.x[i])},
          {"std", sd ? json_number(f.fit.ident.std(static_cast<Eigen::Index>(i))) : nlohmann::json(nullptr)}};
    }
    e["parameters"] = params;
    e["predicted"] = f.predicted;
    if (!f.predicted) e["reason"] = f.reason;
    e["angle_target_deg"] = json_number(f.angle_target_deg);
    e["angle_sigma_deg"] = json_number(f.angle_sigma_deg);
    e["angle_predicted_deg"] = f.predicted ? json_number(f.angle_predicted_deg) : nlohmann::json(nullptr);
    e["angle_error_deg"] = f.predicted ? json_number(f.angle_error_deg) : nlohmann::json(nullptr);
    e["profile_points"] = f.profile_points;
    e["profile_rms_error_m_s"] = f.predicted && f.profile_points ? json_number(f.profile_rms_error_m_s) : nlohmann::json(nullptr);
    e["profile_rms_z"] = f.predicted && f.profile_points ? json_number(f.profile_rms_z) : nlohmann::json(nullptr);
    e["profile_peak_m_s"] = json_number(f.profile_peak_m_s);
    if (f.have_active_layer) e["active_layer_error_m"] = json_number(f.active_layer_error_m);
    folds.push_back(e);
  }
  j["folds"] = folds;
  return j.dump(2) + "\n";
}

std::string cross_validation_table(const CrossValidation& cv) {
  std::ostringstream os;
  char line[256];
  std::snprintf(line, sizeof line, "  %9s %-14s %-16s %10s %10s %10s %10s %12s\n", "left out", "fitted on",
                "fit status", "misfit", "target", "predicted", "error", "profile RMS");
  os << "\nleave-one-speed-out cross-validation (angles in deg, profile RMS in m/s):\n" << line;
  for (const auto& f : cv.folds) {
    std::string on;
    for (double s : f.fitted_on) on += (on.empty() ? "" : ",") + g(s);
    std::snprintf(line, sizeof line, "  %9s %-14s %-16s %10s %10s %10s %10s %12s\n", g(f.rpm_left_out).c_str(),
                  on.c_str(), f.fit.status.c_str(), g(f.fit.misfit, 5).c_str(), g(f.angle_target_deg, 5).c_str(),
                  f.predicted ? g(f.angle_predicted_deg, 5).c_str() : "failed",
                  f.predicted ? g(f.angle_error_deg, 4).c_str() : "",
                  f.predicted && f.profile_points ? g(f.profile_rms_error_m_s, 3).c_str() : "");
    os << line;
    if (!f.predicted) os << "      (" << f.reason << ")\n";
  }
  os << "  angle prediction error: RMS " << g(cv.angle_rms_error_deg, 4) << " deg, largest "
     << g(cv.angle_max_abs_error_deg, 4) << " deg over " << (cv.folds.size() - cv.failed_folds)
     << " predicted speed(s)" << (cv.failed_folds ? ", " + std::to_string(cv.failed_folds) + " failed" : "")
     << "\n";
  return os.str();
}

}  // namespace drumcal::inverse
