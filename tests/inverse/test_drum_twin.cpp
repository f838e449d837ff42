// Fast synthetic twin on the DRUM forward model (not the analytic surrogate): one parameter (the
// wall friction angle), one speed, 10 mm grid, half a revolution from the flat bed (about 1 s per
// forward solve). Targets are the model's outputs at delta = 35 deg; Ceres LM from 20 deg (30 %
// of the range away) must recover it within 2 %. The reduced 2-parameter twin with both
// optimisers is tests/slow/test_drum_twin_slow.cpp; the full one is experiments/twin/.
#include "inverse/drum_twin.hpp"

#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "forward/fitted_scene.hpp"
#include "common/input_error.hpp"

namespace drumcal::twin_test {
namespace {

TwinCase one_parameter_case() {
  TwinCase tc;
  tc.parameters = {{"wall.friction_angle_deg", 35.0, 10.0, 60.0, 20.0, inverse::Scale::kLinear}};
  tc.speeds = {65.0};
  tc.r_over_R = {0.4, 0.5, 0.6, 0.7, 0.8, 0.9};
  tc.fidelity = {{"numerics.cell_size_m", "0.01"}, {"numerics.auto_steady", "false"},
                 {"numerics.revolutions", "0.5"}, {"numerics.average_revolutions", "0.25"}};
  tc.max_evaluations = 40;
  return tc;
}

/// The smallest fit spec the parser takes, for the [fidelity] key tests.
const std::string kMinimalSpec = R"(
[model]
name = "drum_surrogate"
[targets]
file = "t.toml"
speeds = [20]
[[parameter]]
key = "wall.specularity"
bounds = [0.001, 1.0]
start = 0.1
)";

TEST(InverseDrumTwin, FidelityWarmStartsKeyIsReadAndChecked) {
  const std::string head = kMinimalSpec;
  EXPECT_TRUE(inverse::parse_fit_spec(head, "f.toml", ".").warm_starts);  // default
  EXPECT_FALSE(inverse::parse_fit_spec(head + "[fidelity]\nwarm_starts = false\n", "f.toml", ".").warm_starts);
  try {
    inverse::parse_fit_spec(head + "[fidelity]\nwarm_starts = 0\n", "f.toml", ".");
    ADD_FAILURE() << "warm_starts = 0 accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fidelity.warm_starts"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("true or false"), std::string::npos) << e.what();
  }
}

TEST(InverseDrumTwin, CoupledFallbackOffFailsTheCaseInsteadOfMixingInTheSegregatedRoute) {
  const std::string head = kMinimalSpec;
  EXPECT_TRUE(inverse::parse_fit_spec(head, "f.toml", ".").fidelity.coupled_fallback);  // default
  EXPECT_FALSE(
      inverse::parse_fit_spec(head + "[fidelity]\ncoupled_fallback = false\n", "f.toml", ".").fidelity.coupled_fallback);
  try {
    inverse::parse_fit_spec(head + "[fidelity]\ncoupled_fallback = \"no\"\n", "f.toml", ".");
    ADD_FAILURE() << "coupled_fallback = \"no\" accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fidelity.coupled_fallback"), std::string::npos) << e.what();
  }
  // Case 06 on the coupled route at 20 mm: the wall continuation stalls (s = 0.17, about 1 s).
  const auto model = make_drum_model(std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml",
                                     {{"models.granular_temperature.model", "algebraic"},
                                      {"models.friction.blend_width", "0.01"},
                                      {"numerics.regularisation.theta_dilute_blend", "1"},
                                      {"numerics.initial_bed", "lithostatic"},
                                      {"numerics.cell_size_m", "0.02"},
                                      {"numerics.mode", "steady"},
                                      {"numerics.step", "coupled"}});
  Case c;
  c.rpm = 20;
  Fidelity strict;
  strict.coupled_fallback = false;
  const CaseResult failed = model->evaluate_case(c, strict);
  EXPECT_FALSE(failed.ok);
  EXPECT_NE(failed.reason.find("no fallback to the segregated step"), std::string::npos) << failed.reason;
  EXPECT_NE(failed.reason.find("wall continuation stalled"), std::string::npos) << failed.reason;
  const CaseResult mixed = model->evaluate_case(c, Fidelity{});
  EXPECT_NE(mixed.mode_reason.find("coupled step failed"), std::string::npos) << mixed.mode_reason;
  EXPECT_NE(mixed.mode_reason.find("segregated steady mode"), std::string::npos) << mixed.mode_reason;
}

TEST(InverseDrumTwin, FidelityColdOverridesAreReadAndApplyOnlyToColdCases) {
  const std::string spec = kMinimalSpec + R"([fidelity]
overrides = ["numerics.revolutions=0.25"]
cold_overrides = ["numerics.revolutions=0.5"]
)";
  const auto fs = inverse::parse_fit_spec(spec, "f.toml", ".");
  ASSERT_EQ(fs.fidelity.cold_overrides.size(), 1u);
  EXPECT_EQ(fs.fidelity.cold_overrides[0].first, "numerics.revolutions");
  EXPECT_EQ(fs.fidelity.cold_overrides[0].second, "0.5");

  // The drum: a cold case runs the cold length (0.5 rev at 65 rpm and dt 1e-3 s: 462 steps), a
  // case warm-started from it the shorter common length (0.25 rev).
  const auto model = twin_model();
  Fidelity f{"cold test",
             {{"numerics.cell_size_m", "0.01"}, {"numerics.auto_steady", "false"},
              {"numerics.revolutions", "0.25"}, {"numerics.average_revolutions", "0.125"}},
             {{"numerics.revolutions", "0.5"}}};
  Case c;
  c.rpm = 65.0;
  c.parameters = {{"wall.friction_angle_deg", 35.0}};
  const CaseResult cold = model->evaluate_case(c, f);
  ASSERT_TRUE(cold.ok) << cold.reason;
  c.warm_start = cold.state;
  const CaseResult warm = model->evaluate_case(c, f);
  ASSERT_TRUE(warm.ok) << warm.reason;
  EXPECT_NEAR(static_cast<double>(cold.steps), 462.0, 2.0);
  // The warm start's dt ramp (numerics.warm_start_dt_fraction, default 1/256): 8 levels of 5
  // steps (dt/256 .. dt/2) cover 5 (1 - 1/256) dt = 4.98 dt, then 227 full steps: 267 in all.
  EXPECT_NEAR(static_cast<double>(warm.steps), 267.0, 2.0);
  // Its limit, fraction 1: no ramp, the plain 231 steps of 0.25 rev.
  Fidelity no_ramp = f;
  no_ramp.overrides.push_back({"numerics.warm_start_dt_fraction", "1"});
  const CaseResult warm1 = model->evaluate_case(c, no_ramp);
  ASSERT_TRUE(warm1.ok) << warm1.reason;
  EXPECT_NEAR(static_cast<double>(warm1.steps), 231.0, 2.0);
}

TEST(InverseDrumTwin, TargetsAreBitIdenticalAtTheTruthWithColdStarts) {
  const TwinCase tc = one_parameter_case();
  const auto model = twin_model();
  Case c;
  c.rpm = 65.0;
  c.parameters = truth_point(tc);
  const CaseResult a = model->evaluate_case(c, twin_fidelity(tc));
  const CaseResult b = model->evaluate_case(c, twin_fidelity(tc));
  ASSERT_TRUE(a.ok && b.ok) << a.reason << b.reason;
  EXPECT_EQ(a.angle_of_repose_deg, b.angle_of_repose_deg);
  ASSERT_EQ(a.profile.size(), b.profile.size());
  for (size_t i = 0; i < a.profile.size(); ++i) EXPECT_EQ(a.profile[i].u_t, b.profile[i].u_t);
}

TEST(InverseDrumTwin, CeresRecoversWallFrictionAngleWithinTwoPercent) {
  expect_twin_recovered(one_parameter_case(), "ceres_lm");  // measured: 34.42 deg, -1.7 %
}

/// The fitted scene of a drum fit runs as it is and reproduces the fit's own (cold) evaluation
/// of the fitted point to the last bit: the same scene, fidelity and values reach the solver.
TEST(InverseDrumTwin, FittedSceneReproducesTheFitsEvaluation) {
  TwinCase tc = one_parameter_case();
  tc.max_evaluations = 3;
  const auto model = twin_model();
  const inverse::Targets targets = twin_targets(*model, tc);
  inverse::FitRunOptions ro;
  ro.progress = false;
  const inverse::FitSpec spec = twin_spec(tc, "ceres_lm");
  const inverse::FitResult r = inverse::run_fit(spec, targets, *model, ro);
  ASSERT_TRUE(r.best && r.best->ok) << r.message;
  const std::string dir = ::testing::TempDir() + "/fitted_drum_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/fitted.toml";
  std::ofstream(path) << fitted_scene_toml(
      std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml",
      {{"wall.collisional", "true"}, {"wall.frictional", "true"}}, spec.fidelity, spec.speeds,
      {{"wall.friction_angle_deg", std::nullopt, r.x[0]}}, "fitted", "test");
  Case c;
  c.rpm = 65.0;  // no parameters, no fidelity: the scene alone
  const CaseResult again = make_drum_model(path)->evaluate_case(c, Fidelity{});
  ASSERT_TRUE(again.ok) << again.reason;
  EXPECT_EQ(again.angle_of_repose_deg, r.best->cases[0].result->angle_of_repose_deg);
  ASSERT_EQ(again.profile.size(), r.best->cases[0].result->profile.size());
  for (size_t i = 0; i < again.profile.size(); ++i)
    EXPECT_EQ(again.profile[i].u_t, r.best->cases[0].result->profile[i].u_t);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace drumcal::twin_test
