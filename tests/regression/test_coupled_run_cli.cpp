// `drumcal run` with numerics.step = "coupled" (docs/coupled-step.md "Wiring"): case 06 at 20 rpm,
// 10 mm, algebraic Theta, steady mode. Cold: march at the no-slip wall and continuation to case
// 06's wall; the steady state is a zero of F to 1e-8 (measured 1.7e-11, angle 38.62 deg, the
// slow test CoupledPartFilled's figure). Warm: --from that folder after a 5 % change of the
// wall friction angle takes steady Newton only. Bad input: exit status 2 naming the key.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "../support/cli_run.hpp"

namespace fs = std::filesystem;
using test_support::run_cli;
using test_support::slurp;
using test_support::temp_dir;

namespace {
const std::string kCoupled =
    " run experiments/study/case06.toml --quiet --set models.granular_temperature.model=algebraic"
    " --set models.friction.blend_width=0.01 --set numerics.regularisation.theta_dilute_blend=1"
    " --set numerics.initial_bed=lithostatic --set numerics.cell_size_m=0.01 --set numerics.mode=steady"
    " --set numerics.step=coupled --set outputs.png=false --set outputs.vtk=false";

nlohmann::json result_of(const fs::path& dir) { return nlohmann::json::parse(slurp(dir / "result.json")); }
}  // namespace

TEST(CoupledRunCli, ColdRunIsSteadyAndAWarmStartTakesNewtonOnly) {
  const fs::path dir = temp_dir("coupled_run", "cold_warm");
  const fs::path cold = dir / "cold", warm = dir / "warm";
  const auto rc = run_cli(kCoupled + " --out " + cold.string(), dir);
  ASSERT_EQ(rc.status, 0) << rc.err;
  const nlohmann::json c = result_of(cold);
  std::printf("[coupled run] cold: %s\n", c["mode_reason"].get<std::string>().c_str());
  EXPECT_EQ(c["status"], "ok");
  EXPECT_EQ(c["mode"], "steady");
  ASSERT_TRUE(c["angle_of_repose_deg"].is_number());
  EXPECT_TRUE(std::isfinite(c["angle_of_repose_deg"].get<double>()));
  const nlohmann::json& cs = c["coupled_step"];
  EXPECT_TRUE(cs["converged"].get<bool>());
  EXPECT_EQ(cs["route"], "march + wall continuation");
  ASSERT_TRUE(cs["scaled_residual"].is_number());
  EXPECT_LE(cs["scaled_residual"].get<double>(), 1e-8);
  EXPECT_GT(cs["march_steps"].get<long>(), 0);
  EXPECT_GT(cs["continuation_steps"].get<long>(), 0);
  EXPECT_GT(cs["jacobian_s"].get<double>(), 0.0);
  EXPECT_GT(cs["factorisation_s"].get<double>(), 0.0);
  EXPECT_EQ(cs["gas_phase"], "left out by the coupled step");
  EXPECT_NE(c["mode_reason"].get<std::string>().find("gas phase left out by the coupled step"), std::string::npos);
  EXPECT_EQ(c["steps"], cs["newton_iterations"]);
  // numerics.coupled_jacobian_reuse (default 10): one Jacobian serves several linear solves.
  EXPECT_GT(cs["jacobian_evaluations"].get<long>(), 0);
  EXPECT_LT(cs["jacobian_evaluations"].get<long>(), cs["newton_iterations"].get<long>());
  EXPECT_TRUE(fs::exists(cold / "state.json"));

  const auto rw = run_cli(kCoupled + " --set wall.friction_angle_deg=31.5 --from " + cold.string() +
                              " --derivatives models.friction.k_lo,wall.friction_angle_deg --derivatives gas.viscosity_pas"
                              " --out " + warm.string(), dir);
  ASSERT_EQ(rw.status, 0) << rw.err;
  const nlohmann::json w = result_of(warm);
  std::printf("[coupled run] warm after wall.friction_angle_deg 30 -> 31.5: %s\n",
              w["mode_reason"].get<std::string>().c_str());
  EXPECT_EQ(w["mode"], "steady");
  const nlohmann::json& ws = w["coupled_step"];
  EXPECT_EQ(ws["route"], "warm Newton");
  EXPECT_LE(ws["scaled_residual"].get<double>(), 1e-8);
  EXPECT_EQ(ws["march_steps"], 0);
  EXPECT_GT(ws["newton_iterations"].get<long>(), 0);  // the parameter change moved the steady state
  EXPECT_LT(ws["newton_iterations"].get<long>(), cs["newton_iterations"].get<long>());
  // A wall friction angle 5 % up moves the bed angle, but by less than a degree.
  const double da = w["angle_of_repose_deg"].get<double>() - c["angle_of_repose_deg"].get<double>();
  EXPECT_GT(std::abs(da), 0.0);
  EXPECT_LT(std::abs(da), 1.0);
  // --derivatives (comma-separated and repeated): the steady sensitivities in result.json, the
  // solve's Jacobian reused; a key outside the coupled residual has null entries and says so.
  const nlohmann::json& d = w["derivatives"];
  ASSERT_TRUE(d["ok"].get<bool>()) << d.dump(1);
  EXPECT_EQ(d["keys"], nlohmann::json({"models.friction.k_lo", "wall.friction_angle_deg", "gas.viscosity_pas"}));
  EXPECT_EQ(d["key_status"][2], "not in the coupled residual: no derivative");
  EXPECT_EQ(d["linearisation"].get<std::string>().rfind("the solve's Jacobian", 0), 0u) << d["linearisation"];
  const nlohmann::json& da_dp = d["angle_of_repose_deg"]["d_by_key"];
  EXPECT_GT(da_dp[0].get<double>(), 0.0);  // a larger k_lo lifts the bed (24 deg/s at 30 deg)
  EXPECT_TRUE(da_dp[2].is_null());
  // d angle / d delta against the two runs' difference: the secant over 1.5 deg, within 20 %.
  EXPECT_NEAR(da_dp[1].get<double>(), da / 1.5, 0.2 * std::abs(da / 1.5));
  EXPECT_EQ(d["profile_u_t"].size(), w["profile"].size() - std::count_if(w["profile"].begin(), w["profile"].end(),
                                                                      [](const nlohmann::json& p) { return !p["valid"].get<bool>(); }));
  EXPECT_NE(rw.out.find("derivatives ("), std::string::npos) << rw.out;
  fs::remove_all(dir);
}

TEST(CoupledRunCli, TransportedThetaExitsTwoNamingTheKeyBeforeAnyOutput) {
  const fs::path dir = temp_dir("coupled_run", "transport");
  const auto r = run_cli(
      " run experiments/study/case06.toml --quiet --set numerics.cell_size_m=0.01 --set numerics.mode=steady"
      " --set numerics.step=coupled --set models.granular_temperature.model=transport --out " +
          (dir / "out").string(),
      dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("drumcal: error: --set models.granular_temperature.model=transport: key "
                       "'models.granular_temperature.model'"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("(allowed with numerics.step = \"coupled\": algebraic)"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out"));
  fs::remove_all(dir);
}

TEST(CoupledRunCli, CoupledStepInTransientModeExitsTwo) {
  const fs::path dir = temp_dir("coupled_run", "transient");
  const auto r = run_cli(" run experiments/study/case06.toml --quiet --set models.granular_temperature.model=algebraic"
                         " --set numerics.step=coupled --out " + (dir / "out").string(), dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("key 'numerics.step'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("needs numerics.mode = \"steady\""), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out"));
  fs::remove_all(dir);
}

TEST(CoupledRunCli, DerivativesOfANonFloatKeyOrOfATransientRun) {
  const fs::path dir = temp_dir("coupled_run", "derivatives");
  auto r = run_cli(kCoupled + " --derivatives numerics.step --out " + (dir / "a").string(), dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--derivatives: 'numerics.step' is of type enum; derivatives need a float key"), std::string::npos) << r.err;
  r = run_cli(kCoupled + " --derivatives models.friction.kk_lo --out " + (dir / "a").string(), dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("did you mean 'models.friction.k_lo'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "a"));
  // A transient run has no derivatives and says why in result.json.
  r = run_cli(" run experiments/study/case06.toml --quiet --set numerics.cell_size_m=0.02 --set numerics.revolutions=0.05"
              " --set numerics.average_revolutions=0.05 --set outputs.png=false --set outputs.vtk=false"
              " --derivatives wall.specularity --out " + (dir / "t").string(), dir);
  ASSERT_TRUE(fs::exists(dir / "t" / "result.json")) << r.err;
  const nlohmann::json d = result_of(dir / "t")["derivatives"];
  EXPECT_FALSE(d["ok"].get<bool>());
  EXPECT_NE(d["reason"].get<std::string>().find("exact derivatives need a coupled steady state"), std::string::npos)
      << d.dump(1);
  fs::remove_all(dir);
}

TEST(CoupledRunCli, UnknownStepListsTheAllowedNames) {
  const fs::path dir = temp_dir("coupled_run", "unknown");
  const auto r = run_cli(" run experiments/study/case06.toml --quiet --set numerics.step=newton --out " +
                             (dir / "out").string(), dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("key 'numerics.step': unknown name 'newton' (allowed: segregated, coupled)"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(dir / "out"));
  fs::remove_all(dir);
}
