// Fits and ensembles on the drum model itself (not the analytic stand-ins), on 0.05 s runs of
// case 06 at 10 mm (161 cells, about 0.3 s each):
//  - a fit whose box holds drums that find no bed surface goes on past them and reports them;
//  - an ensemble of three members gives, member by member, the angle `drumcal run` gives for the
//    same parameter value (the same forward model through the study's plumbing).
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "support/cli_run.hpp"
#include "support/scratch_test.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kCase06 = std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml";
const std::string kShort =
    "\"numerics.cell_size_m=0.01\", \"numerics.end_time_s=0.05\", \"numerics.average_revolutions=0.01\", "
    "\"outputs.png=false\"";

using Outcome = test_support::DirRun;
using test_support::run_in;

std::vector<std::vector<std::string>> read_csv(const fs::path& f) {
  std::vector<std::vector<std::string>> rows;
  std::ifstream in(f);
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cols;
    std::string cell;
    bool quoted = false;
    for (char ch : line) {
      if (ch == '"') quoted = !quoted;
      else if (ch == ',' && !quoted) cols.push_back(cell), cell.clear();
      else cell += ch;
    }
    cols.push_back(cell);
    rows.push_back(cols);
  }
  return rows;
}

int column(const std::vector<std::string>& header, const std::string& name) {
  for (size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return static_cast<int>(i);
  return -1;
}

class DrumStudies : public test_support::ScratchTest {
 protected:
  DrumStudies() : ScratchTest("drum_studies") {}
};

}  // namespace

// The fill fraction over [0.005, 0.4] with cold starts (a warm start would replace the initial
// bed, and fitting it with warm starts is refused): CRS2's first population (seeded) holds a drum
// of fill 0.005, whose bed never reaches alpha_s = 0.3, so it has no surface. The fit records it
// as failed with the diagnostics' reason, keeps going and ends on a successful point.
TEST_F(DrumStudies, AFitGoesOnPastDrumsWithoutASurfaceAndReportsThem) {
  std::ofstream(dir_ / "fit.toml") << "[model]\nname = \"drum\"\nbase_scene = \"" << kCase06 << "\"\noverrides = [" << kShort
                                   << "]\n[targets]\nfile = \"" << DRUMCAL_SOURCE_ROOT
                                   << "/tests/data/targets/ok.toml\"\nspeeds = [20]\n[[parameter]]\nkey = "
                                      "\"drum.fill_fraction\"\nbounds = [0.005, 0.4]\nstart = 0.35\n[optimizer]\n"
                                      "name = \"crs2_lm\"\nmax_evaluations = 10\n[fidelity]\nwarm_starts = false\n";
  const Outcome o = run_in(dir_, "fit fit.toml --threads 1 --out out");
  ASSERT_EQ(o.status, 0) << o.out;
  const auto rows = read_csv(dir_ / "out/history.csv");
  ASSERT_GE(rows.size(), 11u);
  const int st = column(rows[0], "status"), why = column(rows[0], "reason"), ok20 = column(rows[0], "ok@20rpm");
  ASSERT_GE(st, 0);
  ASSERT_GE(why, 0);
  ASSERT_GE(ok20, 0);
  int no_surface = 0, ok = 0;
  size_t last_no_surface = 0;
  for (size_t i = 1; i < rows.size(); ++i) {
    if (rows[i][st] == "ok") ++ok;
    if (rows[i][st] == "failed" && rows[i][ok20] == "0" &&
        rows[i][why].find("no alpha_s = 0.3 iso-line") != std::string::npos) {
      ++no_surface;
      last_no_surface = i;
    }
  }
  EXPECT_GE(no_surface, 1) << o.out;
  EXPECT_GT(rows.size() - 1, last_no_surface) << "the fit stopped at the failed drum";
  EXPECT_GE(ok, 2);
  const auto fit = nlohmann::json::parse(std::ifstream(dir_ / "out/fit.json"));
  EXPECT_NE(fit["status"], "failed");
  EXPECT_GE(fit["evaluation_counts"]["failed_points"].get<long>(), no_surface);
  EXPECT_TRUE(std::isfinite(fit["misfit"].get<double>()));
  EXPECT_NE(o.out.find("failed points"), std::string::npos) << o.out;
  // Fitting the fill fraction with warm starts would silently ignore it: refused.
  std::string spec;
  {
    std::stringstream ss;
    ss << std::ifstream(dir_ / "fit.toml").rdbuf();
    spec = ss.str();
  }
  spec.replace(spec.find("warm_starts = false"), 19, "warm_starts = true");
  std::ofstream(dir_ / "warm.toml") << spec;
  const Outcome w = run_in(dir_, "fit warm.toml --out out_warm");
  EXPECT_EQ(w.status, 2) << w.out;
  EXPECT_NE(w.out.find("'drum.fill_fraction' sets the initial bed"), std::string::npos) << w.out;
  EXPECT_FALSE(fs::exists(dir_ / "out_warm"));
}

TEST_F(DrumStudies, AnEnsembleOnTheDrumGivesWhatDrumcalRunGivesMemberByMember) {
  std::ofstream(dir_ / "study.toml") << "[model]\nname = \"drum\"\nbase_scene = \"" << kCase06 << "\"\noverrides = ["
                                     << kShort
                                     << "]\n[[parameter]]\nkey = \"wall.friction_angle_deg\"\ndistribution = "
                                        "\"uniform\"\nlo = 10.0\nhi = 50.0\n[outputs]\nspeeds_rpm = [20]\n"
                                        "active_layer = true\n[method]\nname = \"propagation\"\nsamples = 3\nseed = 1\n";
  const Outcome o = run_in(dir_, "ensemble study.toml --quiet --out out");
  ASSERT_EQ(o.status, 0) << o.out;
  const auto study = nlohmann::json::parse(std::ifstream(dir_ / "out/study.json"));
  EXPECT_EQ(study["members"]["done"], 3);
  EXPECT_EQ(study["members"]["failed"], 0);
  const auto rows = read_csv(dir_ / "out/members.csv");
  ASSERT_EQ(rows.size(), 4u);
  const int p = column(rows[0], "wall.friction_angle_deg"), a = column(rows[0], "angle_of_repose_deg@20rpm");
  ASSERT_GE(p, 0);
  ASSERT_GE(a, 0);
  std::vector<double> angles;
  for (size_t i = 1; i < rows.size(); ++i) {
    const double delta = std::stod(rows[i][p]), angle = std::stod(rows[i][a]);
    EXPECT_GE(delta, 10.0);
    EXPECT_LE(delta, 50.0);
    char set[64];
    std::snprintf(set, sizeof set, "%.17g", delta);
    const fs::path out = dir_ / ("run" + std::to_string(i));
    const Outcome r = run_in(dir_, "run \"" + kCase06 +
                                       "\" --quiet --set numerics.cell_size_m=0.01 --set numerics.end_time_s=0.05"
                                       " --set numerics.average_revolutions=0.01 --set outputs.png=false"
                                       " --set wall.friction_angle_deg=" + set + " --out \"" + out.string() + "\"");
    ASSERT_EQ(r.status, 0) << r.out;
    const auto res = nlohmann::json::parse(std::ifstream(out / "result.json"));
    ASSERT_TRUE(res["angle_of_repose_deg"].is_number());
    EXPECT_NEAR(angle, res["angle_of_repose_deg"].get<double>(), 1e-9) << "member " << i << ", delta " << delta;
    angles.push_back(angle);
  }
  // Three different friction angles give three different drums (the parameter reached the model).
  EXPECT_NE(angles[0], angles[1]);
  EXPECT_NE(angles[1], angles[2]);
}
