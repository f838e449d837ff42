// PEPT processing (pept/): checksums, the velocity fit, and synthetic trajectories with
// known answers (rigid rotation; a piecewise passive-arc + active-layer path with a known
// surface angle and layer depth), with 0.5 mm location noise; the targets file parses with the
// fit's reader (inverse/targets.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "diagnostics/bed_diagnostics.hpp"
#include "targets.hpp"
#include "pept/lagrangian_eulerian.hpp"
#include "pept/pept_targets.hpp"
#include "common/sha256.hpp"
#include "pept/tracer_data.hpp"
#include "common/input_error.hpp"

namespace drumcal::pept {
namespace {

constexpr double kR = 0.05;
constexpr double kDeg = kPi / 180.0;

TEST(PeptSha256, StandardTestVectors) {
  // FIPS 180-2, appendix B.
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(sha256_hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  // 55/56/64-byte messages cross the padding boundary.
  EXPECT_EQ(sha256_hex(std::string(64, 'a')), "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb");
  EXPECT_NE(sha256_hex(std::string(55, 'a')), sha256_hex(std::string(56, 'a')));
}

TEST(PeptVelocity, QuadraticFitIsExactAndNoiseMatchesTheory) {
  // A quadratic path is reproduced exactly (also at the shifted end windows).
  TrackSegment s;
  for (int i = 0; i < 200; ++i) {
    const double t = 1e-3 * i;
    s.t.push_back(t);
    s.xy.emplace_back(0.01 + 0.3 * t - 2.0 * t * t, -0.02 + 0.1 * t + 5.0 * t * t);
  }
  const int m = window_half_width(0.021, 1e-3);
  EXPECT_EQ(m, 10);
  auto k = estimate_kinematics({s}, m);
  ASSERT_EQ(k.size(), 1u);
  for (int i : {0, 5, 100, 199}) {
    const double t = s.t[i];
    EXPECT_NEAR(k[0].v[i].x(), 0.3 - 4.0 * t, 1e-9);
    EXPECT_NEAR(k[0].v[i].y(), 0.1 + 10.0 * t, 1e-9);
  }
  // Straight motion with 0.5 mm noise: the velocity scatter is sigma sqrt(3/(m(m+1)(2m+1)))/dt.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 5e-4);
  TrackSegment n;
  for (int i = 0; i < 20000; ++i) {
    n.t.push_back(1e-3 * i);
    n.xy.emplace_back(0.1 * 1e-3 * i + noise(rng), noise(rng));
  }
  k = estimate_kinematics({n}, m);
  double s2 = 0;
  int cnt = 0;
  for (int i = m; i < 20000 - m; ++i, ++cnt) s2 += std::pow(k[0].v[i].x() - 0.1, 2);
  const double sd = std::sqrt(s2 / cnt);
  const double theory = 5e-4 * std::sqrt(3.0 / (m * (m + 1.0) * (2 * m + 1.0))) / 1e-3;
  EXPECT_NEAR(sd, theory, 0.1 * theory);
  EXPECT_NEAR(theory, 0.0180, 0.0005);
  // Segments shorter than the window are dropped.
  TrackSegment shortseg;
  shortseg.t = {0, 1e-3, 2e-3};
  shortseg.xy = {{0, 0}, {0, 0}, {0, 0}};
  EXPECT_TRUE(estimate_kinematics({shortseg}, m).empty());
}

/// Circle-segment area of the disc of radius rm below a chord at distance d from the centre.
double segment_area(double rm, double d) { return rm * rm * std::acos(d / rm) - d * std::sqrt(rm * rm - d * d); }

struct PathSpec {
  double omega = 2.0943951;      ///< signed [rad/s]
  double surface_deg = 30.0;     ///< angle of the surface, rising toward the rising wall
  double h0 = 0.012;             ///< distance of the surface line below the centre
  double layer = 0.0;            ///< active-layer depth (0: none, the whole bed rotates rigidly)
  double r_max = 0.0475;         ///< outermost orbit (particle centre, d/2 from a smooth wall)
  double duration_s = 400.0;
  double noise_m = 5e-4;
  unsigned seed = 3;
};

/// Piecewise synthetic tracer path: passive arcs of rigid rotation u = omega x r below the
/// line at depth `layer` under the surface, then (if layer > 0) a straight pass down the slope
/// at depth z in (0, layer) at the speed U that makes its occupancy density equal to the
/// passive region's; pieces are separated by 10 ms gaps (new segments). Orbit radii have
/// p(r) ~ r, which makes the passive occupancy density uniform.
std::vector<TrackSegment> synthetic_path(const PathSpec& p, double* u_layer = nullptr) {
  std::mt19937_64 rng(p.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, p.noise_m);
  const double s = p.omega < 0 ? -1.0 : 1.0, w = std::abs(p.omega);
  // Surface normal (pointing out of the bed); the surface rises toward the rising wall (s x > 0).
  const double a = p.surface_deg * kDeg;
  const Eigen::Vector2d n(-s * std::sin(a), std::cos(a));
  const double phi_bed = std::atan2(-n.y(), -n.x());  // direction of the deepest bed point
  const double d_bot = p.h0 + p.layer;                // passive region: x . n < -d_bot
  // Speed in the layer for equal densities: (mean pass time / layer area) = (mean arc time /
  // passive area); mean arc time over p(r) ~ r on [d_bot, r_max].
  double u = 0;
  if (p.layer > 0) {
    double tp = 0, wp = 0, lb = 0;
    for (int k = 0; k < 2000; ++k) {
      const double r = d_bot + (p.r_max - d_bot) * (k + 0.5) / 2000;
      tp += r * 2 * std::acos(d_bot / r) / w;
      wp += r;
      const double z = p.h0 + p.layer * (k + 0.5) / 2000;
      lb += 2 * std::sqrt(p.r_max * p.r_max - z * z);
    }
    tp /= wp;
    lb /= 2000;
    const double ap = segment_area(p.r_max, d_bot), ab = segment_area(p.r_max, p.h0) - ap;
    u = lb * ap / (ab * tp);
  }
  if (u_layer) *u_layer = u;
  std::vector<TrackSegment> segs;
  double t = 0;
  const double dt = 1e-3;
  while (t < p.duration_s) {
    // Passive arc at radius r (p(r) ~ r on [d_bot, r_max]) from the falling to the rising side.
    const double r = std::sqrt(d_bot * d_bot + uni(rng) * (p.r_max * p.r_max - d_bot * d_bot));
    const double beta = std::acos(d_bot / r);
    TrackSegment arc;
    for (double th = -beta; th <= beta; th += w * dt) {
      const double ang = phi_bed + s * th;
      arc.t.push_back(t);
      arc.xy.emplace_back(r * std::cos(ang) + noise(rng), r * std::sin(ang) + noise(rng));
      t += dt;
    }
    segs.push_back(arc);
    t += 0.01;
    if (p.layer > 0) {
      // Down-slope pass at depth z: along the chord x . n = -(h0 + z), from the rising side.
      const double z = p.h0 + p.layer * uni(rng);
      const double half = std::sqrt(p.r_max * p.r_max - z * z);
      // along: unit vector along the surface toward the rising wall; the pass runs down it.
      const Eigen::Vector2d c = -z * n, along(s * std::cos(a), std::sin(a));
      TrackSegment pass;
      for (double q = half; q >= -half; q -= u * dt) {
        const Eigen::Vector2d x = c + q * along;
        pass.t.push_back(t);
        pass.xy.emplace_back(x.x() + noise(rng), x.y() + noise(rng));
        t += dt;
      }
      segs.push_back(pass);
      t += 0.01;
    }
  }
  return segs;
}

BedDiagnostics process(const std::vector<TrackSegment>& segs, const DrumMesh& mesh, double omega,
                       EulerianField* field_out = nullptr) {
  const auto kin = estimate_kinematics(segs, window_half_width(0.021, 1e-3));
  const BlockSet bs = bin_blocks(mesh, kin, 1e9);
  CellSums total;
  total.resize(mesh.num_cells());
  for (const auto& b : bs.blocks) total += b;
  DiagnosticsSpec spec;
  const EulerianField f = eulerian_field(mesh, total, 0.6, spec.iso_level);
  if (field_out) *field_out = f;
  DiagnosticsOptions opt;
  opt.wall_margin_m = std::max(3e-3, mesh.radius() / mesh.n_r());  // as drumcal targets does
  return compute_bed_diagnostics(mesh, f.alpha, f.ux, f.uy, omega, spec, opt);
}

TEST(PeptSynthetic, RigidRotationGivesOmegaRAndNoActiveLayer) {
  for (double omega : {2.0943951, -4.398}) {
    PathSpec p;
    p.omega = omega;
    p.duration_s = 250;
    const DrumMesh mesh = DrumMesh::build(kR, 5e-3);
    EulerianField f;
    const BedDiagnostics d = process(synthetic_path(p), mesh, omega, &f);
    ASSERT_TRUE(d.surface.ok) << d.surface.reason;
    EXPECT_NEAR(d.surface.angle_deg, 30.0, 1.0);
    EXPECT_FALSE(d.active_layer.ok);  // u_t > 0 everywhere in the bed
    int checked = 0;
    for (const auto& pt : d.profile) {
      if (!pt.in_bed || pt.alpha < 0.5 || pt.r_m > p.r_max - 5e-3) continue;
      // Cell means of omega x r over 5 mm cells: within 3 % (+ noise) of omega r.
      EXPECT_NEAR(pt.u_t, std::abs(omega) * pt.r_m, 0.03 * std::abs(omega) * pt.r_m + 2e-3)
          << "omega " << omega << " r " << pt.r_m;
      ++checked;
    }
    EXPECT_GE(checked, 8);
    // The normalisation: the mean alpha over the bed cells is the bulk fraction.
    double s = 0, A = 0;
    for (int c = 0; c < mesh.num_cells(); ++c)
      if (f.alpha[c] >= 0.3) { s += f.alpha[c] * mesh.area(c); A += mesh.area(c); }
    EXPECT_NEAR(s / A, 0.6, 1e-9);
  }
}

TEST(PeptSynthetic, PiecewisePathGivesItsSurfaceAngleAndLayer) {
  for (double omega : {4.398, -4.398}) {
    PathSpec p;
    p.omega = omega;
    p.surface_deg = 35.0;
    p.layer = 0.012;
    p.duration_s = 400;
    double u = 0;
    const auto segs = synthetic_path(p, &u);
    const DrumMesh mesh = DrumMesh::build(kR, 2.5e-3);
    const BedDiagnostics d = process(segs, mesh, omega);
    ASSERT_TRUE(d.surface.ok) << d.surface.reason;
    EXPECT_NEAR(d.surface.angle_deg, 35.0, 1.0) << "omega " << omega;
    ASSERT_TRUE(d.active_layer.ok) << d.active_layer.reason;
    // The 30-degree line meets the layer at 5 deg from its normal: depth / cos(5 deg).
    const double c5 = std::cos(5 * kDeg);
    EXPECT_NEAR(d.active_layer.r_surface_m, p.h0 / c5, 2e-3);
    EXPECT_NEAR(d.active_layer.thickness_m, p.layer / c5, 3e-3);
    // In the layer u_t = -U cos(5 deg).
    EXPECT_NEAR(d.active_layer.u_min_m_s, -u * c5, 0.15 * u);
  }
}

TEST(PeptTargets, CsvHeaderBootstrapAndTargetsFileRoundTrip) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "drumcal_test_pept";
  fs::remove_all(dir);
  fs::create_directories(dir);
  // Tracer file in mm with an id column; the drum axis along -z seen... here +z, centre offset.
  PathSpec p;
  p.omega = 2.0943951;
  p.duration_s = 120;
  const auto segs = synthetic_path(p);
  {
    std::ofstream csv(dir / "tracer.csv");
    csv << "id,t_s,x_mm,y_mm,z_mm\n";
    for (const auto& s : segs)
      for (size_t i = 0; i < s.t.size(); ++i)
        csv << "7," << s.t[i] << "," << 1e3 * s.xy[i].x() + 10.0 << "," << 1e3 * s.xy[i].y() - 5.0 << ",12.5\n";
  }
  {
    std::ofstream h(dir / "drum.toml");
    h << "[drum]\nunits = \"mm\"\ncentre = [10.0, -5.0, 0.0]\nradius = 50.0\naxis = [0, 0, 1]\n"
         "up = [0, 1, 0]\nrpm = 20.0\nsense = \"ccw\"\nalpha_bulk = 0.6\n";
  }
  DrumHeader h = read_drum_header((dir / "drum.toml").string());
  validate_header(h, "drum.toml");
  EXPECT_NEAR(h.radius_m(), 0.05, 1e-15);
  EXPECT_GT(h.omega(), 0);
  TargetsSettings st;
  st.bootstrap = 30;
  const SpeedTargets s = build_speed_targets({(dir / "tracer.csv").string()}, h, st);
  ASSERT_TRUE(s.diag.surface.ok) << s.diag.surface.reason;
  EXPECT_NEAR(s.diag.surface.angle_deg, 30.0, 1.5);
  EXPECT_GT(s.angle_sigma_deg, 0.0);
  EXPECT_LT(s.angle_sigma_deg, 3.0);
  EXPECT_NEAR(s.n_blocks, 40, 1);  // 120 s (+ the last arc) / 3 s revolutions
  EXPECT_EQ(s.sha256[0], sha256_file((dir / "tracer.csv").string()));
  const std::string doc = merge_speed_document("", speed_json(s, st), "synthetic", "2026-12-14");
  const std::string toml = targets_toml(doc);
  std::ofstream(dir / "targets.toml") << toml;
  const inverse::Targets t = inverse::load_targets((dir / "targets.toml").string());
  ASSERT_EQ(t.speeds.size(), 1u);
  EXPECT_NEAR(t.speeds[0].rpm, 20.0, 1e-12);
  EXPECT_NEAR(t.speeds[0].angle_deg, s.diag.surface.angle_deg, 1e-5);
  EXPECT_FALSE(t.speeds[0].active_layer_m.has_value());  // rigid rotation: none
  EXPECT_GE(t.speeds[0].profile.size(), 8u);
  ASSERT_EQ(t.provenance.files.size(), 1u);
  EXPECT_EQ(t.provenance.files[0].sha256, s.sha256[0]);
  for (const auto& pt : t.speeds[0].profile) {
    if (pt.r_over_R > 0.5 && pt.r_over_R < 0.85) {
      EXPECT_NEAR(pt.u_t, p.omega * pt.r_over_R * kR, 0.006);
    }
  }
  // Appending a second speed keeps both, sorted.
  SpeedTargets s2 = s;
  s2.header.rpm = 10.0;
  const std::string doc2 = merge_speed_document(doc, speed_json(s2, st), "synthetic", "2026-12-14");
  std::ofstream(dir / "targets2.toml") << targets_toml(doc2);
  const inverse::Targets t2 = inverse::load_targets((dir / "targets2.toml").string());
  ASSERT_EQ(t2.speeds.size(), 2u);
  EXPECT_NEAR(t2.speeds[0].rpm, 10.0, 1e-12);
}

TEST(PeptInput, ErrorsNameFileKeyAndRange) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "drumcal_test_pept_err";
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto expect_error = [](auto&& f, const std::string& words) {
    try {
      f();
      ADD_FAILURE() << "no error, expected: " << words;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  std::ofstream(dir / "h1.toml") << "[drum]\nunits = \"cm\"\n";
  expect_error([&] { read_drum_header((dir / "h1.toml").string()); }, "drum.units");
  std::ofstream(dir / "h2.toml") << "[drum]\nrpm = -3\n";
  expect_error([&] { read_drum_header((dir / "h2.toml").string()); }, "h2.toml:2");
  std::ofstream(dir / "h3.toml") << "[drum]\nradius_mm = 50\n";
  expect_error([&] { read_drum_header((dir / "h3.toml").string()); }, "unknown key");
  DrumHeader h;  // units not declared
  h.radius = 0.05;
  h.rpm = 20;
  expect_error([&] { validate_header(h, "cmd"); }, "not declared");
  h.units = "m";
  h.up = {0, 0, 2};
  expect_error([&] { validate_header(h, "cmd"); }, "parallel");
  h.up = {0, 1, 0};
  std::ofstream(dir / "c1.csv") << "t_s,x_mm,y_mm,z_mm\n0,1,2,3\n";
  expect_error([&] { read_tracer_csv((dir / "c1.csv").string(), h); }, "declared units are m");
  std::ofstream(dir / "c2.csv") << "t_s,x_m,y_m,z_m\n0,1,2,3\n0.001,1,x,3\n";
  expect_error([&] { read_tracer_csv((dir / "c2.csv").string(), h); }, "c2.csv:3");
  std::ofstream(dir / "c3.csv") << "time,x_m,y_m,z_m\n0,1,2,3\n";
  expect_error([&] { read_tracer_csv((dir / "c3.csv").string(), h); }, "t_s");
}

}  // namespace
}  // namespace drumcal::pept
