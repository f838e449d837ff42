// Morris screening on a function with an inert input, and the failed-member strategy on a model
// that fails in a known region.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "benchmark_models.hpp"
#include "support/ishigami_study.hpp"
#include "uq_test_util.hpp"

using namespace drumcal;
using namespace drumcal::uq;
using drumcal::uq::testing::run_text;

namespace {

// y = x1 + 2 x2^2 + 0 x3 with x1 ~ U(0, 2), x2, x3 ~ U(0, 1).
class InertInputModel final : public ForwardModel {
 public:
  CaseResult evaluate_case(const Case& c, const Fidelity&) const override {
    CaseResult r;
    r.rpm = c.rpm;
    r.ok = true;
    const double x1 = c.parameters.at("x1"), x2 = c.parameters.at("x2");
    (void)c.parameters.at("x3");
    r.angle_of_repose_deg = x1 + 2 * x2 * x2;
    return r;
  }
  std::vector<std::string> parameter_keys() const override { return {"x1", "x2", "x3"}; }
  std::string name() const override { return "inert"; }
};

const char* kMorris = R"(
[model]
name = "ishigami"
[[parameter]]
key = "x1"
distribution = "uniform"
lo = 0
hi = 2
[[parameter]]
key = "x2"
distribution = "uniform"
lo = 0
hi = 1
[[parameter]]
key = "x3"
distribution = "uniform"
lo = 0
hi = 1
[outputs]
speeds_rpm = [20]
[method]
name = "morris"
samples = 50
seed = 11
levels = 4
)";

}  // namespace

// Elementary effects are per unit step of the CDF coordinate: for x1 ~ U(0, 2) the effect of
// y = x1 is exactly the range, 2; x3 is inert, so mu* = 0 exactly; for 2 x2^2 with p = 4
// levels (Delta = 2/3) the effect is 2 (2 x + Delta) with x the lower end in {0, 1/3}: 4/3 or 8/3.
TEST(UqMorris, InertInputHasZeroMuStar) {
  const InertInputModel model;
  const auto j = run_text(kMorris, model);
  const auto& e = j["morris"]["effects"]["angle_of_repose_deg@20rpm"];
  EXPECT_NEAR(j["morris"]["delta"].get<double>(), 2.0 / 3.0, 1e-15);
  EXPECT_NEAR(e["x1"]["mu_star"].get<double>(), 2.0, 1e-12);
  EXPECT_NEAR(e["x1"]["sigma"].get<double>(), 0.0, 1e-12);
  EXPECT_EQ(e["x3"]["mu_star"].get<double>(), 0.0);
  EXPECT_EQ(e["x3"]["sigma"].get<double>(), 0.0);
  const double mu2 = e["x2"]["mu_star"];
  EXPECT_GE(mu2, 4.0 / 3.0 - 1e-12);
  EXPECT_LE(mu2, 8.0 / 3.0 + 1e-12);
  EXPECT_GT(e["x2"]["sigma"].get<double>(), 0.1);  // nonlinear in x2
  for (const char* x : {"x1", "x2", "x3"}) EXPECT_EQ(e[x]["effects"].get<long>(), 50);
  EXPECT_EQ(j["members"]["total"].get<long>(), 50 * 4);
  EXPECT_FALSE(j.contains("bands"));  // grid points are no sample of the inputs
}

TEST(UqMorris, IshigamiRanksX3BelowX1AndX2) {
  std::string text = kMorris;
  for (const char* from : {"lo = 0\nhi = 2", "lo = 0\nhi = 1", "lo = 0\nhi = 1"})
    text.replace(text.find(from), std::string(from).size(), "lo = -3.141592653589793\nhi = 3.141592653589793");
  const AnalyticModel model(ModelKind::kIshigami, {7.0, 0.1}, 0, {});
  const auto j = run_text(text, model);
  const auto& e = j["morris"]["effects"]["angle_of_repose_deg@20rpm"];
  // x2 has the largest total effect on average (a sin^2 x2 term), x3 acts only with x1.
  EXPECT_GT(e["x2"]["mu_star"].get<double>(), e["x3"]["mu_star"].get<double>());
  EXPECT_GT(e["x1"]["mu_star"].get<double>(), 0.5);
}

namespace {
const std::string kFailing = R"(
[model]
name = "ishigami"
[[model.fail_region]]
key = "x1"
lo = 1.5
hi = 4.0
)" + test_support::kIshigamiInputs + R"([method]
name = "sobol"
samples = 8192
seed = 5
bootstrap = 200
)";
}  // namespace

// Ishigami fails wherever x1 >= 1.5 (26.1 % of the x1 range). Dropping every Saltelli row with a
// failed member leaves a complete Saltelli design on x1 in [-pi, 1.5), so the indices must be
// finite and match those of the model on that domain (a failure-free run with
// x1 ~ U(-pi, 1.5)).
TEST(UqFailures, DroppedRowsGiveIndicesOfTheModelOnItsDomain) {
  const std::string text = kFailing;
  StudySpec spec = parse_study(text, "fail.toml", "");
  const auto model = make_analytic_model(spec);
  const auto j = run_text(text, *model);
  const double frac = j["failures"]["fraction"];
  EXPECT_NEAR(frac, (3.141592653589793 - 1.5) / (2 * 3.141592653589793), 0.01);
  EXPECT_GT(j["members"]["failed"].get<long>(), 0);
  const auto& rows = j["index_rows"]["angle_of_repose_deg@20rpm"];
  EXPECT_GT(rows["dropped"].get<long>(), 0);
  // A row survives when both x1 of A and of B are below 1.5: (1 - 0.261)^2 = 0.546.
  EXPECT_NEAR(rows["used"].get<double>() / 8192.0, std::pow(1 - frac, 2), 0.02);

  // Where the failures lie: all failed x1 within [1.5, pi]; x2 failures spread over its range.
  const auto& fx1 = j["failures"]["by_parameter"]["x1"];
  EXPECT_GE(fx1["failed_range"][0].get<double>(), 1.5);
  EXPECT_LE(fx1["failed_range"][1].get<double>(), 3.1416);
  EXPECT_EQ(fx1["failed"][0].get<long>(), 0);
  EXPECT_GT(fx1["failed"][9].get<long>(), 0);
  const auto& fx2 = j["failures"]["by_parameter"]["x2"];
  EXPECT_LT(fx2["failed_range"][0].get<double>(), -3.0);
  EXPECT_GT(fx2["failed_range"][1].get<double>(), 3.0);
  ASSERT_FALSE(j["failures"]["reasons"].empty());
  EXPECT_NE(j["failures"]["reasons"][0]["reason"].get<std::string>().find("fail region"), std::string::npos);

  std::string domain = text;
  domain.replace(domain.find("[[model.fail_region]]"), std::string("[[model.fail_region]]\nkey = \"x1\"\nlo = 1.5\nhi = 4.0\n").size(), "");
  domain.replace(domain.find("hi = 3.141592653589793"), 22, "hi = 1.5");
  const AnalyticModel plain(ModelKind::kIshigami, {7.0, 0.1}, 0, {});
  const auto ref = run_text(domain, plain);
  EXPECT_EQ(ref["members"]["failed"].get<long>(), 0);
  for (const char* x : {"x1", "x2", "x3"}) {
    const auto& a = j["indices"]["angle_of_repose_deg@20rpm"][x];
    const auto& b = ref["indices"]["angle_of_repose_deg@20rpm"][x];
    ASSERT_TRUE(a["S1"].is_number() && a["ST"].is_number()) << x;
    EXPECT_NEAR(a["S1"].get<double>(), b["S1"].get<double>(), 0.03) << x;
    EXPECT_NEAR(a["ST"].get<double>(), b["ST"].get<double>(), 0.03) << x;
  }
  // The restricted domain changes the answer (so the comparison above is not vacuous): the
  // indices on [-pi, 1.5) differ from the full-domain ones by more than the tolerance.
  const double full_s1[] = {0.3139, 0.4424, 0.0}, full_st[] = {0.5576, 0.4424, 0.2437};
  double shift = 0;
  for (int i = 0; i < 3; ++i) {
    const auto& b = ref["indices"]["angle_of_repose_deg@20rpm"]["x" + std::to_string(i + 1)];
    shift = std::max({shift, std::abs(b["S1"].get<double>() - full_s1[i]), std::abs(b["ST"].get<double>() - full_st[i])});
  }
  EXPECT_GT(shift, 0.04);
}

// Propagation leaves failed members out of the bands, with a count.
TEST(UqFailures, PropagationCountsAndSkipsFailures) {
  std::string text = kFailing;
  text.replace(text.find("name = \"sobol\""), 14, "name = \"propagation\"");
  text.replace(text.find("samples = 8192"), 14, "samples = 4096");
  StudySpec spec = parse_study(text, "fail.toml", "");
  const auto model = make_analytic_model(spec);
  const auto j = run_text(text, *model);
  const long failed = j["members"]["failed"];
  EXPECT_NEAR(failed / 4096.0, 0.261, 0.01);
  EXPECT_EQ(j["bands"]["angle_of_repose_deg@20rpm"]["n"].get<long>(), 4096 - failed);
  ASSERT_EQ(j["angle_of_repose_bands"].size(), 1u);
  EXPECT_TRUE(j["angle_of_repose_bands"][0]["mean"].is_number());
}
