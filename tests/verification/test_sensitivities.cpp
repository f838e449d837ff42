// Gradient check of the steady sensitivities (solver/coupled/sensitivity.hpp,
// solver/core/coupled_sensitivity.hpp; docs/sensitivities.md), as Ceres' GradientChecker does for
// a cost function: the exact derivatives against central differences of fully re-solved steady
// states. Case 06 at 20 rpm on the 10 mm grid, algebraic Theta (the coupled route's scene of the
// regression test CoupledRunCli), solved cold once for the whole suite.
//  - state: dx/dp = -J^-1 dF/dp against (x*(p + h) - x*(p - h)) / 2h (h = 1e-5 p), every state
//    re-solved by Newton to a scaled residual of 1e-12 from x*(p); relative error (max norm)
//    below 1e-4;
//  - outputs: the angle of repose, the active layer and every valid profile sample against the
//    diagnostics of those re-solved states; relative error below 1e-2 (of the output's largest
//    derivative over the keys, for the profile of its largest sample);
//  - the adjoint gives the forward sensitivities' numbers for linear functionals of the state;
//  - reusing a warm solve's factorised Jacobian with iterative refinement gives the fresh one's;
//  - a key that is not in the coupled residual is reported as such, with NaN, never a zero.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <memory>
#include <random>

#include "common/input_error.hpp"
#include "core/coupled_sensitivity.hpp"
#include "core/coupled_steady.hpp"
#include "coupled/newton.hpp"
#include "coupled/sensitivity.hpp"
#include "diagnostics/bed_diagnostics.hpp"
#include "scene/scene_io.hpp"
#include "scene/schema.hpp"

using namespace drumcal;
using coupled::kVars;

namespace {

const std::vector<std::string> kKeys = {"models.friction.k_lo",    "models.friction.k_hi",
                                        "models.friction.alpha_split", "wall.specularity",
                                        "wall.friction_angle_deg", "particles.restitution"};

struct Solved {
  Scene scene;
  DrumMesh mesh;
  Eigen::VectorXd x;
  double volume = 0;
  FlowField field;
};

Scene case06() {
  return load_scene(std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml",
                    {"models.granular_temperature.model=algebraic", "models.friction.blend_width=0.01",
                     "numerics.regularisation.theta_dilute_blend=1", "numerics.initial_bed=lithostatic",
                     "numerics.cell_size_m=0.01", "numerics.mode=steady", "numerics.step=coupled"});
}


/// The cold solve (10 s) once per test process, and once per suite run through a state file in
/// the test temp folder (each test of the suite is its own process): a loaded state is used only
/// if it is still a steady state of the scene to kCoupledSteadyTol; else it is solved again.
const Solved& solved() {
  static std::unique_ptr<Solved> s;
  if (s) return *s;
  Scene scene = case06();
  DrumMesh mesh = DrumMesh::build(scene.drum.radius(), scene.numerics.cell_size_m);
  const std::string file = ::testing::TempDir() + "drumcal_sensitivities_case06_10mm_" +
                           std::to_string(std::hash<std::string>{}(scene_to_toml(scene))) + ".bin";
  Eigen::VectorXd x(kVars * mesh.num_cells());
  bool loaded = false;
  if (std::ifstream in{file, std::ios::binary}) {
    in.read(reinterpret_cast<char*>(x.data()), static_cast<std::streamsize>(x.size() * sizeof(double)));
    if (in.gcount() == static_cast<std::streamsize>(x.size() * sizeof(double)) && x.allFinite()) {
      const coupled::Discretisation d(scene, mesh);
      const coupled::Residual R(d, coupled::solids_volume(mesh, x));
      loaded = (R(x).array() / R.row_scale().array()).abs().maxCoeff() <= kCoupledSteadyTol;
    }
  }
  if (!loaded) {
    const CoupledSteadyOutcome o = solve_coupled_steady(scene, nullptr);
    EXPECT_TRUE(o.report.converged) << o.report.reason;
    x = coupled_state(o.field);
    std::printf("[sensitivities] cold solve: %s, %.2f s\n", o.report.route.c_str(), o.report.wall_time_s);
    const std::string tmp = file + ".tmp" + std::to_string(::getpid());
    {
      std::ofstream out(tmp, std::ios::binary);
      out.write(reinterpret_cast<const char*>(x.data()), static_cast<std::streamsize>(x.size() * sizeof(double)));
    }
    std::rename(tmp.c_str(), file.c_str());
  }
  const FlowField field = solids_field(x);
  const double volume = coupled::solids_volume(mesh, x);
  s = std::make_unique<Solved>(Solved{scene, std::move(mesh), x, volume, field});
  return *s;
}

/// The steady state at key = value, by Newton from x to a scaled residual of 1e-12.
Eigen::VectorXd resolve(const Solved& s, const std::string& key, double value) {
  Scene sc = s.scene;
  apply_parameter(sc, key, value, "test");
  const coupled::Discretisation d(sc, s.mesh);
  coupled::NewtonOptions o;
  o.tol = 1e-12;
  o.max_iterations = 30;
  Eigen::VectorXd x = s.x;
  const coupled::NewtonReport r = coupled::newton_solve(coupled::Residual(d, s.volume), x, o);
  EXPECT_TRUE(r.converged) << key << " = " << value << ": " << r.reason;
  return x;
}

double file_value(const Scene& s, const std::string& key) {
  Scene c = s;
  const KeyInfo* k = find_key(key);
  return *k->f(c) / k->to_si;
}

struct Outputs {
  double angle, active_layer;
  std::vector<double> profile;  ///< valid samples' u_t (NaN where not valid)
};
Outputs measure(const Solved& s, const Eigen::VectorXd& x) {
  const FlowField f = solids_field(x);
  const BedDiagnostics d =
      compute_bed_diagnostics(s.mesh, f.alpha_s, f.us_x, f.us_y, s.scene.operation.omega(), s.scene.diagnostics);
  Outputs o{d.surface.ok ? d.surface.angle_deg : NAN, d.active_layer.ok ? d.active_layer.thickness_m : NAN, {}};
  for (const auto& p : d.profile) o.profile.push_back(p.valid ? p.u_t : NAN);
  return o;
}

}  // namespace

TEST(Sensitivities, StateAndOutputsMatchCentralDifferencesOfReSolvedStates) {
  const Solved& s = solved();
  const CoupledSensitivities cs = coupled_sensitivities(s.scene, s.field, kKeys);
  ASSERT_TRUE(cs.ok) << cs.reason;
  std::printf("[sensitivities] dF/dp %.3f s, Jacobian %.3f s, LU %.3f s, %zu solves %.4f s, diagnostics %.3f s, "
              "total %.3f s; %d outputs with a kink\n",
              cs.dF_dp_s, cs.jacobian_s, cs.factorisation_s, kKeys.size(), cs.solve_s, cs.diagnostics_s,
              cs.wall_time_s, cs.kinks);
  const Outputs base = measure(s, s.x);
  for (size_t j = 0; j < kKeys.size(); ++j) {
    EXPECT_EQ(cs.key_status[j], "ok") << kKeys[j];
    const double p = file_value(s.scene, kKeys[j]);
    // Relative step 1e-5: the re-solved difference's truncation error falls as h^2 toward the
    // exact derivative (restitution, the most curved key: state errors 8.4e-3, 9.8e-5, 1.4e-6 at
    // 1e-3, 1e-4, 1e-5), its solve error is about 1e-12 / 1e-5.
    const double h = 1e-5 * p;
    const Eigen::VectorXd xp = resolve(s, kKeys[j], p + h), xm = resolve(s, kKeys[j], p - h);
    const Eigen::VectorXd fd = (xp - xm) / (2 * h);
    const Eigen::VectorXd ex = cs.dx_dp.col(static_cast<Eigen::Index>(j));
    const double state_err = (fd - ex).lpNorm<Eigen::Infinity>() / ex.lpNorm<Eigen::Infinity>();
    const Outputs op = measure(s, xp), om = measure(s, xm);
    const double angle_fd = (op.angle - om.angle) / (2 * h);
    const double angle_err = std::abs(angle_fd - cs.angle.d[j]) / std::abs(angle_fd);
    const double al_fd = (op.active_layer - om.active_layer) / (2 * h);
    const double al_err = std::abs(al_fd - cs.active_layer.d[j]) / std::abs(al_fd);
    double prof_max = 0, prof_diff = 0;
    int k = 0;
    for (size_t i = 0; i < base.profile.size(); ++i) {
      if (!std::isfinite(base.profile[i])) continue;
      ASSERT_LT(k, static_cast<int>(cs.profile.size()));
      const double d_fd = (op.profile[i] - om.profile[i]) / (2 * h);
      prof_max = std::max(prof_max, std::abs(d_fd));
      prof_diff = std::max(prof_diff, std::abs(d_fd - cs.profile[k].d[j]));
      ++k;
    }
    EXPECT_EQ(k, static_cast<int>(cs.profile.size()));
    std::printf("[sensitivities] %-26s state rel. error %.2e | d angle/dp %+.5g (fd %+.5g, rel. error %.2e) | "
                "d active layer/dp rel. error %.2e | profile rel. error %.2e\n",
                kKeys[j].c_str(), state_err, cs.angle.d[j], angle_fd, angle_err, al_err, prof_diff / prof_max);
    EXPECT_LT(state_err, 1e-4) << kKeys[j];
    EXPECT_LT(angle_err, 1e-2) << kKeys[j];
    EXPECT_LT(al_err, 1e-2) << kKeys[j];
    EXPECT_LT(prof_diff / prof_max, 1e-2) << kKeys[j];
  }
}

TEST(Sensitivities, AdjointGivesTheForwardSensitivitiesOfLinearFunctionals) {
  const Solved& s = solved();
  const coupled::Discretisation d(s.scene, s.mesh);
  const coupled::Residual R(d, s.volume);
  Eigen::MatrixXd dFdp(s.x.size(), static_cast<Eigen::Index>(kKeys.size()));
  for (size_t j = 0; j < kKeys.size(); ++j)
    dFdp.col(static_cast<Eigen::Index>(j)) =
        coupled::residual_parameter_derivative(s.scene, s.mesh, s.volume, s.x, kKeys[j]).dF_dp;
  coupled::SteadyLinearisation lin;
  ASSERT_TRUE(lin.factorise(R, s.x)) << lin.reason;
  const Eigen::MatrixXd S = lin.forward(dFdp);
  ASSERT_EQ(S.cols(), dFdp.cols());
  const double forward_s = lin.solve_s;
  // Three functionals g = c^T x: random weights, the mean tangential velocity, one cell's alpha.
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(s.x.size(), 3);
  std::mt19937 gen(7);
  std::normal_distribution<double> N(0.0, 1.0);
  for (Eigen::Index i = 0; i < C.rows(); ++i) C(i, 0) = N(gen);
  for (int c = 0; c < s.mesh.num_cells(); ++c) {
    const Eigen::Vector2d p = s.mesh.centroid(c);
    C(kVars * c + 1, 1) = -p.y();
    C(kVars * c + 2, 1) = p.x();
  }
  C(kVars * (s.mesh.num_cells() / 2), 2) = 1.0;
  const Eigen::MatrixXd forward = C.transpose() * S;
  const Eigen::MatrixXd adjoint = lin.adjoint(C, dFdp);
  ASSERT_EQ(adjoint.rows(), 3);
  const double adjoint_s = lin.solve_s - forward_s;
  const double err = (forward - adjoint).cwiseAbs().maxCoeff() / forward.cwiseAbs().maxCoeff();
  std::printf("[sensitivities] adjoint against forward: relative difference %.2e; %ld keys by forward solves "
              "%.2e s, 3 functionals by adjoint solves %.2e s (the LU %.3f s and J %.3f s shared)\n",
              err, static_cast<long>(dFdp.cols()), forward_s, adjoint_s, lin.factorisation_s, lin.jacobian_s);
  EXPECT_LT(err, 1e-8);
}

TEST(Sensitivities, KeysOutsideTheCoupledResidualAreReportedNeverZero) {
  const Solved& s = solved();
  // wall.restitution enters only the wall's granular-temperature flux, which the algebraic Theta
  // of the coupled residual does not have: the state re-solved at +1 % is the one re-solved at 0.9.
  const CoupledSensitivities cs = coupled_sensitivities(
      s.scene, s.field, {"gas.viscosity_pas", "drum.fill_fraction", "wall.specularity", "wall.restitution"});
  ASSERT_TRUE(cs.ok) << cs.reason;
  EXPECT_EQ(cs.key_status[0], "not in the coupled residual: no derivative");
  EXPECT_EQ(cs.key_status[3], "not in the coupled residual: no derivative");
  EXPECT_TRUE(std::isnan(cs.angle.d[3]));
  EXPECT_EQ((resolve(s, "wall.restitution", 0.909) - resolve(s, "wall.restitution", 0.9)).lpNorm<Eigen::Infinity>(),
            0.0);
  EXPECT_EQ(cs.key_status[1], "changes the grid or the solids volume: no derivative");
  EXPECT_EQ(cs.key_status[2], "ok");
  EXPECT_TRUE(std::isnan(cs.angle.d[0]));
  EXPECT_TRUE(std::isnan(cs.angle.d[1]));
  EXPECT_TRUE(std::isfinite(cs.angle.d[2]));
  EXPECT_TRUE(std::isnan(cs.dx_dp(0, 0)));
}

TEST(Sensitivities, KinksAreDetectedAndTakeTheLocalDifference) {
  // Known answers: g = t^2 + 3 t (smooth), g = |t| (a kink at 0), g undefined for t < 0.
  const double e = 1e-6, E = 1e-3;
  bool kink = false;
  std::string note;
  auto samples = [](auto g, double h) { return OutputSamples{g(-h), g(0.0), g(h)}; };
  const auto smooth_g = [](double t) { return t * t + 3 * t; };
  EXPECT_NEAR(output_derivative(samples(smooth_g, e), e, std::nullopt, E, &kink, &note), 3.0, 1e-8);
  EXPECT_FALSE(kink);
  const auto abs_g = [](double t) { return std::abs(t - 2e-4); };  // the kink inside the big step only
  EXPECT_NEAR(output_derivative(samples(abs_g, e), e, samples(abs_g, E), E, &kink, &note), -1.0, 1e-8);
  EXPECT_FALSE(kink);  // at the small step the kink is out of reach: smooth there
  const auto kinked = [](double t) { return std::abs(t) + 0.5 * t; };
  const double d = output_derivative(samples(kinked, e), e, samples(kinked, E), E, &kink, &note);
  EXPECT_TRUE(kink);
  EXPECT_NEAR(d, 0.5, 1e-8);  // the local central difference over E: (|E| + 0.5 E - |E| + 0.5 E) / 2E
  EXPECT_NE(note.find("one-sided differences -0.5 and 1.5"), std::string::npos) << note;
  kink = false;
  const auto half = [](double t) { return t < 0 ? NAN : t; };
  EXPECT_TRUE(std::isnan(output_derivative(samples(half, e), e, samples(half, E), E, &kink, &note)));
  EXPECT_TRUE(kink);
  EXPECT_NE(note.find("not defined on both sides"), std::string::npos) << note;
  // The rounding floor: a second difference below 1e-12 (1 + |g|) is not a kink.
  EXPECT_TRUE(output_is_smooth(OutputSamples{30.0, 30.0 + 1e-12, 30.0}, e));
}

TEST(Sensitivities, MuIKeysEnterTheCoupledResidual) {
  // mu(I)'s keys have dF/dp at any state (the coupled route reaches no steady state with mu_i on
  // this scene yet: its wall continuation stalls at s = 0.64, so there is no state derivative to
  // check against re-solved states).
  const Solved& s = solved();
  Scene sc = s.scene;
  apply_override(sc, "models.friction.model", "mu_i", "test");
  for (const char* k : {"models.friction.mu_s", "models.friction.mu_2", "models.friction.I_0"}) {
    const auto pd = coupled::residual_parameter_derivative(sc, s.mesh, s.volume, s.x, k);
    EXPECT_EQ(pd.status, "ok") << k;
    EXPECT_GT(pd.dF_dp.lpNorm<Eigen::Infinity>(), 0.0) << k;
  }
  // and the proposed model's k_lo does not enter F under mu_i: reported, not zero.
  EXPECT_EQ(coupled::residual_parameter_derivative(sc, s.mesh, s.volume, s.x, "models.friction.k_lo").status,
            "not in F");
}

TEST(Sensitivities, OneSidedStencilAtTheEndOfAKeysRangeAgreesWithTheCentralOne) {
  // wall.specularity is in [0, 1]. At phi = 1 - 1e-7 the default step (1e-6) leaves the range, so
  // the second-order one-sided stencil is taken; a central stencil of step 1e-8 still fits.
  const Solved& s = solved();
  Scene sc = s.scene;
  apply_parameter(sc, "wall.specularity", 1.0 - 1e-7, "test");
  const auto one = coupled::residual_parameter_derivative(sc, s.mesh, s.volume, s.x, "wall.specularity");
  const auto central = coupled::residual_parameter_derivative(sc, s.mesh, s.volume, s.x, "wall.specularity", 1e-8);
  EXPECT_TRUE(one.one_sided);
  EXPECT_FALSE(central.one_sided);
  const double err = (one.dF_dp - central.dF_dp).lpNorm<Eigen::Infinity>() / central.dF_dp.lpNorm<Eigen::Infinity>();
  std::printf("[sensitivities] one-sided against central dF/dphi at phi = 1 - 1e-7: relative difference %.2e\n", err);
  EXPECT_LT(err, 1e-4);
  EXPECT_GT(central.dF_dp.lpNorm<Eigen::Infinity>(), 0.0);
  EXPECT_THROW(coupled::residual_parameter_derivative(sc, s.mesh, s.volume, s.x, "numerics.step"), InputError);
  EXPECT_THROW(coupled::residual_parameter_derivative(sc, s.mesh, s.volume, s.x, "wall.no_such_key"), InputError);
}

TEST(Sensitivities, ReusingTheSolvesJacobianGivesTheFreshJacobiansAnswer) {
  // A warm Newton solve after k_hi x 1.01 leaves its factorised Jacobian (taken at an earlier
  // iterate); the refinement on exact J(x) products reaches the fresh Jacobian's sensitivities.
  const Solved& s = solved();
  Scene sc = s.scene;
  apply_parameter(sc, "models.friction.k_hi", 1.01 * file_value(s.scene, "models.friction.k_hi"), "test");
  Eigen::VectorXd x = s.x;
  coupled::JacobianCache cache;
  const coupled::NewtonReport n = coupled_steady_newton(sc, s.mesh, s.volume, 1.0, x, 0, &cache);
  ASSERT_TRUE(n.converged) << n.reason;
  ASSERT_TRUE(cache.holds_steady_factorisation());
  EXPECT_GT((cache.jacobian_state() - x).lpNorm<Eigen::Infinity>(), 0.0);  // J is not at the state
  const FlowField f = solids_field(x);
  const CoupledSensitivities fresh = coupled_sensitivities(sc, f, kKeys);
  const CoupledSensitivities reused = coupled_sensitivities(sc, f, kKeys, &cache);
  ASSERT_TRUE(fresh.ok && reused.ok) << fresh.reason << reused.reason;
  EXPECT_EQ(fresh.linearisation, "fresh Jacobian");
  EXPECT_EQ(reused.linearisation.rfind("the solve's Jacobian, ", 0), 0u) << reused.linearisation;
  const double err = (fresh.dx_dp - reused.dx_dp).cwiseAbs().maxCoeff() / fresh.dx_dp.cwiseAbs().maxCoeff();
  double angle_err = 0;
  for (size_t j = 0; j < kKeys.size(); ++j)
    angle_err = std::max(angle_err, std::abs(fresh.angle.d[j] - reused.angle.d[j]) / std::abs(fresh.angle.d[j]));
  std::printf("[sensitivities] reused Jacobian (%s, %d Newton iterations of the solve): state difference %.2e, "
              "angle %.2e; time %.3f s against %.3f s fresh\n",
              reused.linearisation.c_str(), n.iterations, err, angle_err, reused.wall_time_s, fresh.wall_time_s);
  // Both routes difference F with relative steps of 1e-6 (the fresh Jacobian's columns) and 1e-4
  // (the refinement's J(x) products); each is within about 1e-6 of re-solved states (first test).
  EXPECT_LT(err, 1e-5);
  EXPECT_LT(angle_err, 1e-5);
}
