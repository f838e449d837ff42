// Reduced synthetic twin on the DRUM forward model (label "slow", excluded from CI; about 8 min on
// a loaded 2-core machine): two parameters (k_lo and the wall friction angle), two speeds (42 and
// 65 rpm), 10 mm grid, one revolution from the flat bed, cold starts. Targets are the model's
// outputs at k_lo = 0.5 s, delta = 35 deg; Ceres LM from k_lo = 0.15 s, delta = 20 deg (33 and
// 30 % of the scaled ranges away).
//
// Tolerances: delta within 2 %; k_lo within 5 %, NOT 2 %. At this fidelity the model's outputs
// carry a noise floor (angle sd 0.2-0.3 deg, profile 1-5 mm/s, present for any parameter change,
// even 1e-14 relative: experiments/twin/results/summary.md), and k_lo is the less sensitive of
// the two: the fit measured 2026-12-17 ended at k_lo = 0.4830 (-3.4 %), delta = 35.21 deg
// (+0.6 %), misfit 0.061 (below the noise floor, i.e. at a noise minimum), 57 points, 114 solves.
// BOBYQA on the same problem stops early at misfit 305 (k_lo 0.114, delta 31.7): not asserted
// here, reported in the summary. The full 4-parameter, 3-speed twin is experiments/twin/.
#include "inverse/drum_twin.hpp"

namespace drumcal::twin_test {
namespace {

TwinCase two_parameter_case() {
  TwinCase tc;
  tc.parameters = {{"models.friction.k_lo", 0.5, 0.05, 2.0, 0.15, inverse::Scale::kLog, 0.05},
                   {"wall.friction_angle_deg", 35.0, 10.0, 60.0, 20.0, inverse::Scale::kLinear, 0.02}};
  tc.speeds = {42.0, 65.0};
  tc.r_over_R = {0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9};
  tc.fidelity = {{"numerics.cell_size_m", "0.01"}, {"numerics.auto_steady", "false"},
                 {"numerics.revolutions", "1.0"}, {"numerics.average_revolutions", "0.5"}};
  tc.max_evaluations = 80;
  return tc;
}

TEST(SlowDrumTwin, CeresRecoversWallFrictionAngleWithinTwoAndKloWithinFivePercent) {
  expect_twin_recovered(two_parameter_case(), "ceres_lm");
}

}  // namespace
}  // namespace drumcal::twin_test
