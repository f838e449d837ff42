// PNG pictures (solver/output/plots.hpp): data, script and PNG are produced when gnuplot runs;
// the PNG is a real PNG of the requested size.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "diagnostics/bed_diagnostics.hpp"
#include "output/plots.hpp"

namespace drumcal {
namespace {

/// Width and height from a PNG's IHDR chunk (0,0 if not a PNG).
std::pair<int, int> png_size(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  unsigned char h[24] = {};
  in.read(reinterpret_cast<char*>(h), 24);
  if (!in || h[1] != 'P' || h[2] != 'N' || h[3] != 'G') return {0, 0};
  auto be = [&](int o) { return (h[o] << 24) | (h[o + 1] << 16) | (h[o + 2] << 8) | h[o + 3]; };
  return {be(16), be(20)};
}

TEST(Plots, FlowPatternAndProfilePng) {
  if (!gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const DrumMesh m = DrumMesh::build(0.05, 2.5e-3);
  const double omega = 2.0943951;
  Eigen::VectorXd a(m.num_cells()), ux(m.num_cells()), uy(m.num_cells());
  const Eigen::Vector2d n(-std::sin(30 * kPi / 180), std::cos(30 * kPi / 180));
  for (int c = 0; c < m.num_cells(); ++c) {
    const auto& x = m.centroid(c);
    a[c] = 0.3 * (1 - std::tanh((x - Eigen::Vector2d(0, -0.012)).dot(n) / 2e-3));
    ux[c] = -omega * x.y();
    uy[c] = omega * x.x();
  }
  DiagnosticsSpec spec;
  const BedDiagnostics d = compute_bed_diagnostics(m, a, ux, uy, omega, spec);
  const auto dir = std::filesystem::temp_directory_path() / "drumcal_test_plots";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  FlowPlotOptions opt;
  opt.title = "synthetic bed, rigid rotation";
  ASSERT_TRUE(plot_flow_pattern(dir.string(), "flow", m, a, ux, uy, d, opt));
  EXPECT_EQ(png_size(dir / "flow.png"), std::make_pair(860, 800));
  EXPECT_TRUE(std::filesystem::exists(dir / "flow.gp"));
  EXPECT_TRUE(std::filesystem::exists(dir / "flow_field.dat"));
  auto series = profile_series(d, "synthetic");
  ProfileSeries tgt{"targets", {0.5, 0.8}, {0.05, 0.08}, {0.01, 0.01}, true};
  series.push_back(tgt);
  ASSERT_TRUE(plot_profiles(dir.string(), "profile", series, omega, 0.05, "profile test"));
  EXPECT_EQ(png_size(dir / "profile.png"), std::make_pair(860, 600));
  // A script gnuplot rejects gives false, not an exception.
  std::ofstream(dir / "bad.gp") << "plot 'no_such_file.dat'\n";
  EXPECT_FALSE(run_gnuplot((dir / "bad.gp").string()));
}

}  // namespace
}  // namespace drumcal
