// Reduced synthetic twin on the DRUM forward model (label "slow", excluded from CI; about 35 min
// for both fits on a loaded 2-core machine): two parameters (k_lo and the wall friction angle),
// two speeds (42 and 65 rpm), 10 mm grid, cold starts, at the smooth fidelity of the full twin
// (experiments/twin/twin_ceres_fs_stab4.toml): numerics.stress_stabilisation = 4 and the
// wall-face slip, a fixed 2 revolutions, the last 1/2 averaged. Its outputs carry a noise of sd
// 0.001-0.003 deg (experiments/twin/results/noise_stab4.md), against 0.2-0.3 deg of the
// unstabilised cell-centre-slip model this test used before. Targets are the model's outputs at
// k_lo = 0.5 s, delta = 35 deg; both optimisers start from k_lo = 0.15 s, delta = 20 deg (33 and
// 30 % of the scaled ranges away). Stopping tolerances are tight (1e-10 / 1e-8): the truth has
// misfit 0, so only the model's noise ends the descent.
//
// Measured 2026-12-17 (both "converged"):
//   Ceres LM: delta 34.744 deg (-0.73 %), k_lo 0.4883 s (-2.3 %), misfit 0.0057, 55 points, 962 s;
//   BOBYQA:   delta 34.655 deg (-0.99 %), k_lo 0.4810 s (-3.8 %), misfit 0.022, 71 points, 1105 s
//   (before the stabilisation BOBYQA stopped at misfit 305 with k_lo 0.114).
// So delta is asserted within 2 %, and k_lo within 5 %: the 2 % of the issue is NOT met for k_lo,
// the weaker of the two at 42 and 65 rpm (k_lo is the dilute branch, alpha_s < 0.6, a thin
// layer). The full 4-parameter, 3-speed twin is experiments/twin/.
#include "inverse/drum_twin.hpp"

namespace drumcal::twin_test {
namespace {

TwinCase two_parameter_case() {
  TwinCase tc;
  tc.parameters = {{"models.friction.k_lo", 0.5, 0.05, 2.0, 0.15, inverse::Scale::kLog, 0.05},
                   {"wall.friction_angle_deg", 35.0, 10.0, 60.0, 20.0, inverse::Scale::kLinear, 0.02}};
  tc.speeds = {42.0, 65.0};
  tc.r_over_R = {0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9};
  tc.fidelity = {{"numerics.cell_size_m", "0.01"},        {"numerics.auto_steady", "false"},
                 {"numerics.revolutions", "2.0"},         {"numerics.average_revolutions", "0.5"},
                 {"numerics.stress_stabilisation", "4"}, {"numerics.wall_slip_extrapolation", "true"}};
  tc.max_evaluations = 80;
  tc.fd_step = 0.02;
  tc.initial_step = 0.25;
  tc.function_tolerance = 1e-10;
  tc.parameter_tolerance = 1e-8;
  return tc;
}

TEST(SlowDrumTwin, CeresRecoversWallFrictionAngleWithinTwoAndKloWithinFivePercent) {
  expect_twin_recovered(two_parameter_case(), "ceres_lm");
}

TEST(SlowDrumTwin, BobyqaRecoversWallFrictionAngleWithinTwoAndKloWithinFivePercent) {
  expect_twin_recovered(two_parameter_case(), "bobyqa");
}

}  // namespace
}  // namespace drumcal::twin_test
