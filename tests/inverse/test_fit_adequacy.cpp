// Group chi^2, the group normalisation of [weights] and the model-adequacy report, on the
// speed_polynomial analytic test model, whose fits to these targets have known answers: a
// straight line in rpm through three angle targets on a parabola leaves residuals
// (a h^2 / 3) (1, -2, 1) (h the speed step, a the parabola's coefficient), whatever the line.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "analytic_models.hpp"
#include "cross_validation.hpp"
#include "fit.hpp"
#include "fit_adequacy.hpp"
#include "fit_output.hpp"
#include "fit_spec.hpp"
#include "common/input_error.hpp"
#include "support/parabola_targets.hpp"
#include "targets.hpp"

using namespace drumcal;
using namespace drumcal::inverse;

namespace {

/// Angles 20 + 0.01 rpm^2 deg (+- 0.5) at 20, 40, 60 rpm; profile 0.1, 0.2, 0.4 m/s (+- 0.05)
/// at r/R 0.3, 0.6, 0.9 at every speed; active layer 10, 12, 14 mm (+- 2).
const std::string kTargets = test_support::parabola_targets(true);

std::string spec_text(bool quadratic, bool normalise, const std::string& extra = "") {
  std::string s = R"(
[model]
name = "speed_polynomial"
)" + extra + R"(
[targets]
file = "t.toml"
speeds = [20, 40, 60]
[weights]
angle = 1.0
profile = 1.0
active_layer = 1.0
normalise_groups = )" + std::string(normalise ? "true" : "false") + R"(
[[parameter]]
key = "poly.c0"
bounds = [-100, 100]
start = 10
[[parameter]]
key = "poly.c1"
bounds = [-5, 5]
start = 0.1
[[parameter]]
key = "poly.u0"
bounds = [-2, 2]
start = 0
[[parameter]]
key = "poly.u1"
bounds = [-2, 2]
start = 0
[[parameter]]
key = "poly.h"
bounds = [0.001, 0.1]
start = 0.02
[optimizer]
name = "ceres_lm"
max_evaluations = 400
function_tolerance = 1e-14
parameter_tolerance = 1e-12
gradient_tolerance = 1e-14
fd_step = 1e-4
)";
  if (quadratic) s += "[[parameter]]\nkey = \"poly.c2\"\nbounds = [-1, 1]\nstart = 0\n";
  return s;
}

FitResult fit(const FitSpec& spec, const Targets& t) {
  const auto model = make_analytic_model(spec.model, spec.model_overrides);
  FitRunOptions ro;
  ro.progress = false;
  return run_fit(spec, t, *model, ro);
}

const GroupChi2& group(const Adequacy& a, const std::string& kind, std::optional<double> rpm = {}) {
  for (const auto& g : a.groups)
    if (g.kind == kind && g.rpm == rpm) return g;
  throw std::runtime_error("no group " + kind);
}

TEST(FitAdequacy, LineFittedToParabolaIsFlaggedWithKnownGroupChi2) {
  const Targets t = parse_targets(kTargets, "t.toml", ".");
  for (bool normalise : {false, true}) {
    const FitSpec spec = parse_fit_spec(spec_text(false, normalise), "line.toml", ".");
    EXPECT_EQ(spec.normalise_groups, normalise);
    const FitResult r = fit(spec, t);
    ASSERT_TRUE(r.best && r.best->ok) << r.message;
    const Adequacy a = assess_adequacy(r.residual_info, r.best->residuals, 4.0, 2.0);
    // Angle residuals (4/3)(1, -2, 1) deg over sigma 0.5: chi^2 (16 + 64 + 16) / 9 / 0.25.
    const double chi2_angle = 96.0 / 9.0 / 0.25;
    EXPECT_NEAR(group(a, "angle").chi2, chi2_angle, 1e-4 * chi2_angle);
    EXPECT_EQ(group(a, "angle").n, 3);
    EXPECT_NEAR(group(a, "angle").reduced, chi2_angle / 3, 1e-4 * chi2_angle);
    EXPECT_NEAR(group(a, "angle", 40.0).chi2, 64.0 / 9.0 / 0.25, 1e-3);
    EXPECT_NEAR(group(a, "angle", 20.0).chi2, 16.0 / 9.0 / 0.25, 1e-3);
    // Profile: line residuals (0.1 / 6)(1, -2, 1) m/s over 0.05 at each speed: chi^2 2/3 each.
    EXPECT_NEAR(group(a, "profile").chi2, 2.0, 1e-5);
    EXPECT_EQ(group(a, "profile").n, 9);
    EXPECT_NEAR(group(a, "profile", 60.0).chi2, 2.0 / 3.0, 1e-5);
    // Active layer: a shared h = 12 mm misses 10 and 14 mm by one sigma each.
    EXPECT_NEAR(group(a, "active_layer").chi2, 2.0, 1e-5);
    EXPECT_NEAR(group(a, "all", 40.0).chi2, 64.0 / 9.0 / 0.25 + 2.0 / 3.0 + 0.0, 1e-3);
    // The misfit: each group counts as a whole when normalised (chi^2 / n), else per residual.
    const double expect = normalise ? 0.5 * (chi2_angle / 3 + 2.0 / 9 + 2.0 / 3)
                                    : 0.5 * (chi2_angle + 2.0 + 2.0);
    EXPECT_NEAR(r.misfit, expect, 1e-4 * expect);
    double share = 0;
    for (const auto& g : a.groups)
      if (!g.rpm) share += g.misfit;
    EXPECT_NEAR(share, r.misfit, 1e-9 * r.misfit);
    // Said in words, with the numbers: the angle group is above the threshold, nothing else.
    EXPECT_FALSE(a.adequate);
    ASSERT_FALSE(a.findings.empty());
    EXPECT_NE(a.findings[0].find("cannot represent the angle targets"), std::string::npos) << a.findings[0];
    EXPECT_NE(a.findings[0].find("14.22"), std::string::npos) << a.findings[0];
    EXPECT_NE(a.findings[0].find("threshold 4"), std::string::npos) << a.findings[0];
    for (const auto& f : a.findings) EXPECT_EQ(f.find("profile"), std::string::npos) << f;
    // The same in the printed report and in fit.json.
    const std::string report = brief_report(r, spec);
    EXPECT_NE(report.find("NOT ADEQUATE"), std::string::npos) << report;
    const auto j = nlohmann::json::parse(fit_json_text(r, spec, t));
    EXPECT_FALSE(j["adequacy"]["adequate"].get<bool>());
    EXPECT_EQ(j["weights"]["normalise_groups"].get<bool>(), normalise);
    EXPECT_NEAR(j["adequacy"]["chi2_groups"][0]["chi2"].get<double>(), chi2_angle, 1e-4 * chi2_angle);
  }
}

TEST(FitAdequacy, ModelThatCanFitIsNotFlagged) {
  const Targets t = parse_targets(kTargets, "t.toml", ".");
  const FitSpec spec = parse_fit_spec(spec_text(true, true), "quad.toml", ".");
  const FitResult r = fit(spec, t);
  ASSERT_TRUE(r.best && r.best->ok) << r.message;
  const Adequacy a = assess_adequacy(r.residual_info, r.best->residuals, 4.0, 2.0);
  EXPECT_LT(group(a, "angle").chi2, 1e-6);
  EXPECT_TRUE(a.adequate) << (a.findings.empty() ? "" : a.findings[0]);
  ASSERT_TRUE(a.trend.ok);
  EXPECT_FALSE(a.trend.flagged);
  EXPECT_NEAR(a.trend.ratio, 1.0, 1e-4);
  EXPECT_NE(brief_report(r, spec).find("model adequacy (ADEQUATE)"), std::string::npos);
}

TEST(FitAdequacy, SlopeOverSpeedIsFlaggedWithBothSlopesAndTheirRatio) {
  // Targets on a straight line in tan(angle): tan = 0.4 + 0.01 rpm. The model's slope in
  // degrees is fixed at twice the targets' mean slope; only its offset is fitted.
  std::string text = "[provenance]\nsource = \"test\"\nhow = \"closed form\"\n";
  std::vector<double> tan_t;
  for (double rpm : {20.0, 40.0, 60.0}) {
    const double a = std::atan(0.4 + 0.01 * rpm) * 180.0 / 3.14159265358979323846;
    text += "[[speed]]\nrpm = " + std::to_string(rpm) + "\nangle_of_repose_deg = " +
            std::to_string(a) + "\nangle_sigma_deg = 0.5\n";
  }
  const Targets t = parse_targets(text, "t.toml", ".");
  const double slope_deg = (t.speeds[2].angle_deg - t.speeds[0].angle_deg) / 40.0;
  const std::string spec_s = "[model]\nname = \"speed_polynomial\"\noverrides = [\"poly.c1=" +
                             std::to_string(2 * slope_deg) +
                             "\"]\n[targets]\nfile = \"t.toml\"\nspeeds = [20, 40, 60]\n"
                             "[weights]\nprofile = 0.0\n[[parameter]]\nkey = \"poly.c0\"\n"
                             "bounds = [-100, 100]\nstart = 0\n";
  const FitSpec spec = parse_fit_spec(spec_s, "slope.toml", ".");
  const FitResult r = fit(spec, t);
  ASSERT_TRUE(r.best && r.best->ok) << r.message;
  const Adequacy a = assess_adequacy(r.residual_info, r.best->residuals, 1e6, 2.0);
  ASSERT_TRUE(a.trend.ok);
  EXPECT_NEAR(a.trend.slope_target, 0.01, 1e-6);
  EXPECT_TRUE(a.trend.flagged);
  EXPECT_GT(a.trend.ratio, 1.7);
  EXPECT_LT(a.trend.ratio, 2.3);
  EXPECT_FALSE(a.adequate);
  ASSERT_EQ(a.findings.size(), 1u);  // chi^2 threshold 1e6: only the trend speaks
  EXPECT_NE(a.findings[0].find("speed dependence is not the targets'"), std::string::npos) << a.findings[0];
  EXPECT_NE(a.findings[0].find("0.01 +-"), std::string::npos) << a.findings[0];
}

TEST(FitAdequacy, SpecOptionsAreChecked) {
  EXPECT_THROW(parse_fit_spec(spec_text(false, false) + "[adequacy]\nreduced_chi2_threshold = 0\n", "a.toml", "."),
               InputError);
  EXPECT_THROW(parse_fit_spec(spec_text(false, false) + "[adequacy]\nslope = 1\n", "a.toml", "."), InputError);
  const FitSpec s = parse_fit_spec(spec_text(false, false) + "[adequacy]\nreduced_chi2_threshold = 2.5\n", "a.toml", ".");
  EXPECT_EQ(s.reduced_chi2_threshold, 2.5);
  try {
    std::string bad = spec_text(false, false);
    bad.replace(bad.find("normalise_groups = false"), 24, "normalise_groups = 1");
    parse_fit_spec(bad, "a.toml", ".");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("weights.normalise_groups"), std::string::npos) << e.what();
  }
}

// Leave one speed out, a line through the two others: through (40, 36) and (60, 56) it predicts
// 16 at 20 rpm (target 24: -8); through (20, 24), (60, 56) 40 at 40 (+4); through (20, 24),
// (40, 36) 48 at 60 (-8). The active layer h (10 / 12 / 14 mm) left out is missed by +3 / 0 / -3 mm.
// A line fitted to targets on a line predicts them exactly.
TEST(FitCrossValidation, LeaveOneSpeedOutErrorsOfALineAreKnown) {
  const Targets t = parse_targets(kTargets, "t.toml", ".");
  const FitSpec spec = parse_fit_spec(spec_text(false, true), "line.toml", ".");
  const auto model = make_analytic_model("speed_polynomial");
  FitRunOptions ro;
  ro.progress = false;
  std::vector<double> seen;
  const CrossValidation cv =
      run_cross_validation(spec, t, *model, ro, [&](const FoldResult& f) { seen.push_back(f.rpm_left_out); });
  EXPECT_EQ(seen, (std::vector<double>{20, 40, 60}));
  ASSERT_EQ(cv.folds.size(), 3u);
  const double expect[3] = {-8.0, 4.0, -8.0};
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(cv.folds[i].predicted) << cv.folds[i].reason;
    EXPECT_NEAR(cv.folds[i].angle_error_deg, expect[i], 1e-4) << i;
    EXPECT_EQ(cv.folds[i].fitted_on.size(), 2u);
    // The profile line is fitted on the other speeds' identical profiles: the error at the one
    // left out is the line's own residual (0.1/6)(1, -2, 1) m/s, RMS 0.1/6 sqrt(2).
    EXPECT_NEAR(cv.folds[i].profile_rms_error_m_s, 0.1 / 6 * std::sqrt(2.0), 1e-6);
    EXPECT_NEAR(cv.folds[i].active_layer_error_m, i == 0 ? 0.003 : i == 1 ? 0.0 : -0.003, 1e-7);
  }
  EXPECT_NEAR(cv.angle_rms_error_deg, std::sqrt((64 + 16 + 64) / 3.0), 1e-4);
  EXPECT_NEAR(cv.angle_max_abs_error_deg, 8.0, 1e-4);
  const auto j = nlohmann::json::parse(cross_validation_json(cv, spec));
  EXPECT_NEAR(j["folds"][1]["angle_error_deg"].get<double>(), 4.0, 1e-4);
  const std::string csv = cross_validation_csv(cv);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 4);
  EXPECT_NE(cross_validation_table(cv).find("RMS 6.928 deg"), std::string::npos) << cross_validation_table(cv);

  // Targets on a line: every speed left out is predicted exactly.
  std::string lin = kTargets;
  lin.replace(lin.find("24.0"), 4, "26.0");  // 20 + 0.3 rpm
  lin.replace(lin.find("36.0"), 4, "32.0");
  lin.replace(lin.find("56.0"), 4, "38.0");
  const CrossValidation ok = run_cross_validation(spec, parse_targets(lin, "t.toml", "."), *model, ro);
  EXPECT_LT(ok.angle_max_abs_error_deg, 1e-4);
}

TEST(FitCrossValidation, PerSpeedParametersAndOneSpeedAreRefused) {
  std::string text = spec_text(false, false);
  text.replace(text.find("start = 10\n"), 11, "start = 10\nper_speed = true\n");
  try {
    check_cross_validation(parse_fit_spec(text, "ps.toml", "."));
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'poly.c0' is fitted per speed"), std::string::npos) << e.what();
  }
  std::string one = spec_text(false, false);
  one.replace(one.find("speeds = [20, 40, 60]"), 21, "speeds = [20]");
  EXPECT_THROW(check_cross_validation(parse_fit_spec(one, "one.toml", ".")), InputError);
}

}  // namespace
