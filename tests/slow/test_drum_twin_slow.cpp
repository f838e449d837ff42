// Reduced synthetic twin on the DRUM forward model (label "slow", excluded from CI; about 22 min
// for both fits on a loaded 2-core machine): two parameters (k_lo and the wall friction angle),
// two speeds (42 and 65 rpm), 10 mm grid, cold starts, at the smooth fidelity of the full twin
// (experiments/twin/twin_ceres_blend.toml): numerics.stress_stabilisation = 4, the wall-face
// slip, a fixed 2 revolutions with the last 1/2 averaged, and the two k branches blended
// (models.friction.blend_width = 0.01, a tanh of half-width 0.01 in alpha_s). Targets are the
// model's outputs at k_lo = 0.5 s, delta = 35 deg; both optimisers start from k_lo = 0.15 s,
// delta = 20 deg (33 and 30 % of the scaled ranges away). Stopping tolerances are tight
// (1e-10 / 1e-8): the truth has misfit 0, so only the model's noise ends the descent.
//
// Why the blend: with the sharp step at alpha_split = 0.6 the bed is bistable. Its alpha_s (0.59
// to 0.602) straddles the split, and at 65 rpm the angle sits on one of two branches 0.75 deg
// apart that a 0.01 deg change of delta, or one unit in the last place, switches
// (experiments/twin/results/line_scan/README.md). The misfit then has steps of about 0.05, more
// than a 2 % error in k_lo costs (0.03). Without the blend, session 5 measured Ceres at
// k_lo -2.3 % and BOBYQA at -3.8 %, so the test asserted 5 % for k_lo.
//
// Measured 2026-12-17 with the blend (build fc4970a+, 1 thread beside a 2-thread fit):
//   Ceres LM: k_lo 0.500003 s (+7e-6), delta 35.0001 deg (+3e-6), misfit 2.2e-8, 68 points, 625 s
//             (stopped by the 80-point budget);
//   BOBYQA:   k_lo 0.491729 s (-1.65 %), delta 35.1908 deg (+0.55 %), misfit 0.066, 55 points,
//             665 s ("converged").
// Both within 2 %, which is what the test asserts for both parameters (the bar). BOBYQA's
// k_lo is the closer call: 1.65 % against 2 %.
#include "inverse/drum_twin.hpp"

namespace drumcal::twin_test {
namespace {

TwinCase two_parameter_case() {
  TwinCase tc;
  tc.parameters = {{"models.friction.k_lo", 0.5, 0.05, 2.0, 0.15, inverse::Scale::kLog, 0.02},
                   {"wall.friction_angle_deg", 35.0, 10.0, 60.0, 20.0, inverse::Scale::kLinear, 0.02}};
  tc.speeds = {42.0, 65.0};
  tc.r_over_R = {0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9};
  tc.fidelity = {{"numerics.cell_size_m", "0.01"},        {"numerics.auto_steady", "false"},
                 {"numerics.revolutions", "2.0"},         {"numerics.average_revolutions", "0.5"},
                 {"numerics.stress_stabilisation", "4"}, {"numerics.wall_slip_extrapolation", "true"},
                 {"models.friction.blend_width", "0.01"}};
  tc.max_evaluations = 80;
  tc.fd_step = 0.02;
  tc.initial_step = 0.25;
  tc.function_tolerance = 1e-10;
  tc.parameter_tolerance = 1e-8;
  return tc;
}

TEST(SlowDrumTwin, CeresRecoversKloAndWallFrictionAngleWithinTwoPercent) {
  expect_twin_recovered(two_parameter_case(), "ceres_lm");
}

TEST(SlowDrumTwin, BobyqaRecoversKloAndWallFrictionAngleWithinTwoPercent) {
  expect_twin_recovered(two_parameter_case(), "bobyqa");
}

}  // namespace
}  // namespace drumcal::twin_test
