// The coupled steady solve on the part-filled drum (docs/coupled-step.md): the default scene
// (case 06 at 20 rpm) with the algebraic Theta and no gas, from the flat lithostatic bed turning
// with the drum, by backward-Euler time marching with Newton per step and steady Newton at the
// end (coupled::march_to_steady). Prints the counts, the residual history and the angle of
// repose of the bed diagnostics. DRUMCAL_COUPLED_H=0.005 repeats the runs at 5 mm.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "core/two_fluid_solver.hpp"
#include "coupled/newton.hpp"
#include "diagnostics/bed_diagnostics.hpp"
#include "scene/scene_io.hpp"

using namespace drumcal;
using namespace drumcal::coupled;

namespace {

struct PartFilledRun {
  MarchReport rep;
  double wall_s = 0, angle_deg = NAN;
  std::string diag_reason;
};

double cell_size() {
  const char* h = std::getenv("DRUMCAL_COUPLED_H");
  return h ? std::atof(h) : 0.01;
}

/// Case 06 at 20 rpm with the algebraic Theta and the smooth forms the coupled residual needs
/// (the k blend over 0.01 and the smooth dilute cut of the algebraic Theta), plus `sets`.
PartFilledRun run_part_filled(std::vector<std::string> sets) {
  const double h = cell_size();
  sets.insert(sets.begin(), {"models.granular_temperature.model=algebraic", "numerics.cell_size_m=" + std::to_string(h),
                             "models.friction.blend_width=0.01", "numerics.regularisation.theta_dilute_blend=1",
                             "numerics.initial_bed=lithostatic"});
  const Scene scene = load_scene(std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml", sets);
  TwoFluidSolver bed(scene);
  bed.initialise_lithostatic_bed();
  const Discretisation d(scene, bed.mesh());
  Eigen::VectorXd x = Eigen::VectorXd::Zero(kVars * d.num_cells());
  for (int c = 0; c < d.num_cells(); ++c) {
    const Eigen::Vector2d u = d.wall_velocity(d.mesh().centroid(c));
    x[kVars * c] = bed.field().alpha_s[c];
    x[kVars * c + 1] = u.x();
    x[kVars * c + 2] = u.y();
  }
  const Residual R(d, solids_volume(d.mesh(), x));
  PartFilledRun out;
  const auto t0 = std::chrono::steady_clock::now();
  out.rep = march_to_steady(R, x, MarchOptions{});
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int n = d.num_cells();
  Eigen::VectorXd a(n), ux(n), uy(n);
  for (int c = 0; c < n; ++c) {
    a[c] = x[kVars * c];
    ux[c] = x[kVars * c + 1];
    uy[c] = x[kVars * c + 2];
  }
  const BedDiagnostics bd = compute_bed_diagnostics(d.mesh(), a, ux, uy, scene.operation.omega(), scene.diagnostics);
  if (bd.surface.ok) out.angle_deg = bd.surface.angle_deg;
  out.diag_reason = bd.surface.reason;
  std::printf("[coupled part-filled] h = %g m, %d cells: %s; %d steps (%d rejected, %d Newton iterations) to t = %.3f s, "
              "then %d steady Newton iterations; %.1f s (Jacobians %.1f s, LU %.1f s); angle %.2f deg %s\n",
              h, n, out.rep.converged ? "converged" : out.rep.reason.c_str(), out.rep.steps, out.rep.rejected_steps,
              out.rep.step_newton_iterations, out.rep.time_s, out.rep.steady.iterations, out.wall_s, out.rep.jacobian_s,
              out.rep.factorisation_s, out.angle_deg, out.diag_reason.c_str());
  std::printf("[coupled part-filled] steady residual after every 10th step:");
  for (size_t k = 0; k < out.rep.steady_residual.size(); k += 10) std::printf(" %.1e", out.rep.steady_residual[k]);
  std::printf("\n[coupled part-filled] steady Newton:");
  for (double v : out.rep.steady.residual_history) std::printf(" %.2e", v);
  std::printf("\n");
  return out;
}

}  // namespace

TEST(CoupledPartFilled, NoSlipWallReachesASteadyStateByTimeMarching) {
  const PartFilledRun r = run_part_filled({"wall.solids=no_slip"});
  ASSERT_TRUE(r.rep.converged) << r.rep.reason;
  EXPECT_LE(r.rep.steady.residual_history.back(), 1e-8);
  EXPECT_TRUE(std::isfinite(r.angle_deg)) << r.diag_reason;
}

TEST(CoupledPartFilled, CollisionalJohnsonJacksonWallReachesASteadyState) {
  // Case 06's wall without its Coulomb part (case 09's wall): phi = 0.015 with the algebraic
  // Theta lets the bed slide; the steady state exists and Newton reaches it.
  const PartFilledRun r = run_part_filled({"wall.frictional=false"});
  ASSERT_TRUE(r.rep.converged) << r.rep.reason;
  EXPECT_LE(r.rep.steady.residual_history.back(), 1e-8);
}
