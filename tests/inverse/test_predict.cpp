// `drumcal predict` end to end on the speed_polynomial analytic test model: a straight line
// c0 + c1 rpm fitted to three angles of sigma 0.5 deg has the Gauss-Newton covariance
// sigma^2 (X^T X)^-1 (X = [1, rpm]), so the band of the predicted angle at any speed R has the
// known standard deviation sigma sqrt([1 R] (X^T X)^-1 [1 R]^T). Also: a parameter fitted per
// speed is refused at a speed it was not fitted at, and a drum fit's [speed_dependent] table
// decides which speeds its fitted scene can run at, before anything runs or is written.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

#include "support/cli_run.hpp"
#include "support/parabola_targets.hpp"

namespace fs = std::filesystem;

namespace {

using test_support::CliRun;
using test_support::run_cli;
using test_support::slurp;

fs::path temp_dir(const std::string& name) { return test_support::temp_dir("predict", name); }

const std::string kBin = DRUMCAL_BINARY;
const std::string kRoot = DRUMCAL_SOURCE_ROOT;


void write(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }

const std::string kTargets = test_support::parabola_targets(false);

std::string spec(bool c0_per_speed) {
  return std::string(R"(
title = "line in rpm"
[model]
name = "speed_polynomial"
[targets]
file = "targets.toml"
speeds = [20, 40, 60]
[weights]
profile = 0.0
[[parameter]]
key = "poly.c0"
bounds = [-100, 100]
start = 10
)") + (c0_per_speed ? "per_speed = true\n" : "") + R"(
[[parameter]]
key = "poly.c1"
bounds = [-5, 5]
start = 0.1
[optimizer]
max_evaluations = 200
function_tolerance = 1e-14
parameter_tolerance = 1e-12
gradient_tolerance = 1e-14
fd_step = 1e-4
)";
}

/// `drumcal fit` of spec(c0_per_speed) to kTargets, in d, into d/fit.
CliRun fit_line(const fs::path& d, bool c0_per_speed) {
  write(d / "targets.toml", kTargets);
  write(d / "spec.toml", spec(c0_per_speed));
  return run_cli("fit \"" + (d / "spec.toml").string() + "\" --out \"" + (d / "fit").string() + "\" --quiet", d);
}

}  // namespace

TEST(Predict, LineBandHasTheKnownStandardDeviation) {
  const fs::path d = temp_dir("line");
  CliRun r = fit_line(d, false);
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  const auto fit = nlohmann::json::parse(slurp(d / "fit" / "fit.json"));
  const double c0 = fit["parameters"][0]["value"], c1 = fit["parameters"][1]["value"];
  r = run_cli("predict \"" + (d / "fit").string() + "\" --rpm 10 30 80 --members 4000 --seed 3 --quiet", d);
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  EXPECT_TRUE(fs::exists(d / "fit" / "predict" / "predict.csv"));
  for (const auto& e : fs::directory_iterator(d / "fit"))  // no temporary folder left behind
    EXPECT_EQ(e.path().filename().string().find("predict."), std::string::npos) << e.path();
  const auto p = nlohmann::json::parse(slurp(d / "fit" / "predict" / "predict.json"));
  ASSERT_TRUE(p.contains("provenance"));  // the block every output carries (test_provenance.cpp)
  EXPECT_EQ(p["provenance"]["command_line"][1], "predict");
  EXPECT_EQ(p["provenance"]["inputs"]["fit_json_sha256"].get<std::string>().size(), 64u);
  Eigen::Matrix<double, 3, 2> X;
  X << 1, 20, 1, 40, 1, 60;
  const Eigen::Matrix2d C = 0.25 * (X.transpose() * X).inverse();
  ASSERT_EQ(p["speeds"].size(), 3u);
  for (const auto& s : p["speeds"]) {
    const double R = s["rpm"];
    const Eigen::Vector2d v(1.0, R);
    const double sd = std::sqrt(v.dot(C * v));
    const auto& a = s["angle_of_repose_deg"];
    EXPECT_NEAR(a["nominal"].get<double>(), c0 + c1 * R, 1e-9) << R;
    EXPECT_NEAR(a["mean"].get<double>(), c0 + c1 * R, 0.05 * sd) << R;
    EXPECT_NEAR(a["std"].get<double>(), sd, 0.05 * sd) << R;
    EXPECT_NEAR(a["q05"].get<double>(), c0 + c1 * R - 1.6449 * sd, 0.1 * sd) << R;
    EXPECT_NEAR(a["q95"].get<double>(), c0 + c1 * R + 1.6449 * sd, 0.1 * sd) << R;
    EXPECT_EQ(s["members_ok"].get<long>(), 4000);
    EXPECT_EQ(s["members_failed"].get<long>(), 0);
    // Active layer: poly.h is not fitted, so every member has its fixed 10 mm.
    EXPECT_EQ(s["active_layer_m"]["q95"].get<double>(), 0.01);
  }
  // The same seed gives the same draws.
  const std::string first = slurp(d / "fit" / "predict" / "predict.csv");
  r = run_cli("predict \"" + (d / "fit").string() + "\" --rpm 10 30 80 --members 4000 --seed 3 --quiet", d);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(slurp(d / "fit" / "predict" / "predict.csv"), first);
  fs::remove_all(d);
}

TEST(Predict, PerSpeedParameterIsRefusedAtAnotherSpeed) {
  const fs::path d = temp_dir("perspeed");
  CliRun r = fit_line(d, true);
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  r = run_cli("predict \"" + (d / "fit").string() + "\" --rpm 30 --members 0", d);
  EXPECT_EQ(r.status, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("'poly.c0' was fitted per speed (at 20.0, 40.0, 60.0 rpm)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--rpm 30.0 has no value"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "fit" / "predict"));
  // At a fitted speed the per-speed value of that speed is used (fitted exactly: 3 c0 for 3 angles).
  r = run_cli("predict \"" + (d / "fit").string() + "\" --rpm 40 --members 0 --quiet", d);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto p = nlohmann::json::parse(slurp(d / "fit" / "predict" / "predict.json"));
  EXPECT_NEAR(p["speeds"][0]["angle_of_repose_deg"]["nominal"].get<double>(), 36.0, 1e-6);
  fs::remove_all(d);
}

TEST(Predict, DrumFittedSceneTableDecidesTheSpeeds) {
  // A drum fit folder by hand: case 05's fitted scene (its table lists 20, 42, 65 rpm) and a
  // fit.json with one shared parameter. Nothing runs: each request is refused first.
  const fs::path d = temp_dir("drum");
  fs::create_directories(d / "fit");
  write(d / "fit" / "fit.json", R"({"model": "drum", "model_kind": "drum", "title": "t",
    "parameters": [{"name": "wall.friction_angle_deg", "rpm": null, "value": 30.0, "bounds": [10, 60]}],
    "covariance": [[1.0]], "targets": {"speeds": [20, 42, 65]}})");
  fs::copy_file(kRoot + "/experiments/study/case05.toml", d / "case05.toml");
  std::string scene = "base = \"" + kRoot + "/experiments/study/case05.toml\"\n";
  write(d / "fit" / "fitted.toml", scene);
  CliRun r = run_cli("predict \"" + (d / "fit").string() + "\" --rpm 30 --members 2", d);
  EXPECT_EQ(r.status, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("--rpm: key 'operation.rpm': 30.0 rpm is not one of the speeds"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("case05.toml:"), std::string::npos) << r.err;  // where the table is
  EXPECT_NE(r.err.find("interpolate = \"linear\""), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "fit" / "predict"));
  write(d / "fit" / "fitted.toml", scene + "[speed_dependent]\ninterpolate = \"linear\"\n");
  r = run_cli("predict \"" + (d / "fit").string() + "\" --rpm 30 80 --members 2", d);
  EXPECT_EQ(r.status, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("80.0 rpm is outside the speeds"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "fit" / "predict"));
  r = run_cli("predict \"" + (d / "fit").string() + "\" --rpm 30 --set numerics.cell_size_m=2", d);
  EXPECT_EQ(r.status, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("numerics.cell_size_m"), std::string::npos) << r.err;
  fs::remove_all(d);
}
