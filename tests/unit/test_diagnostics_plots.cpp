// PNG pictures (solver/output/plots.hpp, common/gnuplot.hpp): data, script and PNG are produced when gnuplot runs;
// the PNG is a real PNG of the requested size.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "diagnostics/bed_diagnostics.hpp"
#include "common/gnuplot.hpp"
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

/// Names in `dir` that hold ".tmp" (a temporary left behind).
std::vector<std::string> temporaries(const std::filesystem::path& dir) {
  std::vector<std::string> t;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp") != std::string::npos) t.push_back(e.path().filename().string());
  return t;
}

TEST(Plots, RenderPngFromAnInlineScriptAndFailureLeavesNothing) {
  if (!gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const auto dir = std::filesystem::temp_directory_path() / "drumcal_test_render_png";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::string w;
  ASSERT_TRUE(render_png("$d << EOD\n0 0\n1 1\nEOD\nset terminal @TERMINAL@\nset output @OUTPUT@\nplot $d w l\n",
                         (dir / "a.png").string(), &w))
      << w;
  EXPECT_EQ(png_size(dir / "a.png"), std::make_pair(900, 600));
  EXPECT_TRUE(temporaries(dir).empty());
  // gnuplot rejects the script: false with a warning, no picture, no temporary
  EXPECT_FALSE(render_png("set terminal @TERMINAL@\nset output @OUTPUT@\nplot 'no_such_file.dat'\n",
                          (dir / "b.png").string(), &w));
  EXPECT_NE(w.find("gnuplot failed"), std::string::npos) << w;
  EXPECT_FALSE(std::filesystem::exists(dir / "b.png"));
  EXPECT_TRUE(temporaries(dir).empty());
  // one script, two pictures: both renamed into place
  std::ofstream(dir / "two.gp") << "set terminal " << gnuplot_png_terminal() << " size 300,200\n"
                                << "set output 'c.png.tmp'\nplot x\nset output 'd.png.tmp'\nplot -x\n";
  EXPECT_TRUE(finish_pngs((dir / "two.gp").string(), {{(dir / "c.png.tmp").string(), (dir / "c.png").string()},
                                                      {(dir / "d.png.tmp").string(), (dir / "d.png").string()}}));
  EXPECT_EQ(png_size(dir / "c.png"), std::make_pair(300, 200));
  EXPECT_EQ(png_size(dir / "d.png"), std::make_pair(300, 200));
  // a script that fails after its first picture: neither is renamed, both temporaries removed
  std::ofstream(dir / "half.gp") << "set terminal " << gnuplot_png_terminal() << " size 300,200\n"
                                 << "set output 'e.png.tmp'\nplot x\nset output 'f.png.tmp'\nplot 'no_such_file.dat'\n";
  EXPECT_FALSE(finish_pngs((dir / "half.gp").string(), {{(dir / "e.png.tmp").string(), (dir / "e.png").string()},
                                                        {(dir / "f.png.tmp").string(), (dir / "f.png").string()}},
                           &w));
  EXPECT_FALSE(std::filesystem::exists(dir / "e.png"));
  EXPECT_FALSE(std::filesystem::exists(dir / "f.png"));
  EXPECT_TRUE(temporaries(dir).empty());
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace drumcal
