// Verification of the coupled residual (solver/coupled): its Jacobian against central
// differences entry by entry, its exact zeros, Newton's quadratic convergence, pseudo-transient
// continuation from rest, and the order of the discrete Couette flow (docs/coupled-step.md).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "coupled/discretisation.hpp"
#include "coupled/jacobian.hpp"
#include "coupled/newton.hpp"
#include "coupled/regularisation.hpp"
#include "coupled/residual.hpp"
#include "common/input_error.hpp"
#include "core/two_fluid_solver.hpp"
#include "linear/klu_refactor_lu.hpp"
#include "scene/scene_io.hpp"
#include "scene/scene.hpp"

using namespace drumcal;
using namespace drumcal::coupled;

namespace {

DrumMesh grid(double R, int n_r, int n_theta) { return DrumMesh::build(R, n_r, n_theta, R / (2.0 * n_r + 1.0)); }

/// Every cell at alpha_s = a, solids in rigid rotation u = omega x r.
Eigen::VectorXd rigid_state(const Discretisation& d, double a) {
  Eigen::VectorXd x(kVars * d.num_cells());
  const double w = d.scene().operation.omega();
  for (int c = 0; c < d.num_cells(); ++c) {
    const Eigen::Vector2d p = d.mesh().centroid(c);
    x[kVars * c] = a;
    x[kVars * c + 1] = -w * p.y();
    x[kVars * c + 2] = w * p.x();
  }
  return x;
}

/// rigid_state plus uniform random perturbations of +-da in alpha_s and +-du in each velocity component.
Eigen::VectorXd perturbed(const Discretisation& d, double a, double da, double du, unsigned seed) {
  Eigen::VectorXd x = rigid_state(d, a);
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int c = 0; c < d.num_cells(); ++c) {
    x[kVars * c] += da * U(gen);
    x[kVars * c + 1] += du * U(gen);
    x[kVars * c + 2] += du * U(gen);
  }
  return x;
}

double scaled_max(const Residual& R, const Eigen::VectorXd& F, const BackwardEulerTerms* be = nullptr) {
  return F.cwiseQuotient(R.row_scale(be)).lpNorm<Eigen::Infinity>();
}

/// Reference Jacobian: central differences at relative steps h and h/2, Richardson-extrapolated
/// (4 D(h/2) - D(h)) / 3, so its truncation error is O(h^4): with h = 1e-4 it is independent of,
/// and more accurate than, the coloured Jacobian's own step (1e-6).
Eigen::MatrixXd reference_jacobian(const Residual& R, const Eigen::VectorXd& x, const BackwardEulerTerms* be) {
  return (4 * dense_central_jacobian(R, x, 5e-5, be) - dense_central_jacobian(R, x, 1e-4, be)) / 3;
}

/// Largest relative error of the coloured Jacobian against reference_jacobian: entries at
/// least 1e-3 of their row's largest are compared relatively, the others absolutely against the
/// row's largest entry (second return value). Entries outside the sparsity pattern are zero in J.
std::pair<double, double> jacobian_error(const Residual& R, const Eigen::VectorXd& x, const BackwardEulerTerms* be,
                                         int* colours = nullptr) {
  ColouredJacobian jac(R);
  const Eigen::MatrixXd J = Eigen::MatrixXd(jac.evaluate(x, be));
  if (colours) *colours = jac.colours();
  const Eigen::MatrixXd ref = reference_jacobian(R, x, be);
  double rel = 0, small = 0;
  for (int i = 0; i < J.rows(); ++i) {
    const double rowmax = ref.row(i).cwiseAbs().maxCoeff();
    for (int j = 0; j < J.cols(); ++j) {
      const double e = std::abs(J(i, j) - ref(i, j));
      if (std::abs(ref(i, j)) >= 1e-3 * rowmax) rel = std::max(rel, e / std::abs(ref(i, j)));
      else small = std::max(small, e / rowmax);
    }
  }
  return {rel, small};
}

/// The study's closures at a generic state: proposed friction (smooth blend, so central differences
/// do not straddle the k step), Johnson-Jackson wall with both parts, algebraic Theta well inside
/// its floor and cap, gravity and inertia on.
Scene generic_scene() {
  Scene s;
  s.models.friction.blend_width = 0.02;
  s.numerics.regularisation.theta_max_m2s2 = 10.0;
  return s;
}

}  // namespace

TEST(CoupledStep, JacobianMatchesCentralDifferencesEntryByEntry) {
  struct Case {
    const char* name;
    Scene scene;
    double alpha, spread;
  };
  std::vector<Case> cases;
  cases.push_back({"proposed friction, Johnson-Jackson wall", generic_scene(), 0.45, 0.08});
  Scene jj = generic_scene();
  jj.models.friction.model = "johnson_jackson";
  jj.wall.solids = "no_slip";
  cases.push_back({"johnson_jackson friction (alpha_s > alpha_min), no-slip wall", jj, 0.55, 0.03});
  Scene rc = generic_scene();
  rc.numerics.regularisation.coupled_rhie_chow = 1.0;  // three-face-step stencil
  cases.push_back({"proposed friction, momentum-interpolation flux on", rc, 0.45, 0.08});
  for (const Case& c : cases) {
    const Discretisation d(c.scene, grid(c.scene.drum.radius(), 3, 16));
    const Eigen::VectorXd x = perturbed(d, c.alpha, c.spread, 0.05, 7);
    const Residual R(d, solids_volume(d.mesh(), x) * 0.99);
    int colours = 0;
    const auto [rel, small] = jacobian_error(R, x, nullptr, &colours);
    BackwardEulerTerms be{perturbed(d, c.alpha, c.spread, 0.05, 8), 1e-3};
    const auto [rel_be, small_be] = jacobian_error(R, x, &be);
    std::printf("[coupled jacobian] %s: %d cells, %d colours for %d unknowns; max relative error %.2e "
                "(small entries %.2e of the row); backward Euler %.2e (%.2e)\n",
                c.name, d.num_cells(), colours, kVars * d.num_cells(), rel, small, rel_be, small_be);
    EXPECT_LT(rel, 1e-6) << c.name;
    EXPECT_LT(small, 1e-8) << c.name;
    EXPECT_LT(rel_be, 1e-6) << c.name;
    EXPECT_LT(small_be, 1e-8) << c.name;
    // (the three-step stencil of the momentum-interpolation flux covers all 49 cells of this grid)
    if (c.scene.numerics.regularisation.coupled_rhie_chow == 0) {
      EXPECT_LT(colours, kVars * d.num_cells()) << "the colouring saves nothing";
    }
  }
}

TEST(CoupledStep, RigidRotationIsAnExactZeroOfTheStokesResidual) {
  // Known answer: uniform alpha_s, solids in rigid rotation with the wall, no gravity, no inertia:
  // zero strain rate (the least-squares gradient is exact for a linear field), uniform p_s, zero
  // wall slip, and a divergence-free flux, so every row of F vanishes.
  for (const char* wall : {"johnson_jackson", "no_slip", "free_slip"}) {
    Scene s;
    s.wall.solids = wall;
    s.operation.rpm = 42.0;
    DiscretisationOptions opt;
    opt.gravity.setZero();
    opt.inertia = false;
    const Discretisation d(s, DrumMesh::build(s.drum.radius(), 0.01), opt);
    const Eigen::VectorXd x = rigid_state(d, 0.3);
    const Residual R(d, solids_volume(d.mesh(), x));
    const double steady = scaled_max(R, R(x));
    BackwardEulerTerms be{x, 1e-3};
    const double step = scaled_max(R, R(x, &be), &be);
    // The same state with inertia: the centripetal force is not balanced by a uniform p_s, so F
    // is not zero (the check above can fail).
    DiscretisationOptions opt_i = opt;
    opt_i.inertia = true;
    const Discretisation di(s, DrumMesh::build(s.drum.radius(), 0.01), opt_i);
    const Residual Ri(di, solids_volume(di.mesh(), x));
    const double with_inertia = scaled_max(Ri, Ri(x));
    std::printf("[coupled rigid] %s wall, 42 rpm, %d cells: max scaled |F| = %.2e (steady), %.2e (backward "
                "Euler); with inertia %.2e\n",
                wall, d.num_cells(), steady, step, with_inertia);
    EXPECT_LT(steady, 1e-12) << wall;
    EXPECT_LT(step, 1e-12) << wall;
    EXPECT_GT(with_inertia, 1e-4) << wall;
  }
}

namespace {
/// Smooth nonlinear problem: full drum at alpha_s 0.3, 20 rpm, inertia on, no gravity, Theta
/// pinned at 0.02 m2/s2 (floor = cap), proposed friction mu_fr = k p_s, Johnson-Jackson wall with
/// both parts. Its steady state is rigid rotation with a radial alpha_s(r) whose p_s carries the
/// centripetal force.
Scene spinning_scene() {
  Scene s;
  s.models.friction.blend_width = 0.02;
  s.numerics.regularisation.theta_min_m2s2 = 0.02;
  s.numerics.regularisation.theta_max_m2s2 = 0.02 * (1 + 1e-9);
  return s;
}
DiscretisationOptions no_gravity() {
  DiscretisationOptions o;
  o.gravity.setZero();
  return o;
}
double max_rigid_deviation(const Discretisation& d, const Eigen::VectorXd& x) {
  const Eigen::VectorXd r = rigid_state(d, 0.0);
  double worst = 0;
  for (int c = 0; c < d.num_cells(); ++c)
    worst = std::max(worst, std::hypot(x[kVars * c + 1] - r[kVars * c + 1], x[kVars * c + 2] - r[kVars * c + 2]));
  return worst / (d.scene().operation.omega() * d.mesh().radius());
}
/// Largest spread of alpha_s within a ring (exact answer: 0, alpha_s depends on r only).
double ring_spread(const Discretisation& d, const Eigen::VectorXd& x) {
  const DrumMesh& m = d.mesh();
  double worst = 0;
  for (int j = 0; j < m.n_r(); ++j) {
    double lo = 1, hi = 0;
    for (int i = 0; i < m.n_theta(); ++i) {
      lo = std::min(lo, x[kVars * m.cell(j, i)]);
      hi = std::max(hi, x[kVars * m.cell(j, i)]);
    }
    worst = std::max(worst, hi - lo);
  }
  return worst;
}
}  // namespace

TEST(CoupledStep, NewtonConvergesQuadraticallyFromAPerturbedStart) {
  const Scene s = spinning_scene();
  const Discretisation d(s, DrumMesh::build(s.drum.radius(), 0.01), no_gravity());
  const Residual R(d, solids_volume(d.mesh(), rigid_state(d, 0.3)));
  const double wR = s.operation.omega() * s.drum.radius();
  Eigen::VectorXd x = perturbed(d, 0.3, 0.01, 0.05 * wR, 11);
  NewtonOptions opt;
  opt.tol = 1e-13;
  const NewtonReport rep = newton_solve(R, x, opt);
  std::printf("[coupled newton] %d cells, %d colours: %s after %d iterations; scaled residuals:", d.num_cells(),
              rep.colours, rep.converged ? "converged" : rep.reason.c_str(), rep.iterations);
  for (double r : rep.residual_history) std::printf(" %.2e", r);
  std::printf("\n[coupled newton] ratios r_{k+1} / r_k^2:");
  for (size_t k = 0; k + 1 < rep.residual_history.size(); ++k)
    std::printf(" %.2e", rep.residual_history[k + 1] / std::pow(rep.residual_history[k], 2));
  std::printf("\n[coupled newton] solution: max |u - omega x r| = %.2e omega R, alpha_s spread within a ring %.2e, "
              "alpha_s in [%.5f, %.5f]\n",
              max_rigid_deviation(d, x), ring_spread(d, x), x(Eigen::seqN(0, d.num_cells(), kVars)).minCoeff(),
              x(Eigen::seqN(0, d.num_cells(), kVars)).maxCoeff());
  ASSERT_TRUE(rep.converged) << rep.reason;
  // Quadratic convergence over the last iterations whose residual is above round-off.
  const auto& h = rep.residual_history;
  int checked = 0;
  for (size_t k = 0; k + 1 < h.size(); ++k) {
    if (h[k] > 0.1 || h[k + 1] < 1e-13) continue;  // not yet in the basin / at round-off
    EXPECT_LE(h[k + 1], 2.0 * h[k] * h[k]) << "iteration " << k;
    ++checked;
  }
  EXPECT_GE(checked, 2);
  // The steady state is rigid rotation with alpha_s(r).
  EXPECT_LT(max_rigid_deviation(d, x), 1e-9);
  EXPECT_LT(ring_spread(d, x), 1e-10);
}

TEST(CoupledStep, PseudoTransientContinuationFromRest) {
  // Cold start: solids at rest, uniform alpha_s, the no-slip wall starts turning. Switched
  // evolution relaxation reaches rigid rotation. (With the Johnson-Jackson wall it does not yet,
  // see docs/coupled-step.md.)
  Scene s = spinning_scene();
  s.wall.solids = "no_slip";
  const Discretisation d(s, DrumMesh::build(s.drum.radius(), 0.01), no_gravity());
  Eigen::VectorXd x = rigid_state(d, 0.3);
  for (int c = 0; c < d.num_cells(); ++c) x[kVars * c + 1] = x[kVars * c + 2] = 0.0;
  const Residual R(d, solids_volume(d.mesh(), x));
  NewtonOptions opt;
  opt.tol = 1e-12;
  opt.pseudo_transient = true;
  opt.ptc_dtau0 = 1e-2;
  const NewtonReport rep = newton_solve(R, x, opt);
  std::printf("[coupled ptc] from rest: %s after %d iterations (%d with a finite pseudo-time step); "
              "Jacobian %.3f s, LU %.3f s, %ld residual evaluations; residuals:",
              rep.converged ? "converged" : rep.reason.c_str(), rep.iterations, rep.continuation_steps, rep.jacobian_s,
              rep.factorisation_s, rep.residual_evaluations);
  for (double r : rep.residual_history) std::printf(" %.1e", r);
  std::printf("\n");
  ASSERT_TRUE(rep.converged) << rep.reason;
  EXPECT_GT(rep.continuation_steps, 0);
  EXPECT_LT(max_rigid_deviation(d, x), 1e-9);
}

namespace {
struct CouetteRow {
  int n_r = 0, n_theta = 0;
  double r_in = 0, l2 = 0, radial = 0;
  int iterations = 0;
  bool converged = false;
};
/// Circular Couette flow (physics notes, section 5) with the set-up of
/// SolverAnalytic.CircularCouetteFlowInAnAnnulusWithItsOrder: the rings up to n_r / 2 and the
/// centre cell held at rest by a Brinkman sink (1e12 kg m-3 s-1), the no-slip wall turning at
/// omega, uniform known viscosity (friction none, Theta pinned at 0.02 m2/s2, d = 1 cm), Stokes
/// flow (no inertia, no gravity). Exact: u_theta = A r + B / r with u_theta(r_in) = 0,
/// u_theta(R) = omega R, r_in the centroid radius of the outermost held ring.
CouetteRow couette(int n_r, int n_theta) {
  Scene s;
  s.particles.diameter_m = 0.01;
  s.models.friction.model = "none";
  s.wall.solids = "no_slip";
  s.numerics.regularisation.theta_min_m2s2 = 0.02;
  s.numerics.regularisation.theta_max_m2s2 = 0.02 * (1 + 1e-9);
  DrumMesh mesh = grid(s.drum.radius(), n_r, n_theta);
  DiscretisationOptions opt;
  opt.gravity.setZero();
  opt.inertia = false;
  opt.momentum_sink.assign(mesh.num_cells(), 0.0);
  const int held = n_r / 2;
  CouetteRow out{n_r, n_theta};
  int count = 0;
  for (int c = 0; c < mesh.num_cells(); ++c) {
    if (mesh.ring_of(c) > held) continue;
    opt.momentum_sink[c] = 1e12;
    if (mesh.ring_of(c) == held) {
      out.r_in += mesh.centroid(c).norm();
      ++count;
    }
  }
  out.r_in /= count;
  const Discretisation d(s, std::move(mesh), opt);
  Eigen::VectorXd x = rigid_state(d, 0.3);
  for (int c = 0; c < d.num_cells(); ++c) x[kVars * c + 1] = x[kVars * c + 2] = 0.0;
  const Residual R(d, solids_volume(d.mesh(), x));
  NewtonOptions nopt;
  nopt.tol = 1e-12;
  const NewtonReport rep = newton_solve(R, x, nopt);
  out.converged = rep.converged;
  out.iterations = rep.iterations;
  const double R0 = s.drum.radius(), w = s.operation.omega();
  const double A = w * R0 * R0 / (R0 * R0 - out.r_in * out.r_in), B = -A * out.r_in * out.r_in;
  double sum = 0, area = 0;
  const DrumMesh& m = d.mesh();
  for (int c = 0; c < m.num_cells(); ++c) {
    if (m.ring_of(c) <= held) continue;
    const Eigen::Vector2d p = m.centroid(c);
    const double r = p.norm(), ux = x[kVars * c + 1], uy = x[kVars * c + 2];
    const double ut = (-ux * p.y() + uy * p.x()) / r, ur = (ux * p.x() + uy * p.y()) / r;
    const double e = (ut - (A * r + B / r)) / (w * R0);
    sum += m.area(c) * e * e;
    area += m.area(c);
    out.radial = std::max(out.radial, std::abs(ur) / (w * R0));
  }
  out.l2 = std::sqrt(sum / area);
  return out;
}
}  // namespace

TEST(CoupledStep, CouetteFlowConvergesAtSecondOrder) {
  std::vector<CouetteRow> rows;
  for (auto [nr, nt] : {std::pair{4, 16}, std::pair{8, 32}, std::pair{16, 64}}) rows.push_back(couette(nr, nt));
  std::printf("[coupled couette] n_r n_theta  r_in/R   Newton  L2 error / (omega R)  max |u_r| / (omega R)\n");
  for (const auto& r : rows)
    std::printf("[coupled couette] %3d %5d   %.4f  %s %d   %.3e   %.2e\n", r.n_r, r.n_theta, r.r_in / 0.05,
                r.converged ? "ok" : "FAILED", r.iterations, r.l2, r.radial);
  const double p1 = std::log2(rows[0].l2 / rows[1].l2), p2 = std::log2(rows[1].l2 / rows[2].l2);
  std::printf("[coupled couette] observed order %.3f, %.3f\n", p1, p2);
  for (const auto& r : rows) {
    EXPECT_TRUE(r.converged);
    EXPECT_LT(r.radial, 1e-9);
  }
  EXPECT_GT(p1, 1.7);
  EXPECT_GT(p2, 1.7);
}

TEST(CoupledStep, RefusesTheTransportedGranularTemperatureNamingTheKey) {
  Scene s;
  s.models.granular_temperature.model = "transport";
  try {
    const Discretisation d(s, DrumMesh::build(s.drum.radius(), 0.02));
    FAIL() << "accepted a transported Theta";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("models.granular_temperature.model"), std::string::npos) << e.what();
  }
}

TEST(CoupledStep, BackwardEulerStepsConserveTheVolumeAndReachTheSteadyState) {
  // F(x; x_old, dt): every continuity row keeps its equation, and the face fluxes telescope, so a
  // converged step conserves sum alpha_s A to the Newton tolerance. Steps of a growing size from a
  // perturbed start reach the steady state the steady residual has (its volume row set to the
  // same volume).
  const Scene s = spinning_scene();
  const Discretisation d(s, DrumMesh::build(s.drum.radius(), 0.01), no_gravity());
  const double wR = s.operation.omega() * s.drum.radius();
  Eigen::VectorXd x = perturbed(d, 0.3, 0.01, 0.05 * wR, 13);
  const double v0 = solids_volume(d.mesh(), x);
  const Residual R(d, v0);
  NewtonOptions opt;
  opt.tol = 1e-12;
  double dt = 1e-3, worst_volume = 0;
  int steps = 0, newton_its = 0;
  for (; steps < 30; ++steps, dt *= 1.5) {
    BackwardEulerTerms be{x, dt};
    const NewtonReport rep = newton_solve(R, x, opt, &be);
    ASSERT_TRUE(rep.converged) << "step " << steps << ": " << rep.reason;
    newton_its += rep.iterations;
    worst_volume = std::max(worst_volume, std::abs(solids_volume(d.mesh(), x) - v0) / v0);
  }
  const double steady_residual = scaled_max(R, R(x));
  std::printf("[coupled backward Euler] %d steps (dt 1e-3 s growing 1.5x to %.0f s), %d Newton iterations: largest "
              "relative volume change %.2e; steady residual of the last state %.2e\n",
              steps, dt / 1.5, newton_its, worst_volume, steady_residual);
  EXPECT_LT(worst_volume, 1e-12);
  EXPECT_LT(steady_residual, 1e-9);
  EXPECT_LT(max_rigid_deviation(d, x), 1e-8);
}

TEST(CoupledStep, SmoothSwitchesApproachTheirSharpLimits) {
  // alpha_+: above max(x, 0) by at most eps / 2 (at x = 0), positive for x < 0, exact at eps = 0.
  for (double eps : {1e-2, 1e-3, 1e-4}) {
    double worst = 0;
    for (double xv = -0.1; xv <= 0.7; xv += 1e-4) {
      const double d = smooth_alpha_floor(xv, eps) - std::max(xv, 0.0);
      EXPECT_GT(d, 0.0) << xv;
      worst = std::max(worst, d);
    }
    EXPECT_NEAR(worst, eps / 2, 1e-3 * eps) << eps;
    EXPECT_NEAR(smooth_alpha_floor(0.5, eps), 0.5, eps * eps);
  }
  EXPECT_EQ(smooth_alpha_floor(-0.2, 0.0), 0.0);
  EXPECT_EQ(smooth_alpha_floor(0.3, 0.0), 0.3);
  // Dilute weight: the step H(alpha - alpha_d) ten widths away from alpha_d, and at width 0.
  for (double delta : {1e-3, 1e-4, 1e-5}) {
    EXPECT_LT(1.0 - dilute_weight(1e-2 + 10 * delta, 1e-2, delta), 1e-8);
    EXPECT_LT(dilute_weight(1e-2 - 10 * delta, 1e-2, delta), 1e-8);
    EXPECT_DOUBLE_EQ(dilute_weight(1e-2, 1e-2, delta), 0.5);
  }
  EXPECT_EQ(dilute_weight(0.02, 0.01, 0.0), 1.0);
  EXPECT_EQ(dilute_weight(0.005, 0.01, 0.0), 0.0);
  // Smooth upwinding: first-order upwind for |U| >> u_w, the linear interpolation at U = 0 and
  // for u_w -> inf.
  const double aP = 0.6, aN = 0.1, w = 0.4;
  for (double uw : {1e-2, 1e-3, 1e-4}) {
    EXPECT_NEAR(smooth_upwind_alpha(aP, aN, w, smooth_upwind_sign(100 * uw, uw)), aP, 1e-4 * (aP - aN));
    EXPECT_NEAR(smooth_upwind_alpha(aP, aN, w, smooth_upwind_sign(-100 * uw, uw)), aN, 1e-4 * (aP - aN));
    EXPECT_DOUBLE_EQ(smooth_upwind_alpha(aP, aN, w, smooth_upwind_sign(0.0, uw)), w * aP + (1 - w) * aN);
  }
  EXPECT_NEAR(smooth_upwind_alpha(aP, aN, w, smooth_upwind_sign(0.1, 1e6)), w * aP + (1 - w) * aN, 1e-7);
  EXPECT_EQ(smooth_upwind_alpha(aP, aN, w, smooth_upwind_sign(0.1, 0.0)), aP);
  // Smooth cap and floor (p-norms, n = 1 / w): 2^-w c and 2^w f at the bound, within a relative
  // (x / c)^n / n of x far below the cap (so Theta ~ 1e-8 under a 0.1 cap is not shifted), the
  // bound far beyond it, never on the wrong side of the sharp form, and min / max at w = 0.
  for (double wc : {0.1, 0.05, 0.01}) {
    EXPECT_NEAR(smooth_cap(1e4, 1e4, wc), std::pow(2.0, -wc) * 1e4, 1e-9 * 1e4);
    EXPECT_NEAR(smooth_floor(1e-8, 1e-8, wc), std::pow(2.0, wc) * 1e-8, 1e-9 * 1e-8);
    EXPECT_NEAR(smooth_cap(1e-8, 0.1, wc), 1e-8, 1e-12 * 1e-8);
    EXPECT_NEAR(smooth_cap(0.05, 0.1, wc), 0.05, 0.05 * std::pow(0.5, 1.0 / wc) * wc * 1.01);
    EXPECT_NEAR(smooth_cap(1e8, 1e4, wc), 1e4, 1e-12 * 1e4);
    EXPECT_NEAR(smooth_floor(0.02, 1e-8, wc), 0.02, 1e-12 * 0.02);
    for (double xv : {1e-9, 1e-6, 1e-2, 0.09, 0.1, 0.11, 10.0}) {
      EXPECT_LE(smooth_cap(xv, 0.1, wc), std::min(xv, 0.1)) << xv;
      EXPECT_GE(smooth_floor(xv, 1e-8, wc), std::max(xv, 1e-8)) << xv;
    }
  }
  EXPECT_EQ(smooth_cap(2e4, 1e4, 0.0), 1e4);
  EXPECT_EQ(smooth_cap(5e3, 1e4, 0.0), 5e3);
  EXPECT_EQ(smooth_floor(0.0, 1e-8, 0.0), 1e-8);
  EXPECT_EQ(smooth_floor(0.02, 1e-8, 0.0), 0.02);
}

TEST(CoupledStep, EmptyCellsTakeTheDiluteConditionAndTheJacobianIsRegular) {
  // The part-filled drum (default scene, 10 mm, flat bed, random velocities). With the sharp
  // floor (eps = 0) every physical term of an empty cell with empty neighbours vanishes, so its
  // momentum rows are exactly (1 - w(0)) S (mean of the neighbours' velocities - u). Without the
  // dilute condition these rows were identically zero and the Jacobian singular; with it KLU
  // factorises the steady Jacobian and solves to its residual check.
  Scene s = load_scene(std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml",
                       {"models.granular_temperature.model=algebraic", "numerics.cell_size_m=0.01",
                        "numerics.regularisation.coupled_alpha_floor_width=0"});
  TwoFluidSolver bed(s);
  bed.initialise_flat_bed();
  const Discretisation d(s, bed.mesh());
  Eigen::VectorXd x = perturbed(d, 0.0, 0.0, 0.05, 21);
  for (int c = 0; c < d.num_cells(); ++c) x[kVars * c] = bed.field().alpha_s[c];
  const Residual R(d, solids_volume(d.mesh(), x));
  const Eigen::VectorXd F = R(x);
  const auto& reg = s.numerics.regularisation;
  const double w0 = dilute_weight(0.0, reg.coupled_dilute_alpha, reg.coupled_dilute_width);
  int checked = 0;
  double worst = 0;
  for (int c = 1; c < d.num_cells(); ++c) {
    const std::vector<int> nb = d.mesh().neighbours(c);
    bool empty = x[kVars * c] == 0.0;
    for (int k : nb) empty = empty && x[kVars * k] == 0.0;
    if (!empty || static_cast<int>(nb.size()) != 4) continue;  // interior cells only (no wall face)
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (int k : nb) mean += Eigen::Vector2d(x[kVars * k + 1], x[kVars * k + 2]) / nb.size();
    const double S = dilute_relaxation_coefficient(s.particles.density_kgm3, s.particles.alpha_max, kGravity,
                                                   d.mesh().area(c), d.velocity_scale());
    const Eigen::Vector2d expect = (1 - w0) * S * (mean - Eigen::Vector2d(x[kVars * c + 1], x[kVars * c + 2]));
    worst = std::max(worst, (Eigen::Vector2d(F[kVars * c + 1], F[kVars * c + 2]) - expect).norm() / expect.norm());
    ++checked;
  }
  std::printf("[coupled empty cells] %d empty interior cells: momentum rows = the dilute condition to %.1e\n", checked,
              worst);
  EXPECT_GT(checked, 10);
  EXPECT_LT(worst, 1e-12);
  ColouredJacobian jac(R);
  KluRefactorLU lu;
  ASSERT_TRUE(lu.factorize(jac.evaluate(x))) << "singular steady Jacobian on the part-filled drum";
  EXPECT_EQ(lu.solve(-F).size(), F.size());
}


TEST(CoupledStep, SlopesOfTheSmoothSwitchesMatchCentralDifferences) {
  // d alpha_+ / dx and dw / d alpha (the accumulation Jacobian's factors) against central
  // differences of the functions themselves; their sharp limits H(x) and 0.
  for (double eps : {1e-2, 1e-3}) {
    for (double xv : {-0.05, -1e-3, 0.0, 2e-4, 0.3}) {
      const double h = 1e-4 * eps;
      const double fd = (smooth_alpha_floor(xv + h, eps) - smooth_alpha_floor(xv - h, eps)) / (2 * h);
      EXPECT_NEAR(smooth_alpha_floor_slope(xv, eps), fd, 1e-7) << eps << " " << xv;
    }
  }
  EXPECT_EQ(smooth_alpha_floor_slope(0.2, 0.0), 1.0);
  EXPECT_EQ(smooth_alpha_floor_slope(-0.2, 0.0), 0.0);
  for (double delta : {1e-3, 2.5e-4}) {
    for (double a : {0.0, 9e-4, 1e-3, 1.2e-3, 0.5}) {
      const double h = 1e-4 * delta;
      const double fd = (dilute_weight(a + h, 1e-3, delta) - dilute_weight(a - h, 1e-3, delta)) / (2 * h);
      EXPECT_NEAR(dilute_weight_slope(a, 1e-3, delta), fd, 1e-6 / delta) << delta << " " << a;
    }
  }
  EXPECT_EQ(dilute_weight_slope(1e-3, 1e-3, 0.0), 0.0);
}

TEST(CoupledStep, AccumulationJacobianCarriesAllOfTheBackwardEulerStepsDependenceOnDt) {
  // J(x; x_old, dt) = J_rest(x) + accumulation_jacobian(x, x_old) / dt: the coloured Jacobians at
  // two step sizes differ by exactly (1 / dt1 - 1 / dt2) times it. The part-filled drum (flat bed,
  // random velocities), so dilute, surface and packed cells and both momentum terms are covered.
  Scene s = load_scene(std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml",
                       {"models.granular_temperature.model=algebraic", "numerics.cell_size_m=0.01",
                        "models.friction.blend_width=0.01", "numerics.regularisation.coupled_dilute_width=0.01"});
  TwoFluidSolver bed(s);
  bed.initialise_flat_bed();
  const Discretisation d(s, bed.mesh());
  Eigen::VectorXd x = perturbed(d, 0.0, 0.0, 0.05, 31), x_old = perturbed(d, 0.0, 0.0, 0.05, 32);
  for (int c = 0; c < d.num_cells(); ++c) {
    x[kVars * c] = bed.field().alpha_s[c] * (1.0 + 0.01 * std::sin(c));
    x_old[kVars * c] = bed.field().alpha_s[c];
  }
  const Residual R(d, solids_volume(d.mesh(), x));
  ColouredJacobian jac(R);
  const double dt1 = 1e-3, dt2 = 4e-3;
  const BackwardEulerTerms be1{x_old, dt1}, be2{x_old, dt2};
  const Eigen::SparseMatrix<double> J1 = jac.evaluate(x, &be1), J2 = jac.evaluate(x, &be2);
  const Eigen::SparseMatrix<double> G = R.accumulation_jacobian(x, x_old, J1);
  const Eigen::SparseMatrix<double> D = J1 - J2 - (1.0 / dt1 - 1.0 / dt2) * G;
  const Eigen::SparseMatrix<double> dJ = J1 - J2;
  const double scale = dJ.coeffs().cwiseAbs().maxCoeff();
  const double worst = D.coeffs().cwiseAbs().maxCoeff();
  std::printf("[coupled accumulation] %d cells: max |J(dt1) - J(dt2) - (1/dt1 - 1/dt2) G| = %.2e of max |J(dt1) - J(dt2)|\n",
              d.num_cells(), worst / scale);
  EXPECT_GT(scale, 0.0);
  EXPECT_LT(worst, 1e-6 * scale);
}

TEST(CoupledStep, ModifiedNewtonReachesNewtonsRootWithFewerJacobians) {
  // NewtonOptions::jacobian_max_age > 1 with a JacobianCache across backward-Euler steps and the
  // final steady solve: the same states as Newton's to the tolerance, and fewer fresh Jacobians.
  const Scene s = spinning_scene();
  const Discretisation d(s, DrumMesh::build(s.drum.radius(), 0.01), no_gravity());
  const double wR = s.operation.omega() * s.drum.radius();
  const Eigen::VectorXd x0 = perturbed(d, 0.3, 0.01, 0.05 * wR, 13);
  const Residual R(d, solids_volume(d.mesh(), x0));
  struct Run {
    Eigen::VectorXd x;
    int iterations = 0, jacobians = 0;
  };
  auto run = [&](int age) {
    Run out{x0};
    NewtonOptions opt;
    opt.tol = 1e-12;
    opt.max_iterations = 100;
    opt.jacobian_max_age = age;
    JacobianCache cache;
    double dt = 1e-3;
    for (int step = 0; step < 12; ++step, dt *= 2) {
      BackwardEulerTerms be{out.x, dt};
      const NewtonReport rep = newton_solve(R, out.x, opt, &be, &cache);
      EXPECT_TRUE(rep.converged) << "age " << age << ", step " << step << ": " << rep.reason;
      out.iterations += rep.iterations;
      out.jacobians += rep.jacobian_evaluations;
    }
    const NewtonReport steady = newton_solve(R, out.x, opt, nullptr, &cache);
    EXPECT_TRUE(steady.converged) << "age " << age << ": " << steady.reason;
    out.iterations += steady.iterations;
    out.jacobians += steady.jacobian_evaluations;
    return out;
  };
  const Run newton = run(1), modified = run(10);
  const double diff = (newton.x - modified.x).cwiseQuotient(R.unknown_scale()).lpNorm<Eigen::Infinity>();
  std::printf("[coupled modified newton] Newton: %d solves, %d Jacobians; modified (age 10): %d solves, %d Jacobians; "
              "max scaled state difference %.2e\n", newton.iterations, newton.jacobians, modified.iterations,
              modified.jacobians, diff);
  EXPECT_EQ(newton.jacobians, newton.iterations);
  EXPECT_LT(modified.jacobians, newton.jacobians / 2);
  EXPECT_LT(diff, 1e-9);
}
