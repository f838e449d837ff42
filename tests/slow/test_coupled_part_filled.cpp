// The coupled steady solve on the part-filled drum (docs/coupled-step.md): the default scene
// (case 06 at 20 rpm) with the algebraic Theta and no gas, from the flat lithostatic bed turning
// with the drum, by backward-Euler time marching with Newton per step and steady Newton at the
// end (coupled::march_to_steady). Prints the counts, the residual history and the angle of
// repose of the bed diagnostics. DRUMCAL_COUPLED_H=0.005 repeats the runs at 5 mm;
// DRUMCAL_COUPLED_SETS adds scene overrides; DRUMCAL_COUPLED_DUMP=FILE writes the continuation's
// last state as CSV.
#include <gtest/gtest.h>

#include <Eigen/SparseLU>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>

#include "core/coupled_steady.hpp"
#include "core/two_fluid_solver.hpp"
#include "coupled/jacobian.hpp"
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
/// DRUMCAL_COUPLED_SETS="key=value;key=value" adds scene overrides to every run (exploration).
Scene part_filled_scene(std::vector<std::string> sets) {
  if (const char* env = std::getenv("DRUMCAL_COUPLED_SETS")) {
    std::string all(env);
    for (size_t a = 0; a < all.size();) {
      const size_t b = std::min(all.find(';', a), all.size());
      if (b > a) sets.push_back(all.substr(a, b - a));
      a = b + 1;
    }
  }
  sets.insert(sets.begin(), {"models.granular_temperature.model=algebraic",
                             "numerics.cell_size_m=" + std::to_string(cell_size()), "models.friction.blend_width=0.01",
                             "numerics.regularisation.theta_dilute_blend=1", "numerics.initial_bed=lithostatic"});
  return load_scene(std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml", sets);
}

/// The flat lithostatic bed turning rigidly with the drum (the scenes here set
/// numerics.initial_bed = lithostatic).
Eigen::VectorXd lithostatic_start(const Scene& scene, const Discretisation& d) { return coupled_cold_start(scene, d); }

/// The angle of repose of state x (NAN and the reason when the diagnostics find none).
double angle_of(const Scene& scene, const DrumMesh& mesh, const Eigen::VectorXd& x, std::string* reason = nullptr) {
  const FlowField f = solids_field(x);
  const BedDiagnostics bd =
      compute_bed_diagnostics(mesh, f.alpha_s, f.us_x, f.us_y, scene.operation.omega(), scene.diagnostics);
  if (reason) *reason = bd.surface.reason;
  return bd.surface.ok ? bd.surface.angle_deg : NAN;
}

PartFilledRun run_part_filled(std::vector<std::string> sets) {
  const double h = cell_size();
  const Scene scene = part_filled_scene(std::move(sets));
  const Discretisation d(scene, DrumMesh::build(scene.drum.radius(), scene.numerics.cell_size_m));
  Eigen::VectorXd x = lithostatic_start(scene, d);
  const Residual R(d, solids_volume(d.mesh(), x));
  PartFilledRun out;
  const auto t0 = std::chrono::steady_clock::now();
  out.rep = march_to_steady(R, x, MarchOptions{});
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int n = d.num_cells();
  out.angle_deg = angle_of(scene, d.mesh(), x, &out.diag_reason);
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

namespace {

/// Case 06 (both wall parts) by continuation from the no-slip steady state: march_to_steady with
/// the wall homotopy s = 0 (DiscretisationOptions::wall_homotopy: the no-slip wall), then
/// continue_in_parameter in s up to 1 (case 06's wall). Computed once per process.
struct ContinuedCase {
  Scene scene;
  DrumMesh mesh;
  Eigen::VectorXd x;
  Eigen::VectorXd x_no_slip;  ///< the no-slip steady state the continuation started from
  double volume = 0;
  MarchReport march;
  ContinuationReport continuation;
  double march_s = 0, continuation_s = 0;
};


/// The arclength options of the slow tests (DRUMCAL_COUPLED_ARC_STEPS: the step budget).
ArclengthOptions arclength_options() {
  ArclengthOptions ao;
  if (const char* steps = std::getenv("DRUMCAL_COUPLED_ARC_STEPS")) ao.max_steps = std::atoi(steps);
  return ao;
}

/// The range of s an arclength run covered.
std::pair<double, double> s_range(const ArclengthReport& a) {
  const auto [lo, hi] = std::minmax_element(a.s.begin(), a.s.end());
  return {*lo, *hi};
}

const ContinuedCase& case06_by_continuation() {
  static const ContinuedCase out = [] {
    const Scene scene = part_filled_scene({});
    ContinuedCase c{scene, DrumMesh::build(scene.drum.radius(), scene.numerics.cell_size_m), {}, {}, 0, {}, {}, 0, 0};
    DiscretisationOptions o0;
    o0.wall_homotopy = 0.0;
    const Discretisation d0(c.scene, c.mesh, o0);
    c.x = lithostatic_start(c.scene, d0);
    c.volume = solids_volume(c.mesh, c.x);
    const auto t0 = std::chrono::steady_clock::now();
    c.march = march_to_steady(Residual(d0, c.volume), c.x, MarchOptions{});
    c.march_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("[coupled continuation] no-slip steady state: %s, %d steps (%d rejected), %.1f s, angle %.2f deg\n",
                c.march.converged ? "converged" : c.march.reason.c_str(), c.march.steps, c.march.rejected_steps,
                c.march_s, angle_of(c.scene, c.mesh, c.x));
    if (!c.march.converged) return c;
    c.x_no_slip = c.x;
    auto solve = [&](double s, Eigen::VectorXd& xs) {
      const NewtonReport rep = coupled_steady_newton(c.scene, c.mesh, c.volume, s, xs, 1);  // Newton, as the route's continuation
      std::printf("[coupled continuation] s = %.5f: %s in %d iterations, residual %.2e, angle %.2f deg\n", s,
                  rep.converged ? "converged" : "failed", rep.iterations, rep.residual_history.back(),
                  rep.converged ? angle_of(c.scene, c.mesh, xs) : NAN);
      std::fflush(stdout);
      return rep;
    };
    const auto t1 = std::chrono::steady_clock::now();
    c.continuation = continue_in_parameter(solve, c.x, ContinuationOptions{});
    c.continuation_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    const ContinuationReport& r = c.continuation;
    std::printf("[coupled continuation] %s: %zu accepted steps, %d failed, %d Newton iterations, %.1f s (Jacobians "
                "%.1f s, LU %.1f s); last s = %.5f\n", r.converged ? "reached s = 1" : r.reason.c_str(), r.s.size(),
                r.failed_steps, r.newton_iterations, c.continuation_s, r.jacobian_s, r.factorisation_s, r.s.back());
    if (const char* dump = std::getenv("DRUMCAL_COUPLED_DUMP")) {
      // x, y, alpha_s, u_x, u_y of every cell (CSV), to compare with a run's fields.
      if (FILE* f = std::fopen(dump, "w")) {
        std::fprintf(f, "x_m,y_m,alpha_s,u_x_m_s,u_y_m_s\n");
        for (int cell = 0; cell < c.mesh.num_cells(); ++cell)
          std::fprintf(f, "%.9g,%.9g,%.9g,%.9g,%.9g\n", c.mesh.centroid(cell).x(), c.mesh.centroid(cell).y(),
                       c.x[kVars * cell], c.x[kVars * cell + 1], c.x[kVars * cell + 2]);
        std::fclose(f);
      }
    }
    return c;
  }();
  return out;
}

}  // namespace

TEST(CoupledPartFilled, JohnsonJacksonWallByContinuationFromTheNoSlipState) {
  const ContinuedCase& c = case06_by_continuation();
  ASSERT_TRUE(c.march.converged) << c.march.reason;
  ASSERT_TRUE(c.continuation.converged) << c.continuation.reason;
  Eigen::VectorXd x = c.x;
  const NewtonReport check = coupled_steady_newton(c.scene, c.mesh, c.volume, 1.0, x);
  EXPECT_LE(check.residual_history.front(), 1e-8);  // a zero of case 06's own F
}

TEST(CoupledPartFilled, TheSteadyStateIsSmoothInTheFittedParameters) {
  // Issue 18's smoothness bars on the continued case 06 state. Each perturbed state is steady
  // Newton from the case's state. Asserted: a relative change of 1e-6 in a parameter moves the
  // angle by less than 1e-3 deg; central differences at relative steps 1e-2 and 1e-3 agree
  // within 5 % for the tilt of the bed's centre of mass (a smooth functional of the state).
  // Printed: the same differences of the angle of repose, which has kinks where its alpha_s =
  // 0.3 iso-line crosses from one interpolation element of the cell field to the next.
  const ContinuedCase& c = case06_by_continuation();
  ASSERT_TRUE(c.continuation.converged) << c.continuation.reason;
  const std::vector<std::pair<std::string, std::function<double&(Scene&)>>> params = {
      {"models.friction.k_lo", [](Scene& s) -> double& { return s.models.friction.k_lo; }},
      {"models.friction.k_hi", [](Scene& s) -> double& { return s.models.friction.k_hi; }},
      {"wall.specularity", [](Scene& s) -> double& { return s.wall.specularity; }},
      {"wall.friction_angle", [](Scene& s) -> double& { return s.wall.friction_angle_rad; }}};
  struct Outputs {
    double angle_deg, tilt_deg;
  };
  auto outputs = [&](const Scene& s, const Eigen::VectorXd& x) {
    double m = 0, mx = 0, my = 0;
    for (int cell = 0; cell < c.mesh.num_cells(); ++cell) {
      const double w = x[kVars * cell] * c.mesh.area(cell);
      m += w;
      mx += w * c.mesh.centroid(cell).x();
      my += w * c.mesh.centroid(cell).y();
    }
    return Outputs{angle_of(s, c.mesh, x), std::atan2(mx / m, -my / m) * 180.0 / M_PI};
  };
  const Outputs o0 = outputs(c.scene, c.x);
  for (const auto& [name, ref] : params) {
    auto at = [&](double rel) {
      Scene s = c.scene;
      ref(s) *= 1.0 + rel;
      Eigen::VectorXd x = c.x;
      const NewtonReport r = coupled_steady_newton(s, c.mesh, c.volume, 1.0, x);
      EXPECT_TRUE(r.converged) << name << " x (1 + " << rel << "): " << r.reason;
      return outputs(s, x);
    };
    const double tiny = at(1e-6).angle_deg - o0.angle_deg;
    const Outputs p2 = at(1e-2), m2 = at(-1e-2), p3 = at(1e-3), m3 = at(-1e-3);
    const double a2 = (p2.angle_deg - m2.angle_deg) / 2e-2, a3 = (p3.angle_deg - m3.angle_deg) / 2e-3;
    const double t2 = (p2.tilt_deg - m2.tilt_deg) / 2e-2, t3 = (p3.tilt_deg - m3.tilt_deg) / 2e-3;
    std::printf("[coupled smoothness] %s: +1e-6 moves the angle %.2e deg; d/d ln p at steps 1e-2 / 1e-3: angle %.4f / "
                "%.4f deg (%.1f %%), centre-of-mass tilt %.5f / %.5f deg (%.2f %%)\n", name.c_str(), tiny, a2, a3,
                100 * std::abs(a2 - a3) / std::max(std::abs(a3), 1e-12), t2, t3,
                100 * std::abs(t2 - t3) / std::max(std::abs(t3), 1e-12));
    EXPECT_LT(std::abs(tiny), 1e-3) << name;
    EXPECT_LE(std::abs(t2 - t3), 0.05 * std::abs(t3)) << name;
  }
}

// Disabled in the slow suite: with the default dilute band the 5 mm continuation stalls at
// s = 0.960 (docs/coupled-step.md finding 18). With DRUMCAL_COUPLED_SETS="numerics.regularisation.
// coupled_dilute_alpha=0.05;numerics.regularisation.coupled_dilute_width=0.0125" it reaches 5 and
// (DRUMCAL_COUPLED_LEVELS=2) 2.5 mm (finding 20). Run with --gtest_also_run_disabled_tests.
TEST(CoupledPartFilled, DISABLED_GridSequencingCarriesCaseSixToFinerGrids) {
  // The 10 mm no-slip steady state, interpolated onto the next grid (h / 2) and volume-scaled to
  // that grid's solids volume, is solved there with the no-slip wall (steady Newton, or time
  // marching from it where Newton alone does not converge), then continued in the wall
  // homotopy to case 06's wall, as on the coarse grid. DRUMCAL_COUPLED_LEVELS (default 1) sets
  // how many halvings.
  const ContinuedCase& c = case06_by_continuation();
  ASSERT_TRUE(c.continuation.converged) << c.continuation.reason;
  const int levels = std::getenv("DRUMCAL_COUPLED_LEVELS") ? std::atoi(std::getenv("DRUMCAL_COUPLED_LEVELS")) : 1;
  DrumMesh coarse = c.mesh;
  Eigen::VectorXd xc = c.x_no_slip;
  double h = c.scene.numerics.cell_size_m;
  std::printf("[coupled grid sequencing] h = %.5f m: %d cells, angle %.3f deg\n", h, coarse.num_cells(),
              angle_of(c.scene, coarse, c.x));
  for (int level = 1; level <= levels; ++level) {
    h *= 0.5;
    Scene scene = c.scene;
    scene.numerics.cell_size_m = h;
    const DrumMesh fine = DrumMesh::build(scene.drum.radius(), h);
    const int nc = coarse.num_cells(), nf = fine.num_cells();
    Eigen::VectorXd a(nc), ux(nc), uy(nc);
    for (int cell = 0; cell < nc; ++cell) {
      a[cell] = xc[kVars * cell];
      ux[cell] = xc[kVars * cell + 1];
      uy[cell] = xc[kVars * cell + 2];
    }
    Eigen::VectorXd x(kVars * nf);
    for (int cell = 0; cell < nf; ++cell) {
      const Eigen::Vector2d p = fine.centroid(cell);
      x[kVars * cell] = coarse.interpolate(a, p);
      x[kVars * cell + 1] = coarse.interpolate(ux, p);
      x[kVars * cell + 2] = coarse.interpolate(uy, p);
    }
    DiscretisationOptions no_slip;
    no_slip.wall_homotopy = 0.0;
    const Discretisation d(scene, fine, no_slip);
    const double volume = solids_volume(fine, lithostatic_start(scene, d));
    x.reshaped(kVars, nf).row(0) *= volume / solids_volume(fine, x);
    const auto t0 = std::chrono::steady_clock::now();
    Eigen::VectorXd xn = x;
    NewtonReport n = coupled_steady_newton(scene, fine, volume, 0.0, xn);
    std::string route = "steady Newton";
    if (!n.converged) {
      route = "time marching (Newton alone: " + n.reason + ")";
      xn = x;
      const MarchReport m = march_to_steady(Residual(d, volume), xn, MarchOptions{});
      n = m.steady;
      n.converged = m.converged;
      if (!m.converged) n.reason = m.reason;
      route += ", " + std::to_string(m.steps) + " steps";
    }
    const double t_ns = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("[coupled grid sequencing] h = %.5f m: %d cells, no-slip %s by %s, %.1f s, angle %.3f deg\n", h, nf,
                n.converged ? "converged" : n.reason.c_str(), route.c_str(), t_ns,
                n.converged ? angle_of(scene, fine, xn) : NAN);
    std::fflush(stdout);
    ASSERT_TRUE(n.converged) << n.reason;
    const Eigen::VectorXd x_ns = xn;
    auto solve = [&](double s, Eigen::VectorXd& xs) { return coupled_steady_newton(scene, fine, volume, s, xs, 1); };
    const ContinuationReport cr = continue_in_parameter(solve, xn, ContinuationOptions{});
    const double t_all = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("[coupled grid sequencing] h = %.5f m: case 06 wall %s, %zu steps (%d failed), %d Newton iterations, "
                "%.1f s in all (Jacobians %.1f s, LU %.1f s), angle %.3f deg\n", h,
                cr.converged ? "reached" : cr.reason.c_str(), cr.s.size(), cr.failed_steps, cr.newton_iterations, t_all,
                cr.jacobian_s, cr.factorisation_s, cr.converged ? angle_of(scene, fine, xn) : NAN);
    std::fflush(stdout);
    ASSERT_TRUE(cr.converged) << cr.reason;
    coarse = fine;
    xc = x_ns;
  }
}

// Disabled in the slow suite: the continuation in speed stalls at 21.5 rpm (docs/coupled-step.md
// finding 18); it is enabled when the coupled route reaches 42 and 65 rpm.
TEST(CoupledPartFilled, DISABLED_CaseSixAtFortyTwoAndSixtyFiveRpmByContinuationInSpeed) {
  // From the continued 20 rpm state, continuation in the drum speed to 42 and then 65 rpm; the
  // scene's speed-dependent k_lo (0.35 / 0.40 / 0.50 s) moves linearly with the speed between
  // the two end scenes, so each end point is case 06 at that speed.
  const ContinuedCase& c = case06_by_continuation();
  ASSERT_TRUE(c.continuation.converged) << c.continuation.reason;
  Eigen::VectorXd x = c.x;
  Scene from = c.scene;
  for (double rpm : {42.0, 65.0}) {
    const Scene to = part_filled_scene({"operation.rpm=" + std::to_string(rpm)});
    auto solve = [&](double s, Eigen::VectorXd& xs) {
      Scene sc = to;
      sc.operation.rpm = from.operation.rpm + s * (to.operation.rpm - from.operation.rpm);
      sc.models.friction.k_lo = from.models.friction.k_lo + s * (to.models.friction.k_lo - from.models.friction.k_lo);
      return coupled_steady_newton(sc, c.mesh, c.volume, 1.0, xs, 1);
    };
    const auto t0 = std::chrono::steady_clock::now();
    const ContinuationReport cr = continue_in_parameter(solve, x, ContinuationOptions{});
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("[coupled speed continuation] %.0f -> %.0f rpm (k_lo %.2f -> %.2f s): %s, %zu steps (%d failed), %d "
                "Newton iterations, %.1f s, angle %.3f deg\n", from.operation.rpm, rpm, from.models.friction.k_lo,
                to.models.friction.k_lo, cr.converged ? "reached" : cr.reason.c_str(), cr.s.size(), cr.failed_steps,
                cr.newton_iterations, secs, cr.converged ? angle_of(to, c.mesh, x) : NAN);
    std::fflush(stdout);
    ASSERT_TRUE(cr.converged) << cr.reason;
    from = to;
  }
}

TEST(CoupledPartFilled, SmallestSingularValueAlongTheWallContinuationAtFortyTwoRpm) {
  // Where the wall continuation at 42 rpm stalls (s = 0.787, docs/coupled-step.md finding 18):
  // the smallest singular value of the scaled steady Jacobian (rows by row_scale, columns by
  // unknown_scale) at every accepted s. It falls towards 0 at a fold; it stays away from 0 at a
  // kink of the residual. Then where the fold's mode lives (its singular vector by cell and region).
  const Scene scene = part_filled_scene({"operation.rpm=42"});
  const DrumMesh mesh = DrumMesh::build(scene.drum.radius(), scene.numerics.cell_size_m);
  DiscretisationOptions o0;
  o0.wall_homotopy = 0.0;
  const Discretisation d0(scene, mesh, o0);
  Eigen::VectorXd x = lithostatic_start(scene, d0);
  const double volume = solids_volume(mesh, x);
  MarchOptions mo;
  mo.jacobian_max_age = 10;
  const MarchReport m = march_to_steady(Residual(d0, volume), x, mo);
  ASSERT_TRUE(m.converged) << m.reason;
  std::vector<std::pair<double, double>> sigma;
  auto solve = [&](double s, Eigen::VectorXd& xs) {
    const NewtonReport rep = coupled_steady_newton(scene, mesh, volume, s, xs, 1);
    if (rep.converged) {
      DiscretisationOptions o;
      o.wall_homotopy = s;
      const Discretisation d(scene, mesh, o);
      const Residual R(d, volume);
      ColouredJacobian J(R);
      const Eigen::VectorXd rs = R.row_scale(), us = R.unknown_scale();
      const Eigen::MatrixXd A = rs.cwiseInverse().asDiagonal() * Eigen::MatrixXd(J.evaluate(xs)) * us.asDiagonal();
      const Eigen::BDCSVD<Eigen::MatrixXd> svd(A);
      const double smin = svd.singularValues().tail(1)(0);
      sigma.emplace_back(s, smin);
      std::printf("[coupled fold check] s = %.5f: smallest singular value %.3e (largest %.3e), angle %.2f deg\n", s, smin,
                  svd.singularValues()(0), angle_of(scene, mesh, xs));
      std::fflush(stdout);
    }
    return rep;
  };
  const ContinuationReport c = continue_in_parameter(solve, x, ContinuationOptions{});
  std::printf("[coupled fold check] %s\n", c.converged ? "reached s = 1" : c.reason.c_str());
  ASSERT_GE(sigma.size(), 2u);
  EXPECT_GT(sigma.back().second, 0.0);
  // Where the fold's mode lives: the right singular vector of the smallest singular value at the
  // last converged s (x holds that state), in scaled unknowns, summed per cell and per region.
  DiscretisationOptions o;
  o.wall_homotopy = c.s.back();
  const Discretisation d(scene, mesh, o);
  const Residual R(d, volume);
  ColouredJacobian J(R);
  const Eigen::VectorXd rs = R.row_scale(), us = R.unknown_scale();
  const Eigen::MatrixXd A = rs.cwiseInverse().asDiagonal() * Eigen::MatrixXd(J.evaluate(x)) * us.asDiagonal();
  const Eigen::BDCSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinV);
  const Eigen::VectorXd v = svd.matrixV().col(A.cols() - 1);
  const int n = mesh.num_cells();
  std::vector<std::pair<double, int>> by_cell;
  double in_alpha = 0, wall_ring = 0, bed = 0, surface = 0, freeboard = 0;
  for (int cell = 0; cell < n; ++cell) {
    const double e = v.segment(kVars * cell, kVars).squaredNorm(), a = x[kVars * cell];
    by_cell.emplace_back(e, cell);
    in_alpha += v[kVars * cell] * v[kVars * cell];
    if (cell > 0 && (cell - 1) / mesh.n_theta() == mesh.n_r() - 1) wall_ring += e;
    (a > 0.5 ? bed : a > 0.05 ? surface : freeboard) += e;
  }
  std::sort(by_cell.rbegin(), by_cell.rend());
  std::printf("[coupled fold mode] s = %.5f, sigma_min %.3e: |v|^2 in alpha_s %.3f, velocities %.3f; in the wall ring "
              "%.3f; in cells with alpha_s > 0.5 %.3f, 0.05-0.5 %.3f, < 0.05 %.3f\n", c.s.back(),
              svd.singularValues().tail(1)(0), in_alpha, 1 - in_alpha, wall_ring, bed, surface, freeboard);
  double top = 0;
  for (int k = 0; k < 8; ++k) {
    const int cell = by_cell[k].second;
    const Eigen::Vector2d xc = mesh.centroid(cell);
    top += by_cell[k].first;
    std::printf("[coupled fold mode]   cell %d at r = %.1f mm, theta = %.0f deg: |v|^2 %.3f, alpha_s %.3f, u = (%.3f, "
                "%.3f) m/s, v = (%.2f, %.2f, %.2f)\n", cell, 1e3 * xc.norm(), std::atan2(xc.y(), xc.x()) * 180 / M_PI,
                by_cell[k].first, x[kVars * cell], x[kVars * cell + 1], x[kVars * cell + 2], v[kVars * cell],
                v[kVars * cell + 1], v[kVars * cell + 2]);
  }
  std::printf("[coupled fold mode] the 8 largest cells hold %.3f of |v|^2\n", top);
  // Finding 21 (docs/coupled-step.md): the mode lives in the nearly empty cells, not in the bed.
  EXPECT_LT(bed, 0.1);
}

TEST(CoupledPartFilled, ArclengthContinuationFollowsTheWallBranchPastItsFoldAtFortyTwoRpm) {
  // Natural continuation in the wall homotopy stalls at the fold s* = 0.787 (42 rpm, 10 mm; the
  // smallest singular value falls as sqrt(s* - s)). Pseudo-arclength continuation from its last
  // two points follows the branch round the fold; the test reports whether it reaches s = 1
  // (DRUMCAL_COUPLED_ARC_STEPS: the step budget, default 400).
  const Scene scene = part_filled_scene({"operation.rpm=42"});
  const DrumMesh mesh = DrumMesh::build(scene.drum.radius(), scene.numerics.cell_size_m);
  DiscretisationOptions o0, o1;
  o0.wall_homotopy = 0.0;
  o1.wall_homotopy = 1.0;
  const Discretisation d0(scene, mesh, o0), d1(scene, mesh, o1);
  Eigen::VectorXd x = lithostatic_start(scene, d0);
  const double volume = solids_volume(mesh, x);
  const MarchReport m = march_to_steady(Residual(d0, volume), x, MarchOptions{});
  ASSERT_TRUE(m.converged) << m.reason;
  std::vector<std::pair<double, Eigen::VectorXd>> points;
  auto solve = [&](double s, Eigen::VectorXd& xs) {
    const NewtonReport rep = coupled_steady_newton(scene, mesh, volume, s, xs);
    if (rep.converged) points.emplace_back(s, xs);
    return rep;
  };
  const ContinuationReport c = continue_in_parameter(solve, x, ContinuationOptions{});
  std::printf("[coupled arclength] natural continuation: %s\n", c.converged ? "reached s = 1" : c.reason.c_str());
  if (c.converged) return;
  ASSERT_GE(points.size(), 2u);
  const auto& [s_prev, x_prev] = points[points.size() - 2];
  const auto& [s_last, x_last] = points.back();
  Eigen::VectorXd xa = x_last;
  const Residual R0(d0, volume), R1(d1, volume);
  const auto t0 = std::chrono::steady_clock::now();
  const ArclengthReport a = continue_affine_homotopy(R0, R1, xa, s_last, x_prev, s_prev, 1.0, arclength_options());
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto [s_min, s_max] = s_range(a);
  std::printf("[coupled arclength] from s = %.5f: %s; %zu points, s in [%.4f, %.4f], %d turning points, %d failed steps, "
              "%d Newton iterations, %.1f s (Jacobians %.1f s, LU %.1f s), last s = %.5f, angle %.2f deg\n", s_last,
              a.converged ? "reached s = 1" : a.reason.c_str(), a.s.size(), s_min, s_max, a.turning_points,
              a.failed_steps, a.newton_iterations, secs, a.jacobian_s, a.factorisation_s, a.s_out,
              angle_of(scene, mesh, xa));
  if (a.converged) {
    Eigen::VectorXd check = xa;
    EXPECT_LE(coupled_steady_newton(scene, mesh, volume, 1.0, check).residual_history.front(), 1e-8);
  }
}

// Disabled in the slow suite: the branch snakes (400 steps: s in [0.01, 0.80], 12 turning
// points; docs/coupled-step.md finding 19); it is enabled when it reaches 42 rpm.
TEST(CoupledPartFilled, DISABLED_CaseSixAtFortyTwoRpmByArclengthAlongTheSpeedHomotopy) {
  // The affine homotopy F(x; s) = (1 - s) F_20(x) + s F_42(x) between case 06 at 20 rpm and at
  // 42 rpm (both with case 06's wall; k_lo 0.35 and 0.40 s), from the continued 20 rpm state:
  // two natural steps give the secant, then pseudo-arclength continuation to s = 1.
  const ContinuedCase& c = case06_by_continuation();
  ASSERT_TRUE(c.continuation.converged) << c.continuation.reason;
  const Scene to = part_filled_scene({"operation.rpm=42"});
  const Discretisation d20(c.scene, c.mesh), d42(to, c.mesh);
  const Residual R20(d20, c.volume), R42(d42, c.volume);
  // A natural step to s = 0.01 on the same homotopy: Newton on (1 - s) F_20 + s F_42.
  const double s1 = 0.01;
  Eigen::VectorXd x1 = c.x;
  for (int it = 0; it < 20; ++it) {
    const Eigen::VectorXd F = (1 - s1) * R20(x1) + s1 * R42(x1);
    if (F.cwiseQuotient(R20.row_scale()).lpNorm<Eigen::Infinity>() <= 1e-8) break;
    ColouredJacobian Ja(R20), Jb(R42);
    const Eigen::SparseMatrix<double> J = (1 - s1) * Ja.evaluate(x1) + s1 * Jb.evaluate(x1);
    Eigen::SparseLU<Eigen::SparseMatrix<double>> lu(J);
    x1 -= lu.solve(F);
  }
  ASSERT_LE(((1 - s1) * R20(x1) + s1 * R42(x1)).cwiseQuotient(R20.row_scale()).lpNorm<Eigen::Infinity>(), 1e-8);
  Eigen::VectorXd x = x1;
  const auto t0 = std::chrono::steady_clock::now();
  const ArclengthReport a = continue_affine_homotopy(R20, R42, x, s1, c.x, 0.0, 1.0, arclength_options());
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto [s_min, s_max] = s_range(a);
  std::printf("[coupled speed arclength] 20 -> 42 rpm: %s; %zu points, s in [%.4f, %.4f], %d turning points, %d failed "
              "steps, %d Newton iterations, %.1f s, last s = %.5f, angle %.2f deg\n",
              a.converged ? "reached 42 rpm" : a.reason.c_str(), a.s.size(), s_min, s_max, a.turning_points,
              a.failed_steps, a.newton_iterations, secs, a.s_out, angle_of(to, c.mesh, x));
  ASSERT_TRUE(a.converged) << a.reason;
}
