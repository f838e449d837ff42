// Diagnostics (solver/diagnostics/bed_diagnostics.hpp) on synthetic fields with known answers,
// and on the DEM targets' own field (a cross-check of our definitions against the DEM's).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <string>

#include "diagnostics/bed_diagnostics.hpp"
#include "mesh/drum_mesh.hpp"
#include "scene/scene.hpp"

namespace drumcal {
namespace {

constexpr double kR = 0.05;
constexpr double kDeg = kPi / 180.0;

/// A flat bed whose surface passes through p0 with angle `angle_deg` to +x (geometric angle,
/// counter-clockwise), alpha = 0.3 (1 - tanh(dist / w)): 0.6 deep in the bed, 0 above, 0.3 on
/// the line. Values at cell centroids.
Eigen::VectorXd tilted_bed(const DrumMesh& m, double angle_deg, Eigen::Vector2d p0, double w) {
  const Eigen::Vector2d n(-std::sin(angle_deg * kDeg), std::cos(angle_deg * kDeg));
  Eigen::VectorXd a(m.num_cells());
  for (int c = 0; c < m.num_cells(); ++c) a[c] = 0.3 * (1.0 - std::tanh((m.centroid(c) - p0).dot(n) / w));
  return a;
}

void rigid_rotation(const DrumMesh& m, double omega, Eigen::VectorXd& ux, Eigen::VectorXd& uy) {
  ux.resize(m.num_cells());
  uy.resize(m.num_cells());
  for (int c = 0; c < m.num_cells(); ++c) {
    ux[c] = -omega * m.centroid(c).y();
    uy[c] = omega * m.centroid(c).x();
  }
}

TEST(Diagnostics, TiltedFlatBedAngleOnTwoGrids) {
  DiagnosticsSpec spec;
  for (double h : {5e-3, 2.5e-3}) {
    const DrumMesh m = DrumMesh::build(kR, h);
    // Rising toward +x with omega > 0: +30 deg.
    const auto a = tilted_bed(m, 30.0, {0.0, -0.012}, 2e-3);
    const SurfaceFit f = angle_of_repose(m, a, +2.0, 0.3, spec);
    ASSERT_TRUE(f.ok) << f.reason;
    EXPECT_NEAR(f.angle_deg, 30.0, 0.1) << "h = " << h;
    // The fitted line passes through the known surface: distance of its point to the line.
    const Eigen::Vector2d n(-std::sin(30 * kDeg), std::cos(30 * kDeg));
    EXPECT_NEAR((f.line_point - Eigen::Vector2d(0.0, -0.012)).dot(n), 0.0, 2e-4);
    // The same field with omega < 0: the rising wall is at x < 0, the surface falls toward it.
    const SurfaceFit g = angle_of_repose(m, a, -2.0, 0.3, spec);
    ASSERT_TRUE(g.ok) << g.reason;
    EXPECT_NEAR(g.angle_deg, -30.0, 0.1);
    // Mirrored bed (rising toward -x) with omega < 0: +30 deg.
    const auto b = tilted_bed(m, -30.0, {0.0, -0.012}, 2e-3);
    const SurfaceFit k = angle_of_repose(m, b, -2.0, 0.3, spec);
    ASSERT_TRUE(k.ok) << k.reason;
    EXPECT_NEAR(k.angle_deg, 30.0, 0.1);
    // Chord ends lie near the r = R - 3 mm circle, at both sides.
    EXPECT_NEAR(f.chord_first.norm(), kR - 3e-3, 6e-4);
    EXPECT_NEAR(f.chord_last.norm(), kR - 3e-3, 6e-4);
    EXPECT_LT(f.chord_first.x(), 0.0);
    EXPECT_GT(f.chord_last.x(), 0.0);
  }
}

TEST(Diagnostics, SharpStepBedAngle) {
  // A cell-averaged (sharp) step: alpha = 0.6 x (area fraction of the cell below the line),
  // estimated by 8 x 8 sub-sampling. The interpolated iso-line then wiggles by up to a cell;
  // the fit must still find the angle within 0.5 deg.
  DiagnosticsSpec spec;
  const DrumMesh m = DrumMesh::build(kR, 5e-3);
  const double ang = 35.0 * kDeg;
  const Eigen::Vector2d n(-std::sin(ang), std::cos(ang)), p0(0.0, -0.01);
  Eigen::VectorXd a(m.num_cells());
  for (int c = 0; c < m.num_cells(); ++c) {
    const auto v = m.vertices(c);
    double lo_x = 1, hi_x = -1, lo_y = 1, hi_y = -1;
    for (const auto& p : v) {
      lo_x = std::min(lo_x, p.x()); hi_x = std::max(hi_x, p.x());
      lo_y = std::min(lo_y, p.y()); hi_y = std::max(hi_y, p.y());
    }
    int in = 0, below = 0;
    for (int i = 0; i < 8; ++i)
      for (int j = 0; j < 8; ++j) {
        const Eigen::Vector2d x(lo_x + (i + 0.5) / 8 * (hi_x - lo_x), lo_y + (j + 0.5) / 8 * (hi_y - lo_y));
        if (m.locate(x) != c) continue;
        ++in;
        if ((x - p0).dot(n) < 0) ++below;
      }
    a[c] = in ? 0.6 * below / in : ((m.centroid(c) - p0).dot(n) < 0 ? 0.6 : 0.0);
  }
  const SurfaceFit f = angle_of_repose(m, a, 3.0, 0.3, spec);
  ASSERT_TRUE(f.ok) << f.reason;
  EXPECT_NEAR(f.angle_deg, 35.0, 0.5);
}

TEST(Diagnostics, HoleInTheBedDoesNotMoveTheSurface) {
  // An empty core in the bed (as in a short PEPT recording, where the tracers never visit the
  // centre of circulation) must not produce a surface: the angle stays that of the bed.
  DiagnosticsSpec spec;
  const DrumMesh m = DrumMesh::build(kR, 2.5e-3);
  auto a = tilted_bed(m, 30.0, {0.0, -0.012}, 2e-3);
  const SurfaceFit ref = angle_of_repose(m, a, 2.0, 0.3, spec);
  const Eigen::Vector2d eye(0.012, -0.028);
  for (int c = 0; c < m.num_cells(); ++c)
    if ((m.centroid(c) - eye).norm() < 0.011) a[c] = 0.0;
  const SurfaceFit f = angle_of_repose(m, a, 2.0, 0.3, spec);
  ASSERT_TRUE(ref.ok && f.ok) << f.reason;
  EXPECT_NEAR(f.angle_deg, ref.angle_deg, 1e-9);
  EXPECT_NEAR(f.angle_deg, 30.0, 0.1);
}

TEST(Diagnostics, RigidRotationProfileAndSign) {
  DiagnosticsSpec spec;
  const DrumMesh m = DrumMesh::build(kR, 2.5e-3);
  const auto a = tilted_bed(m, 25.0, {0.0, -0.01}, 2e-3);
  for (double omega : {2.0943951, -4.398}) {
    Eigen::VectorXd ux, uy;
    rigid_rotation(m, omega, ux, uy);
    const BedDiagnostics d = compute_bed_diagnostics(m, a, ux, uy, omega, spec);
    ASSERT_EQ(static_cast<int>(d.profile.size()), spec.profile_points);
    int n_valid = 0;
    for (const auto& p : d.profile) {
      if (!p.valid) continue;
      ++n_valid;
      // Linear interpolation of a linear field is exact except on the outermost half ring,
      // where interpolate() holds the ring value (the last sample sits on the wall).
      const double r_eval = std::min(p.r_m, m.radius() - 0.5 * (m.ring_radii()[m.n_r()] - m.ring_radii()[m.n_r() - 1]));
      // Deep in the bed (uniform alpha) the solids-weighted interpolation is exact for a linear
      // field; near the surface interp(alpha u) / interp(alpha) departs from it by a few %.
      const double tol = p.alpha > 0.59 ? 2e-3 * std::abs(omega) * kR : 0.05 * std::abs(omega) * r_eval;
      EXPECT_NEAR(p.u_t, std::abs(omega) * r_eval, tol) << "r = " << p.r_m;
      EXPECT_GT(p.u_t, 0.0);
    }
    EXPECT_GE(n_valid, 10);
    // The 30-degree line is tilted toward the rising wall.
    EXPECT_GT(omega * d.profile_direction.x(), 0.0);
    EXPECT_FALSE(d.active_layer.ok);  // rigid rotation: u_t > 0 everywhere, no active layer
    EXPECT_TRUE(d.active_layer.surface_found);
    EXPECT_FALSE(d.active_layer.reason.empty());
    EXPECT_EQ(d.active_layer.thickness_m, 0.0);
    EXPECT_FALSE(d.ok);
    EXPECT_TRUE(d.surface.ok);
  }
}

TEST(Diagnostics, ShearLayerActiveLayerThickness) {
  // Flat bed at 30 deg through (0, -0.01); velocity v = omega (rho - rho0) t with rho = x . e
  // the distance along the profile line and t its u_t direction: u_t = omega (r - rho0) on the
  // line, zero at r = rho0. r_surface is where the line meets the surface: r_s = p0.n / e.n.
  DiagnosticsSpec spec;
  for (double omega : {3.0, -3.0}) {
    for (double h : {5e-3, 2.5e-3}) {
      const DrumMesh m = DrumMesh::build(kR, h);
      const double geo = omega > 0 ? 30.0 : -30.0;
      const Eigen::Vector2d p0(0.0, -0.01);
      const auto a = tilted_bed(m, geo, p0, 2e-3);
      Eigen::Vector2d e, t;
      profile_axes(omega, spec.profile_angle_rad, e, t);
      const double rho0 = 0.027;
      Eigen::VectorXd ux(m.num_cells()), uy(m.num_cells());
      for (int c = 0; c < m.num_cells(); ++c) {
        const double g = std::abs(omega) * (m.centroid(c).dot(e) - rho0);
        ux[c] = g * t.x();
        uy[c] = g * t.y();
      }
      const Eigen::Vector2d n(-std::sin(geo * kDeg), std::cos(geo * kDeg));
      const double r_s = p0.dot(n) / e.dot(n);
      const ActiveLayer al = active_layer(m, a, ux, uy, omega, spec);
      ASSERT_TRUE(al.ok) << al.reason;
      EXPECT_NEAR(al.r_surface_m, r_s, 0.1 * h);
      EXPECT_NEAR(al.r_zero_m, rho0, 1e-4);
      EXPECT_NEAR(al.thickness_m, rho0 - r_s, 0.1 * h + 1e-4);
      EXPECT_LT(al.u_surface_m_s, 0.0);
    }
  }
}

TEST(Diagnostics, AngleGridIndependenceOfCurvedSurface) {
  // An S-shaped surface y = -0.01 + tan(35 deg) x - 40 x^3 (like the cascading regime):
  // the angle on 5, 2.5 and 1.25 mm grids must agree to within 0.15 deg.
  DiagnosticsSpec spec;
  std::vector<double> angles;
  for (double h : {5e-3, 2.5e-3, 1.25e-3}) {
    const DrumMesh m = DrumMesh::build(kR, h);
    Eigen::VectorXd a(m.num_cells());
    for (int c = 0; c < m.num_cells(); ++c) {
      const auto& x = m.centroid(c);
      const double ys = -0.01 + std::tan(35 * kDeg) * x.x() - 40.0 * x.x() * x.x() * x.x();
      a[c] = 0.3 * (1.0 - std::tanh((x.y() - ys) * std::cos(35 * kDeg) / 2e-3));
    }
    const SurfaceFit f = angle_of_repose(m, a, 5.0, 0.3, spec);
    ASSERT_TRUE(f.ok) << f.reason;
    angles.push_back(f.angle_deg);
  }
  EXPECT_NEAR(angles[0], angles[2], 0.15);
  EXPECT_NEAR(angles[1], angles[2], 0.1);
  // The cubic flattens the ends: the central fit is steeper than tan^-1 of the mean slope
  // over the chord but below the 35-degree centre slope.
  EXPECT_LT(angles[2], 35.0);
  EXPECT_GT(angles[2], 28.0);
}

TEST(Diagnostics, FailuresAreReportedNotNaN) {
  DiagnosticsSpec spec;
  const DrumMesh m = DrumMesh::build(kR, 5e-3);
  Eigen::VectorXd ux = Eigen::VectorXd::Zero(m.num_cells()), uy = ux;
  auto check = [&](const Eigen::VectorXd& a, const std::string& word) {
    const BedDiagnostics d = compute_bed_diagnostics(m, a, ux, uy, 2.0, spec);
    EXPECT_FALSE(d.ok);
    EXPECT_FALSE(d.surface.ok);
    EXPECT_NE(d.reason.find(word), std::string::npos) << d.reason;
    EXPECT_TRUE(std::isfinite(d.surface.angle_deg));
    EXPECT_TRUE(std::isfinite(d.active_layer.thickness_m));
    for (const auto& p : d.profile) EXPECT_TRUE(std::isfinite(p.u_t));
  };
  check(Eigen::VectorXd::Zero(m.num_cells()), "empty");
  check(Eigen::VectorXd::Constant(m.num_cells(), 0.6), "full");
  Eigen::VectorXd ring(m.num_cells());  // centrifuged annulus: closed iso-line only
  for (int c = 0; c < m.num_cells(); ++c) ring[c] = m.centroid(c).norm() > 0.035 ? 0.6 : 0.0;
  check(ring, "centrifuging");
  Eigen::VectorXd bad = tilted_bed(m, 30, {0, -0.01}, 2e-3);
  bad[10] = std::numeric_limits<double>::quiet_NaN();
  check(bad, "not finite");
}

TEST(Diagnostics, RevolutionTrackerSplitsSteps) {
  DiagnosticsSpec spec;
  const DrumMesh m = DrumMesh::build(kR, 5e-3);
  const double omega = 2 * kPi;  // period 1 s
  RevolutionAngleTracker tr(m, omega, spec);
  const auto a25 = tilted_bed(m, 25.0, {0, -0.01}, 2e-3), a35 = tilted_bed(m, 35.0, {0, -0.01}, 2e-3);
  // Revolution 1: 25 deg; revolution 2: 35 deg; steps of 0.3 s straddle the boundary.
  double t = 0;
  while (t < 2.0 - 1e-12) {
    const double dt = std::min(0.3, 2.0 - t);
    const double mid = t + 0.5 * dt;
    if (t < 1.0 && t + dt > 1.0) {  // straddling step: feed the two halves separately
      tr.add(a25, t, 1.0 - t);
      tr.add(a35, 1.0, t + dt - 1.0);
    } else {
      tr.add(mid < 1.0 ? a25 : a35, t, dt);
    }
    t += dt;
  }
  ASSERT_EQ(tr.revolutions().size(), 2u);
  EXPECT_NEAR(tr.angles_deg()[0], 25.0, 0.15);
  EXPECT_NEAR(tr.angles_deg()[1], 35.0, 0.15);
}

// --- DEM cross-check -------------------------------------------------------------------------

struct DemField {
  double x0 = 0, y0 = 0, h = 0.0025;
  int nx = 0, ny = 0;
  std::vector<double> phi, ux, uy;
  double bilinear(const std::vector<double>& f, const Eigen::Vector2d& p) const {
    const double s = (p.x() - x0) / h, t = (p.y() - y0) / h;
    int i = static_cast<int>(std::floor(s)), j = static_cast<int>(std::floor(t));
    i = std::clamp(i, 0, nx - 2);
    j = std::clamp(j, 0, ny - 2);
    const double ws = s - i, wt = t - j;
    auto v = [&](int a, int b) { return f[static_cast<size_t>(b) * nx + a]; };
    return (1 - ws) * (1 - wt) * v(i, j) + ws * (1 - wt) * v(i + 1, j) +
           (1 - ws) * wt * v(i, j + 1) + ws * wt * v(i + 1, j + 1);
  }
};

DemField read_dem_field(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::string line;
  std::getline(in, line);
  struct Row { double x, y, phi, ux, uy; };
  std::vector<Row> rows;
  double xmin = 1, ymin = 1, xmax = -1, ymax = -1;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string tok[6];
    for (auto& t : tok) std::getline(ss, t, ',');
    Row r{std::stod(tok[0]), std::stod(tok[1]), std::stod(tok[2]),
          tok[3].empty() ? 0.0 : std::stod(tok[3]), tok[4].empty() ? 0.0 : std::stod(tok[4])};
    rows.push_back(r);
    xmin = std::min(xmin, r.x); xmax = std::max(xmax, r.x);
    ymin = std::min(ymin, r.y); ymax = std::max(ymax, r.y);
  }
  DemField f;
  // One ring of empty cells around the listed ones (phi = 0 outside the drum).
  f.x0 = xmin - f.h;
  f.y0 = ymin - f.h;
  f.nx = static_cast<int>(std::lround((xmax - xmin) / f.h)) + 3;
  f.ny = static_cast<int>(std::lround((ymax - ymin) / f.h)) + 3;
  f.phi.assign(static_cast<size_t>(f.nx) * f.ny, 0.0);
  f.ux = f.phi;
  f.uy = f.phi;
  for (const auto& r : rows) {
    const int i = static_cast<int>(std::lround((r.x - f.x0) / f.h));
    const int j = static_cast<int>(std::lround((r.y - f.y0) / f.h));
    const size_t k = static_cast<size_t>(j) * f.nx + i;
    f.phi[k] = r.phi;
    // Momentum (phi u) is what interpolates between cells of different phi.
    f.ux[k] = r.phi * r.ux;
    f.uy[k] = r.phi * r.uy;
  }
  return f;
}

struct DemTargets { double rpm, angle, angle02, angle04, layer; };

TEST(Diagnostics, ReproducesDemTargetsFromDemField) {
  // DEM summary (targets_summary.csv) and r_surface/r_zero from summary_*.json.
  const std::vector<DemTargets> dem{{20, 29.348, 29.188, 29.508, 0.01401},
                                    {42, 35.126, 35.092, 35.516, 0.01541},
                                    {65, 40.945, 41.187, 40.123, 0.01630}};
  DiagnosticsSpec spec;
  const DrumMesh m = DrumMesh::build(kR, 1.25e-3);
  for (const auto& t : dem) {
    const std::string path = std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/targets/dem-drum/field_" +
                             std::to_string(static_cast<int>(t.rpm)) + "rpm.csv";
    const DemField f = read_dem_field(path);
    Eigen::VectorXd a(m.num_cells()), ux(m.num_cells()), uy(m.num_cells());
    for (int c = 0; c < m.num_cells(); ++c) {
      const auto& x = m.centroid(c);
      a[c] = f.bilinear(f.phi, x);
      ux[c] = a[c] > 1e-9 ? f.bilinear(f.ux, x) / a[c] : 0.0;
      uy[c] = a[c] > 1e-9 ? f.bilinear(f.uy, x) / a[c] : 0.0;
    }
    const double omega = t.rpm * 2 * kPi / 60;
    const BedDiagnostics d = compute_bed_diagnostics(m, a, ux, uy, omega, spec);
    ASSERT_TRUE(d.surface.ok) << d.surface.reason;
    ASSERT_TRUE(d.active_layer.ok) << d.active_layer.reason;
    // Tolerances: 0.25 deg at the 0.3 level (the DEM's own block scatter is 0.07-0.13 deg and
    // the targets README asks a fit to use >= 0.5 deg); 0.5 deg at 0.2 / 0.4, where the chord
    // ends fall in the wall region's steep gradients and the DEM contoured its raw 2.5 mm cells;
    // 0.5 mm on the active layer (a sixth of a particle diameter).
    ASSERT_EQ(d.extra_levels.size(), 2u);
    EXPECT_NEAR(d.extra_levels[0].angle_deg, t.angle02, 0.5) << t.rpm << " rpm, level 0.2";
    EXPECT_NEAR(d.extra_levels[1].angle_deg, t.angle04, 0.5) << t.rpm << " rpm, level 0.4";
    EXPECT_NEAR(d.surface.angle_deg, t.angle, 0.25) << t.rpm << " rpm";
    EXPECT_NEAR(d.active_layer.thickness_m, t.layer, 5e-4) << t.rpm << " rpm";
    // Velocity profile at the DEM's 20 points (r/R = k/19) against profile_*rpm.csv.
    DiagnosticsSpec spec20 = spec;
    spec20.profile_points = 20;
    const auto prof = velocity_profile(m, a, ux, uy, omega, spec20);
    std::ifstream pin(std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/targets/dem-drum/profile_" +
                      std::to_string(static_cast<int>(t.rpm)) + "rpm.csv");
    std::string line;
    std::getline(pin, line);
    int compared = 0;
    double worst = 0;
    while (std::getline(pin, line)) {
      double rR, r, u, se;
      ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf", &rR, &r, &u, &se), 4);
      const int k = static_cast<int>(std::lround(rR * 19));
      ASSERT_TRUE(prof[k].valid) << "r/R = " << rR;
      // The README's fitting uncertainty: 0.01 m/s or 5 % of |u_t|, whichever is larger.
      EXPECT_NEAR(prof[k].u_t, u, std::max(0.01, 0.05 * std::abs(u))) << t.rpm << " rpm, r/R " << rR;
      worst = std::max(worst, std::abs(prof[k].u_t - u));
      ++compared;
    }
    EXPECT_GE(compared, 14);
    std::printf("DEM %g rpm: profile %d points, max |u_t - u_t,DEM| = %.4f m/s\n", t.rpm, compared, worst);
    std::printf("DEM %g rpm: angle %.3f (DEM %.3f), 0.2: %.3f (%.3f), 0.4: %.3f (%.3f), "
                "layer %.2f mm (DEM %.2f), r_s %.2f mm r_0 %.2f mm\n",
                t.rpm, d.surface.angle_deg, t.angle, d.extra_levels[0].angle_deg, t.angle02,
                d.extra_levels[1].angle_deg, t.angle04, d.active_layer.thickness_m * 1e3,
                t.layer * 1e3, d.active_layer.r_surface_m * 1e3, d.active_layer.r_zero_m * 1e3);
  }
}

TEST(Diagnostics, LatticeResamplerMatchesResampleOnLattice) {
  // The stored linear map (DrumMesh::interpolation_weights per lattice point) against
  // resample_on_lattice on a random field: the same NaN points, the same values to rounding.
  const DrumMesh mesh = DrumMesh::build(0.05, 0.005);
  std::mt19937 gen(3);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Eigen::VectorXd f(mesh.num_cells());
  for (int c = 0; c < mesh.num_cells(); ++c) f[c] = U(gen);
  const double h = 0.05 / 160.0, r_max = 0.05 - 3e-3;
  const LatticeField a = resample_on_lattice(mesh, f, h, r_max);
  const LatticeField b = LatticeResampler(mesh, h, r_max).apply(f);
  ASSERT_EQ(a.nx, b.nx);
  ASSERT_EQ(a.v.size(), b.v.size());
  double worst = 0;
  long inside = 0;
  for (size_t k = 0; k < a.v.size(); ++k) {
    ASSERT_EQ(std::isnan(a.v[k]), std::isnan(b.v[k])) << k;
    if (std::isnan(a.v[k])) continue;
    ++inside;
    worst = std::max(worst, std::abs(a.v[k] - b.v[k]));
  }
  EXPECT_GT(inside, 50000);
  EXPECT_LT(worst, 1e-14);
  // The weights of one point outside the drum: none.
  EXPECT_TRUE(mesh.interpolation_weights(Eigen::Vector2d(0.06, 0.0)).empty());
}

}  // namespace
}  // namespace drumcal
