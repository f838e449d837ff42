// Sobol indices against the closed forms of the Ishigami and Sobol G functions.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>
#include <vector>
#include <string>

#include "benchmark_models.hpp"
#include "estimators.hpp"
#include "support/ishigami_study.hpp"
#include "uq_test_util.hpp"

using namespace drumcal::uq;
using drumcal::uq::testing::ishigami_indices;
using drumcal::uq::testing::run_text;
using drumcal::uq::testing::sobol_g_indices;

namespace {

const std::string kIshigami = R"(
[model]
name = "ishigami"
a = 7.0
b = 0.1
)" + test_support::kIshigamiInputs + R"([method]
name = "sobol"
samples = SAMPLES
seed = 7
sequence = "SEQ"
bootstrap = 300
)";

std::string ishigami_text(long n, const std::string& seq) {
  std::string s = kIshigami;
  s.replace(s.find("SAMPLES"), 7, std::to_string(n));
  s.replace(s.find("SEQ"), 3, seq);
  return s;
}

AnalyticModel ishigami_model() { return AnalyticModel(ModelKind::kIshigami, {7.0, 0.1}, 0, {}); }

}  // namespace

TEST(UqSobol, IshigamiClosedFormMatchesPublishedValues) {
  const auto ref = ishigami_indices(7, 0.1);
  const double s1[] = {0.3139, 0.4424, 0.0}, st[] = {0.5576, 0.4424, 0.2437};
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(ref.s1[i], s1[i], 1e-4);
    EXPECT_NEAR(ref.st[i], st[i], 1e-4);
  }
}

// N = 8192 Saltelli rows (40960 evaluations) of the unscrambled Sobol design: every index within
// 0.01 of the exact value and the exact value inside the 95 % bootstrap interval.
TEST(UqSobol, IshigamiIndicesWithinBootstrapIntervals) {
  const auto model = ishigami_model();
  const auto j = run_text(ishigami_text(8192, "sobol"), model);
  const auto ref = ishigami_indices(7, 0.1);
  const auto& idx = j["indices"]["angle_of_repose_deg@20rpm"];
  for (int i = 0; i < 3; ++i) {
    const auto& p = idx["x" + std::to_string(i + 1)];
    const double s1 = p["S1"], st = p["ST"];
    SCOPED_TRACE("x" + std::to_string(i + 1) + " S1 " + std::to_string(s1) + " ST " + std::to_string(st));
    EXPECT_NEAR(s1, ref.s1[i], 0.01);
    EXPECT_NEAR(st, ref.st[i], 0.01);
    EXPECT_LE(p["S1_ci"][0].get<double>(), ref.s1[i]);
    EXPECT_GE(p["S1_ci"][1].get<double>(), ref.s1[i]);
    EXPECT_LE(p["ST_ci"][0].get<double>(), ref.st[i]);
    EXPECT_GE(p["ST_ci"][1].get<double>(), ref.st[i]);
    // The intervals are informative, not arbitrarily wide.
    EXPECT_LT(p["S1_ci"][1].get<double>() - p["S1_ci"][0].get<double>(), 0.1);
  }
  EXPECT_EQ(j["members"]["total"].get<long>(), 8192 * 5);
  EXPECT_EQ(j["members"]["failed"].get<long>(), 0);
  // Variance of the Ishigami function: a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2 = 13.8446.
  EXPECT_NEAR(j["index_rows"]["angle_of_repose_deg@20rpm"]["variance"].get<double>(), 13.8446, 0.1);
}

TEST(UqSobol, ConvergenceUsesNestedSubsetsAndImproves) {
  const auto model = ishigami_model();
  const auto j = run_text(ishigami_text(4096, "sobol"), model);
  const auto ref = ishigami_indices(7, 0.1);
  const auto& conv = j["convergence"]["angle_of_repose_deg@20rpm"];
  ASSERT_EQ(conv.size(), 4u);
  EXPECT_EQ(conv[0]["rows"].get<long>(), 512);
  EXPECT_EQ(conv[3]["rows"].get<long>(), 4096);
  auto err = [&](const nlohmann::json& level) {
    double e = 0;
    for (int i = 0; i < 3; ++i) {
      const auto& p = level["indices"]["x" + std::to_string(i + 1)];
      e = std::max({e, std::abs(p["S1"].get<double>() - ref.s1[i]), std::abs(p["ST"].get<double>() - ref.st[i])});
    }
    return e;
  };
  EXPECT_LT(err(conv[3]), err(conv[0]));
  // The last level is the full estimate.
  EXPECT_EQ(conv[3]["indices"], j["indices"]["angle_of_repose_deg@20rpm"]);
}

// Random designs converge more slowly: N = 8192 rows, absolute tolerance 0.05.
TEST(UqSobol, IshigamiWithLatinHypercubeAndMonteCarlo) {
  const auto model = ishigami_model();
  const auto ref = ishigami_indices(7, 0.1);
  for (const char* seq : {"lhs", "mc"}) {
    const auto j = run_text(ishigami_text(8192, seq), model);
    for (int i = 0; i < 3; ++i) {
      const auto& p = j["indices"]["angle_of_repose_deg@20rpm"]["x" + std::to_string(i + 1)];
      EXPECT_NEAR(p["S1"].get<double>(), ref.s1[i], 0.05) << seq;
      EXPECT_NEAR(p["ST"].get<double>(), ref.st[i], 0.05) << seq;
    }
  }
}

// Sobol G with a = (0, 1, 4.5, 9, 99, 99): N = 8192 rows, tolerance 0.01, inside the intervals.
TEST(UqSobol, SobolGIndices) {
  const std::vector<double> a = {0, 1, 4.5, 9, 99, 99};
  std::string text = R"(
[model]
name = "sobol_g"
a = [0, 1, 4.5, 9, 99, 99]
[outputs]
speeds_rpm = [42]
[method]
name = "sobol"
samples = 8192
seed = 3
scramble = "owen"
bootstrap = 300
)";
  for (int i = 1; i <= 6; ++i)
    text += "[[parameter]]\nkey = \"x" + std::to_string(i) + "\"\ndistribution = \"uniform\"\nlo = 0\nhi = 1\n";
  const AnalyticModel model(ModelKind::kSobolG, a, 0, {});
  const auto j = run_text(text, model);
  const auto ref = sobol_g_indices(a);
  for (int i = 0; i < 6; ++i) {
    const auto& p = j["indices"]["angle_of_repose_deg@42rpm"]["x" + std::to_string(i + 1)];
    SCOPED_TRACE("x" + std::to_string(i + 1));
    EXPECT_NEAR(p["S1"].get<double>(), ref.s1[i], 0.01);
    EXPECT_NEAR(p["ST"].get<double>(), ref.st[i], 0.01);
    EXPECT_LE(p["S1_ci"][0].get<double>(), ref.s1[i] + 1e-12);
    EXPECT_GE(p["S1_ci"][1].get<double>(), ref.s1[i] - 1e-12);
    EXPECT_LE(p["ST_ci"][0].get<double>(), ref.st[i] + 1e-12);
    EXPECT_GE(p["ST_ci"][1].get<double>(), ref.st[i] - 1e-12);
  }
}

TEST(UqSobol, SameSeedSameIndicesDifferentSeedDifferentIntervals) {
  const auto model = ishigami_model();
  const auto a = run_text(ishigami_text(512, "mc"), model);
  const auto b = run_text(ishigami_text(512, "mc"), model);
  EXPECT_EQ(a["indices"].dump(), b["indices"].dump());
  std::string other = ishigami_text(512, "mc");
  other.replace(other.find("seed = 7"), 8, "seed = 8");
  const auto c = run_text(other, model);
  EXPECT_NE(a["indices"].dump(), c["indices"].dump());
}

// The shipped example runs as written (with fewer samples) and gets the right answer.
TEST(UqSobol, ShippedIshigamiExample) {
  StudySpec spec = load_study(std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/studies/ishigami.toml");
  EXPECT_EQ(spec.model, ModelKind::kIshigami);
  spec.samples = 2048;
  const auto model = make_analytic_model(spec);
  Study study(spec, resolve_inputs(spec, model->parameter_keys()));
  const auto j = nlohmann::json::parse(run_study_in_process(study, *model, 2));
  const auto ref = ishigami_indices(7, 0.1);
  const auto& idx = j["indices"].begin().value();
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(idx["x" + std::to_string(i + 1)]["S1"].get<double>(), ref.s1[i], 0.03);
    EXPECT_NEAR(idx["x" + std::to_string(i + 1)]["ST"].get<double>(), ref.st[i], 0.03);
  }
}

TEST(UqSobol, IndicesAndIntervalsDoNotDependOnTheOutputsMean) {
  // Known answer: Sobol indices are invariant under f -> f + c. With an uncentred Saltelli-2010
  // S1 the bootstrap intervals grew with c (variance ~ 2 c^2 / (N V)); the estimator centres f_B.
  // Ishigami on a plain Monte Carlo design of N = 64 rows, c = 0 and c = 1000 (mean / sd ~ 270).
  const int n = 64, k = 3;
  std::mt19937_64 rng(7);
  const double pi = std::acos(-1.0);
  std::uniform_real_distribution<double> u(-pi, pi);
  auto ishigami = [](double x1, double x2, double x3) {
    return std::sin(x1) + 7.0 * std::sin(x2) * std::sin(x2) + 0.1 * std::pow(x3, 4) * std::sin(x1);
  };
  std::vector<std::array<double, 3>> A(n), B(n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < k; ++i) {
      A[j][i] = u(rng);
      B[j][i] = u(rng);
    }
  auto estimate = [&](double c) {
    std::vector<double> fa(n), fb(n);
    std::vector<std::vector<double>> fab(k, std::vector<double>(n));
    for (int j = 0; j < n; ++j) {
      fa[j] = ishigami(A[j][0], A[j][1], A[j][2]) + c;
      fb[j] = ishigami(B[j][0], B[j][1], B[j][2]) + c;
      for (int i = 0; i < k; ++i) {
        auto x = A[j];
        x[i] = B[j][i];
        fab[i][j] = ishigami(x[0], x[1], x[2]) + c;
      }
    }
    return drumcal::uq::sobol_indices(fa, fb, fab, 200, 11);
  };
  const auto e0 = estimate(0.0), e1 = estimate(1000.0);
  for (int i = 0; i < k; ++i) {
    SCOPED_TRACE("x" + std::to_string(i + 1));
    // equal up to the round-off of values near 1000 (relative 1e-13 of c^2 / V ~ 1e5)
    EXPECT_NEAR(e1.indices[i].s1, e0.indices[i].s1, 1e-6);
    EXPECT_NEAR(e1.indices[i].s1_lo, e0.indices[i].s1_lo, 1e-6);
    EXPECT_NEAR(e1.indices[i].s1_hi, e0.indices[i].s1_hi, 1e-6);
    EXPECT_NEAR(e1.indices[i].st, e0.indices[i].st, 1e-6);
    // and the interval is that of a 64-row estimate, not one widened by the mean
    EXPECT_LT(e1.indices[i].s1_hi - e1.indices[i].s1_lo, 1.5);
  }
}
