// Steady mode (issue 4, core/steady_solver.hpp): KINSOL on the step's pseudo-time map, its
// convergence test on the map's own residual, and the fallback to transient averaging where no
// steady state is found. On the study's drum the map keeps a per-step residual floor (~0.1 of
// omega R in the dense bed at dt = 1e-3 s, README "Steady mode"), so a tight tolerance falls
// back and a loose one converges: both paths are checked here on the 10 mm grid, and that the
// two smoothings of the map (Theta blend, stress stabilisation) lower that floor.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "core/run_output.hpp"
#include "core/simulation.hpp"
#include "fidelity/ladder.hpp"
#include "scene/scene_io.hpp"

using namespace drumcal;

namespace {
Scene coarse(std::vector<std::string> extra) {
  const std::string file = std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml";
  std::vector<std::string> sets = {"operation.rpm=42", "numerics.cell_size_m=0.01", "numerics.revolutions=2", "numerics.average_revolutions=1",
                                   "numerics.mode=steady", "numerics.steady_spinup_revolutions=0.1"};
  sets.insert(sets.end(), extra.begin(), extra.end());
  return load_scene(file, sets);
}
void print(const char* tag, const RunResult& r) {
  std::printf("[%s] ok %d mode %s angle %.3f deg map evaluations %ld residual %.3g steps %ld wall %.2f s\n  %s\n", tag,
              r.ok, r.mode.c_str(), r.diagnostics.surface.angle_deg, r.steady_map_evaluations, r.steady_residual,
              r.steps, r.wall_time_s, r.mode_reason.c_str());
}
}  // namespace

TEST(SteadyMode, TightToleranceIsNotFakedButFallsBackToTransientWithTheReason) {
  const Scene s = coarse({"numerics.steady_tol=1e-6", "numerics.max_steady_iterations=200"});
  const RunResult r = run_transient(s);  // any caller gets the scene's mode
  print("tight", r);
  ASSERT_TRUE(r.ok) << r.reason;
  // the map's residual floor is far above 1e-6: no "steady" answer may be claimed
  EXPECT_EQ(r.mode, "transient");
  EXPECT_NE(r.mode_reason.find("steady solve did not converge"), std::string::npos) << r.mode_reason;
  EXPECT_GT(r.steady_residual, 1e-6);
  EXPECT_GT(r.steady_map_evaluations, 0);
  EXPECT_LE(r.steady_map_evaluations, 200 + 143);  // the budget plus the spin-up (0.1 rev at 42 rpm = 143 steps)
  EXPECT_LT(std::abs(r.mass_error_rel), 1e-12);
  // result.json carries the residual history of the accelerated iterations: one entry per map
  // evaluation after the spin-up, its minimum the reported (best) residual
  const nlohmann::json j = nlohmann::json::parse(result_json(s, r));
  EXPECT_EQ(j.at("steady_method"), "anderson");
  EXPECT_EQ(j.at("steady_spinup_steps"), 143);
  const auto hist = j.at("steady_residual_history").get<std::vector<double>>();
  EXPECT_EQ(static_cast<long>(hist.size()), r.steady_map_evaluations - 143);
  ASSERT_FALSE(hist.empty());
  EXPECT_DOUBLE_EQ(*std::min_element(hist.begin(), hist.end()), r.steady_residual);
  ASSERT_TRUE(r.diagnostics.surface.ok);
  // the fallback is the transient answer: same angle as a plain auto-steady run within the
  // auto-steady tolerance band (0.3 deg) plus the 10 mm grid's window-to-window scatter
  Scene t = s;
  t.numerics.mode = "transient";
  t.numerics.auto_steady = true;
  const RunResult rt = run_transient(t);
  print("transient", rt);
  ASSERT_TRUE(rt.ok && rt.diagnostics.surface.ok);
  EXPECT_NEAR(r.diagnostics.surface.angle_deg, rt.diagnostics.surface.angle_deg, 1.5);
}

TEST(SteadyMode, LooseToleranceConvergesOnTheMapsOwnResidual) {
  // 0.5 of omega R per pseudo-step is above the floor: the solve stops as soon as the map's
  // residual max |G(x) - x| (not KINSOL's accelerated step) is below it
  const Scene s = coarse({"numerics.steady_tol=0.5", "numerics.max_steady_iterations=100"});
  const RunResult r = run_transient(s);
  print("loose", r);
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_EQ(r.mode, "steady") << r.mode_reason;
  EXPECT_LE(r.steady_residual, 0.5);
  EXPECT_NE(r.mode_reason.find("steady state found"), std::string::npos);
  EXPECT_LT(std::abs(r.mass_error_rel), 1e-12);
  EXPECT_GE(r.alpha_min, 0.0);
  EXPECT_LT(r.alpha_max, s.particles.alpha_max);
}

// The tolerance 1e-6 is far below the map's residual floor (~0.1 of omega R at 10 mm), so
// Newton-GMRES cannot meet it: measured (2026-12-21) KIN_LINESEARCH_NONCONV after 3 iterations,
// 188 map evaluations (143 of them spin-up), residual 0.077. The test asserts that outcome: no
// "steady" answer is claimed, the fallback says why, and its residual is the floor's.
TEST(SteadyMode, NewtonKrylovDoesNotFakeConvergenceBelowTheMapsFloorAndFallsBack) {
  const Scene s = coarse({"numerics.steady_method=newton_krylov", "numerics.steady_tol=1e-6",
                          "numerics.max_steady_iterations=60"});
  const RunResult r = run_transient(s);
  print("newton", r);
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_EQ(r.mode, "transient") << r.mode_reason;
  EXPECT_NE(r.mode_reason.find("steady solve did not converge"), std::string::npos) << r.mode_reason;
  EXPECT_NE(r.mode_reason.find("Newton-GMRES"), std::string::npos) << r.mode_reason;
  EXPECT_GT(r.steady_residual, 1e-3);  // the floor, not a near miss of the tolerance
  EXPECT_LT(r.steady_residual, 1.0);   // the floor is ~0.1 of omega R
  EXPECT_GT(r.steady_map_evaluations, 143);  // KINSOL evaluated the map after the 143 spin-up steps
  EXPECT_LE(r.steady_map_evaluations, 143 + 60 * 20);
  EXPECT_LT(std::abs(r.mass_error_rel), 1e-12);
  ASSERT_TRUE(r.diagnostics.surface.ok) << r.diagnostics.reason;
}

TEST(SteadyMode, StressStabilisationAndThetaBlendLowerTheMapsResidualFloor) {
  // Plain fixed point (the transient step itself) for 150 map evaluations after the spin-up: the
  // best per-step residual max |G(x) - x| with the sharp Theta cut and no stabilisation, against
  // the smooth cut (theta_dilute_blend) with the stabilisation of the lagged stresses (both cancel
  // or vanish at a steady state). Measured at 10 mm, 20 rpm: ~0.3 (Theta of a surface cell
  // jumping at the cut; u_s chattering by ~0.1 omega R in the packed bed) against ~1e-2.
  auto floor_of = [](std::vector<std::string> extra) {
    extra.insert(extra.end(), {"numerics.steady_anderson_depth=0", "numerics.steady_tol=1e-9",
                               "numerics.max_steady_iterations=150", "numerics.steady_spinup_revolutions=0.25",
                               // the transient fallback after the budget: short, it is not looked at
                               "numerics.revolutions=0.6", "numerics.average_revolutions=0.1"});
    const RunResult r = run_steady(coarse(extra));
    print("floor", r);
    EXPECT_TRUE(r.ok) << r.reason;
    EXPECT_LT(std::abs(r.mass_error_rel), 1e-12);
    return r.steady_residual;
  };
  const double sharp = floor_of({"numerics.steady_stress_stabilisation=0"});
  const double smooth = floor_of({"numerics.regularisation.theta_dilute_blend=2", "numerics.steady_stress_stabilisation=4"});
  EXPECT_LT(smooth, 0.5 * sharp) << "sharp " << sharp << ", smooth " << smooth;
}

// Issue 4, "What it must show", on a coarse grid: the steady route (numerics.mode = steady with
// its defaults) against the transient time average of the same scene on the same grid: angle of
// repose within 0.3 deg, profile RMS difference within 5 % of the profile's peak |u_t|. On this
// drum KINSOL does not converge (README "Steady mode"), so the route is the fallback from the best
// iterate; the criteria hold for whichever mode the run reports. The 5 mm comparison of cases 05
// and 06 at 20, 42 and 65 rpm is experiments/benchmarks/steady_vs_transient.py.
TEST(SteadyMode, SteadyRouteMatchesTheTransientTimeAverageOnTheSameCoarseGrid) {
  const std::string file = std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml";
  const std::vector<std::string> grid = {"operation.rpm=20", "numerics.cell_size_m=0.01"};
  std::vector<std::string> ref_sets = grid, steady_sets = grid;
  ref_sets.insert(ref_sets.end(), {"numerics.revolutions=2", "numerics.average_revolutions=1"});
  steady_sets.push_back("numerics.mode=steady");
  const RunResult rt = run_transient(load_scene(file, ref_sets));
  const RunResult rs = run_transient(load_scene(file, steady_sets));
  print("time average", rt);
  print("steady route", rs);
  ASSERT_TRUE(rt.ok && rt.diagnostics.surface.ok) << rt.reason;
  ASSERT_TRUE(rs.ok && rs.diagnostics.surface.ok) << rs.reason;
  EXPECT_LT(std::abs(rs.mass_error_rel), 1e-12);
  EXPECT_NEAR(rs.diagnostics.surface.angle_deg, rt.diagnostics.surface.angle_deg, 0.3);

  std::vector<ProfileSample> ps, pt;
  double peak = 0.0;
  for (const ProfilePoint& p : rs.diagnostics.profile)
    if (p.valid) ps.push_back({p.r_over_R, p.u_t});
  for (const ProfilePoint& p : rt.diagnostics.profile) {
    if (!p.valid) continue;
    pt.push_back({p.r_over_R, p.u_t});
    peak = std::max(peak, std::abs(p.u_t));
  }
  const std::optional<double> rms = profile_rms_difference(ps, pt);
  ASSERT_TRUE(rms.has_value());
  ASSERT_GT(peak, 0.05);  // a flowing layer, not a bed at rest
  std::printf("angle difference %.3f deg, profile RMS %.4f m/s = %.2f %% of the peak %.3f m/s\n",
              std::abs(rs.diagnostics.surface.angle_deg - rt.diagnostics.surface.angle_deg), *rms, 100 * *rms / peak,
              peak);
  EXPECT_LE(*rms, 0.05 * peak);
}
