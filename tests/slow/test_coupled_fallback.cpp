// numerics.step = "coupled" where the coupled route fails (docs/coupled-step.md "Wiring"): case 06
// at 42 rpm, 10 mm, algebraic Theta. The march reaches the no-slip steady state, the wall
// continuation stalls (measured at s = 0.787), and the run goes on with the segregated steady mode
// (here cut short: 20 KINSOL iterations, then one revolution of transient averaging), reporting
// the coupled failure in result.json. About a minute on one core.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "../support/cli_run.hpp"

namespace fs = std::filesystem;
using test_support::run_cli;
using test_support::slurp;
using test_support::temp_dir;

TEST(CoupledFallback, AStalledContinuationFallsBackToTheSegregatedSteadyModeAndSaysSo) {
  const fs::path dir = temp_dir("coupled_fallback", "rpm42");
  const auto r = run_cli(
      " run experiments/study/case06.toml --quiet --set models.granular_temperature.model=algebraic"
      " --set models.friction.blend_width=0.01 --set numerics.regularisation.theta_dilute_blend=1"
      " --set numerics.initial_bed=lithostatic --set numerics.cell_size_m=0.01 --set numerics.mode=steady"
      " --set numerics.step=coupled --set operation.rpm=42 --set numerics.max_steady_iterations=20"
      " --set numerics.revolutions=1 --set numerics.average_revolutions=0.5 --set outputs.png=false"
      " --set outputs.vtk=false --out " + (dir / "out").string(),
      dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(slurp(dir / "out" / "result.json"));
  const std::string why = j["mode_reason"].get<std::string>();
  std::printf("[coupled fallback] mode %s, angle %s: %s\n", j["mode"].get<std::string>().c_str(),
              j["angle_of_repose_deg"].dump().c_str(), why.c_str());
  EXPECT_EQ(j["status"], "ok");
  const nlohmann::json& c = j["coupled_step"];
  EXPECT_FALSE(c["converged"].get<bool>());
  EXPECT_TRUE(c["scaled_residual"].is_null());
  EXPECT_NE(c["reason"].get<std::string>().find("wall continuation stalled"), std::string::npos);
  EXPECT_GT(c["march_steps"].get<long>(), 0);
  EXPECT_EQ(why.rfind("coupled step failed (", 0), 0u) << why;
  EXPECT_NE(why.find("segregated steady mode: "), std::string::npos) << why;
  EXPECT_TRUE(j["angle_of_repose_deg"].is_number());
  fs::remove_all(dir);
}
