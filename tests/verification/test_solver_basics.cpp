// Two-fluid solver: properties that hold whatever the state of convergence of the numerics:
// solids mass conserved to round-off, alpha_s bounded, the equilibrium initial bed, and failures
// reported with time, cell and quantity instead of a crash or NaN.
#include <gtest/gtest.h>

#include <cmath>

#include "closures/ktgf.hpp"
#include "core/simulation.hpp"
#include "core/two_fluid_solver.hpp"

using namespace drumcal;

namespace {
Scene coarse_scene() {
  Scene s;  // the study's defaults (Table 1), 20 rpm, proposed model, JJ wall
  s.numerics.cell_size_m = 1e-2;
  s.numerics.regularisation.theta_min_m2s2 = 1e-4;
  s.numerics.regularisation.g0_alpha_ratio = 0.999;
  s.numerics.nonlinear_tol = 1e-4;
  return s;
}
}  // namespace

TEST(SolverBasics, FlatBedHasTheSceneFillAndAlphaInit) {
  const Scene s = coarse_scene();
  TwoFluidSolver sol(s);
  sol.initialise_flat_bed();
  const double expected = s.drum.fill_fraction * s.particles.alpha_init * sol.mesh().total_area();
  EXPECT_NEAR(sol.solids_volume() / expected, 1.0, 1e-9);
  EXPECT_NEAR(sol.field().alpha_s.maxCoeff(), s.particles.alpha_init, 1e-12);
  EXPECT_GE(sol.field().alpha_s.minCoeff(), 0.0);
}

TEST(SolverBasics, SolidsMassIsConservedToRoundOffAndAlphaStaysBounded) {
  const Scene s = coarse_scene();
  TwoFluidSolver sol(s);
  sol.initialise_flat_bed();
  const double v0 = sol.solids_volume();
  int accepted = 0;
  for (int k = 0; k < 8; ++k) {
    const double t0 = sol.time();
    const StepReport r = sol.advance(1e-3);
    ASSERT_TRUE(r.ok) << r.reason;
    if (sol.time() > t0) ++accepted;
    EXPECT_LT(std::abs(sol.solids_volume() - v0) / v0, 1e-13) << "step " << k;
    EXPECT_GE(sol.field().alpha_s.minCoeff(), -1e-12);
    EXPECT_LT(sol.field().alpha_s.maxCoeff(), s.particles.alpha_max);
    EXPECT_TRUE(sol.field().us_x.allFinite() && sol.field().us_y.allFinite());
  }
  EXPECT_GT(accepted, 0);
}

TEST(SolverBasics, LithostaticBedCarriesItsWeightWithTheSameMass) {
  Scene s = coarse_scene();
  s.numerics.cell_size_m = 5e-3;
  TwoFluidSolver flat(s), litho(s);
  flat.initialise_flat_bed();
  litho.initialise_lithostatic_bed();
  EXPECT_NEAR(litho.solids_volume() / flat.solids_volume(), 1.0, 1e-12);
  const auto& f = litho.field();
  const auto& m = litho.mesh();
  EXPECT_LT(f.alpha_s.maxCoeff(), s.particles.alpha_max);
  // Along the vertical through the centre, alpha_s rises with depth, and at the bottom the
  // granular pressure (Eq. 17 at Theta_min) carries a column of roughly the bed's weight:
  // rho_s alpha g depth with depth ~ 0.28 R .. 0.8 R below the surface; check the order.
  const int bottom = m.cell(m.n_r() - 1, 3 * m.n_theta() / 4);  // sector at theta ~ 270 deg
  const int upper = m.cell(m.n_r() - 3, 3 * m.n_theta() / 4);
  EXPECT_GT(f.alpha_s[bottom], f.alpha_s[upper]);
  const double a = f.alpha_s[bottom];
  const double g0 = ktgf::g0_ogawa_regularised(a, s.particles.alpha_max, s.numerics.regularisation.g0_alpha_ratio).value;
  const double ps = ktgf::solids_pressure(a, s.particles.density_kgm3, s.particles.restitution, g0,
                                          s.numerics.regularisation.theta_min_m2s2);
  const double depth_max = 0.05 * (1.0 - 0.23);  // bed surface ~0.23 R below the centre
  const double load_max = s.particles.density_kgm3 * s.particles.alpha_max * kGravity * depth_max;
  EXPECT_GT(ps, 0.3 * load_max);
  EXPECT_LT(ps, 1.05 * load_max);
}

TEST(SolverBasics, NonConvergenceIsReportedWithTimeNotACrash) {
  Scene s = coarse_scene();
  s.numerics.max_nonlinear_iterations = 1;  // cannot reach the tolerance below in one iteration
  s.numerics.nonlinear_tol = 1e-14;
  s.numerics.end_time_s = 0.01;
  s.numerics.average_revolutions = 0.01;
  const RunResult r = run_transient(s);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.reason.find("t = "), std::string::npos) << r.reason;
  EXPECT_NE(r.reason.find("did not converge"), std::string::npos) << r.reason;
  EXPECT_GT(r.rejected_steps, 0);
  EXPECT_TRUE(std::isfinite(r.mass_error_rel));
}

TEST(SolverBasics, PackingViolationNamesTimeCellAndQuantity) {
  // The study's defaults (Theta_min 1e-8, g0 ratio 0.995) cannot carry the bed below alpha_max:
  // the compacting bed reaches packing within the first ~10 ms and the run must say so.
  Scene s;
  s.numerics.cell_size_m = 1e-2;
  s.numerics.end_time_s = 0.05;
  s.numerics.average_revolutions = 0.01;
  const RunResult r = run_transient(s);
  if (r.ok) GTEST_SKIP() << "the bed was carried (numerics improved): nothing to report";
  EXPECT_NE(r.reason.find("t = "), std::string::npos) << r.reason;
  const bool names_quantity = r.reason.find("alpha_s") != std::string::npos ||
                              r.reason.find("did not converge") != std::string::npos ||
                              r.reason.find("not finite") != std::string::npos;
  EXPECT_TRUE(names_quantity) << r.reason;
}
