// All-or-nothing output folders (common/output_folder.hpp) and `drumcal run --from`: a staged
// folder replaces the previous one as a whole, a failed run leaves its failure record and no
// earlier state, field or picture, and --from refuses a failed, incomplete or other-grid folder
// before any work, takes the stored field exactly (state.json round trip) and really starts
// from it.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>
#include <string>

#include "core/run_output.hpp"
#include "common/output_folder.hpp"
#include "common/input_error.hpp"
#include "scene/scene_io.hpp"
#include "support/cli_run.hpp"
#include "support/mpi_scratch.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kScene = std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml";
// The short coarse run of test_run_cli.cpp (10 mm grid, 161 cells, a few steps).
const std::string kShort =
    " --set numerics.cell_size_m=0.01 --set numerics.end_time_s=0.005"
    " --set numerics.average_revolutions=0.001 --set numerics.regularisation.theta_min_m2s2=1e-4"
    " --set numerics.regularisation.g0_alpha_ratio=0.999";
// The diverging run of test_run_cli.cpp: fails at t ~ 0.026 s with status "failed" (the
// algebraic Theta without its two limiters).
const std::string kDiverging =
    " --set numerics.cell_size_m=0.01 --set numerics.end_time_s=0.2 --set numerics.average_revolutions=0.01"
    " --set models.granular_temperature.model=algebraic"
    " --set numerics.regularisation.theta_dilute_alpha=1e-9 --set numerics.regularisation.theta_max_m2s2=1e6";

using Cli = test_support::ErrRun;
using test_support::slurp;

// The scratch folder of this test process, removed when it exits.
const test_support::ScratchRoot scratch_root("outdirs");

fs::path scratch(const std::string& name) { return scratch_root.make(name); }

Cli drumcal_run(const std::string& args, const fs::path& logdir) {
  const fs::path err = logdir / "stderr.txt";
  const std::string cmd = std::string(DRUMCAL_BINARY) + " run " + args + " --quiet >/dev/null 2>" + err.string();
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(err)};
}

nlohmann::json read_json(const fs::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

// Every file the manifest lists exists with its size, and nothing else is in the folder.
void expect_matches_manifest(const fs::path& dir) {
  const drumcal::Manifest m = drumcal::read_manifest(dir.string());
  ASSERT_TRUE(m.present) << dir;
  std::set<std::string> listed;
  for (const auto& [rel, bytes] : m.files) {
    listed.insert(rel);
    ASSERT_TRUE(fs::exists(dir / rel)) << rel;
    EXPECT_EQ(fs::file_size(dir / rel), bytes) << rel;
  }
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().filename() != drumcal::kManifestName) {
      EXPECT_TRUE(listed.count(fs::relative(e.path(), dir).generic_string())) << "unlisted file " << e.path();
    }
  }
}

// No staging folder of `dir` is left beside it.
void expect_no_staging(const fs::path& dir) {
  const std::string prefix = dir.filename().string() + ".tmp-";
  for (const auto& e : fs::directory_iterator(dir.parent_path()))
    EXPECT_NE(e.path().filename().string().rfind(prefix, 0), 0u) << "left behind: " << e.path();
}

}  // namespace

TEST(OutputFolder, StagedFolderReplacesThePreviousFolderAsAWhole) {
  const fs::path base = scratch("staged");
  const fs::path dir = base / "out";
  {
    drumcal::StagedFolder s(dir.string(), "test", {"a.txt"});
    EXPECT_FALSE(fs::exists(dir));  // nothing at the target until the commit
    std::ofstream(fs::path(s.path()) / "a.txt") << "first";
    std::ofstream(fs::path(s.path()) / "old_only.txt") << "from the first run";
    s.commit("ok");
  }
  EXPECT_EQ(slurp(dir / "a.txt"), "first");
  expect_matches_manifest(dir);
  {
    drumcal::StagedFolder s(dir.string(), "test", {"a.txt"});
    std::ofstream(fs::path(s.path()) / "a.txt") << "second";
    fs::create_directories(fs::path(s.path()) / "sub");
    std::ofstream(fs::path(s.path()) / "sub" / "b.txt") << "nested";
    EXPECT_EQ(slurp(dir / "a.txt"), "first");  // the previous folder stays until the swap
    s.commit("failed", "why it failed");
  }
  EXPECT_EQ(slurp(dir / "a.txt"), "second");
  EXPECT_FALSE(fs::exists(dir / "old_only.txt"));  // nothing of the previous folder is left
  const drumcal::Manifest m = drumcal::read_manifest(dir.string());
  EXPECT_EQ(m.command, "test");
  EXPECT_EQ(m.status, "failed");
  EXPECT_EQ(m.reason, "why it failed");
  ASSERT_EQ(m.files.size(), 2u);
  EXPECT_EQ(m.files[1].first, "sub/b.txt");
  EXPECT_EQ(m.files[1].second, 6u);
  expect_matches_manifest(dir);
  expect_no_staging(dir);
}

TEST(OutputFolder, AnAbandonedStagingLeavesThePreviousFolderAndIsCleanedLater) {
  const fs::path base = scratch("abandon");
  const fs::path dir = base / "out";
  {
    drumcal::StagedFolder s(dir.string(), "test", {});
    std::ofstream(fs::path(s.path()) / "a.txt") << "kept";
    s.commit("ok");
  }
  {
    drumcal::StagedFolder s(dir.string(), "test", {});  // an error before the commit
    std::ofstream(fs::path(s.path()) / "a.txt") << "never shown";
  }
  EXPECT_EQ(slurp(dir / "a.txt"), "kept");
  expect_no_staging(dir);
  // A staging folder of a process that no longer runs (as a kill -9 leaves it) is removed by the
  // next staging of the same folder; one of a running process is left alone.
  const pid_t child = ::fork();
  if (child == 0) std::_Exit(0);
  ::waitpid(child, nullptr, 0);
  const fs::path dead = drumcal::staging_folder_name(dir.string(), child);
  const fs::path alive = drumcal::staging_folder_name(dir.string(), ::getppid());
  fs::create_directories(dead);
  fs::create_directories(alive);
  std::ofstream(fs::path(dead) / "partial.vtu") << "<VTKFile";
  {
    drumcal::StagedFolder s(dir.string(), "test", {});
    EXPECT_FALSE(fs::exists(dead));
    EXPECT_TRUE(fs::exists(alive));
  }
  fs::remove_all(alive);
}

TEST(OutputFolder, AFolderOfOtherFilesIsNeverReplaced) {
  const fs::path base = scratch("foreign");
  std::ofstream(base / "notes.txt") << "the user's own file";
  EXPECT_THROW(drumcal::check_output_folder(base.string(), {"result.json"}), std::runtime_error);
  EXPECT_THROW(drumcal::StagedFolder(base.string(), "run", {"result.json"}), std::runtime_error);
  EXPECT_THROW(drumcal::check_output_folder(".", {}), std::runtime_error);
  EXPECT_TRUE(fs::exists(base / "notes.txt"));
  // drumcal run refuses it before running, with exit 2.
  const Cli r = drumcal_run(kScene + kShort + " --out " + base.string(), base.parent_path());
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("drumcal: error: --out:"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(base / "notes.txt"), "the user's own file");
}

// Defect of issue 21: a failed run replaced result.json but kept the earlier run's state.json,
// profile.csv, VTU and PNG files.
TEST(RunOutputs, AFailedRunLeavesItsFailureRecordAndNothingOfTheEarlierRun) {
  const fs::path base = scratch("failed_after_ok");
  const fs::path out = base / "out";
  ASSERT_EQ(drumcal_run(kScene + kShort + " --out " + out.string(), base).status, 0);
  ASSERT_TRUE(fs::exists(out / "state.json"));
  ASSERT_TRUE(fs::exists(out / "profile.csv"));
  ASSERT_TRUE(fs::exists(out / "field_last.vtu"));
  expect_matches_manifest(out);
  EXPECT_EQ(drumcal::read_manifest(out.string()).status, "ok");

  const Cli r = drumcal_run(kScene + kDiverging + " --out " + out.string(), base);
  EXPECT_EQ(r.status, 3) << r.err;
  const auto j = read_json(out / "result.json");
  EXPECT_EQ(j["status"], "failed");
  EXPECT_NE(j["reason"].get<std::string>().find("t = "), std::string::npos);
  for (const char* stale : {"state.json", "profile.csv", "field_last.vtu", "field_average.vtu", "flow_pattern.png",
                            "profile.png", "flow_pattern.gp"})
    EXPECT_FALSE(fs::exists(out / stale)) << stale << " of the earlier run is still there";
  const drumcal::Manifest m = drumcal::read_manifest(out.string());
  EXPECT_EQ(m.status, "failed");
  EXPECT_EQ(m.reason, j["reason"].get<std::string>());
  expect_matches_manifest(out);
  expect_no_staging(out);
}

// Defect of issue 21: --from then warm-started from the stale state.json without a word.
TEST(RunFrom, RefusesAFailedRunFolderBeforeAnyWork) {
  const fs::path base = scratch("from_failed");
  const fs::path failed = base / "failed", out = base / "out";
  ASSERT_EQ(drumcal_run(kScene + kShort + " --out " + failed.string(), base).status, 0);
  ASSERT_EQ(drumcal_run(kScene + kDiverging + " --out " + failed.string(), base).status, 3);
  const Cli r = drumcal_run(kScene + kShort + " --from " + failed.string() + " --out " + out.string(), base);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("drumcal: error: --from " + failed.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("status 'failed'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));  // refused before any output
}

TEST(RunFrom, RefusesAFolderWithoutManifest) {
  const fs::path base = scratch("from_incomplete");
  const fs::path done = base / "done", out = base / "out";
  ASSERT_EQ(drumcal_run(kScene + kShort + " --out " + done.string(), base).status, 0);
  fs::remove(done / drumcal::kManifestName);  // as a folder written in place and killed would be
  const Cli r = drumcal_run(kScene + kShort + " --from " + done.string() + " --out " + out.string(), base);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("not a complete `drumcal run` output folder"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

// The current behaviour on another grid: a refusal naming both grids (no silent cold start).
TEST(RunFrom, RefusesAStateOnAnotherGrid) {
  const fs::path base = scratch("from_grid");
  const fs::path done = base / "done", out = base / "out";
  ASSERT_EQ(drumcal_run(kScene + kShort + " --out " + done.string(), base).status, 0);
  const Cli r = drumcal_run(kScene + kShort + " --set numerics.cell_size_m=0.008 --from " + done.string() +
                                " --out " + out.string(),
                            base);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("the state is on another grid (cell_size_m 0.010000"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("numerics.cell_size_m 0.008"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

// A warm start really starts from the stored field: the run from A's end differs from a cold
// run of the same scene, which reproduces A exactly.
TEST(RunFrom, AWarmStartContinuesFromTheStoredField) {
  const fs::path base = scratch("from_warm");
  const fs::path a = base / "a", warm = base / "warm", cold = base / "cold";
  ASSERT_EQ(drumcal_run(kScene + kShort + " --out " + a.string(), base).status, 0);
  ASSERT_EQ(drumcal_run(kScene + kShort + " --from " + a.string() + " --out " + warm.string(), base).status, 0);
  ASSERT_EQ(drumcal_run(kScene + kShort + " --out " + cold.string(), base).status, 0);
  const auto ja = read_json(a / "result.json"), jw = read_json(warm / "result.json"), jc = read_json(cold / "result.json");
  EXPECT_EQ(ja["speed_max_m_s"], jc["speed_max_m_s"]);  // the cold run is deterministic
  EXPECT_EQ(read_json(a / "state.json")["fields"], read_json(cold / "state.json")["fields"]);
  // Spun up for 5 ms from rest, the bed moves faster after 10 ms than after 5 ms.
  EXPECT_GT(jw["speed_max_m_s"].get<double>(), 1.2 * jc["speed_max_m_s"].get<double>())
      << jw["speed_max_m_s"] << " vs " << jc["speed_max_m_s"];
  EXPECT_NE(read_json(warm / "state.json")["fields"], read_json(cold / "state.json")["fields"]);
}

// state.json written by write_run_outputs and read back by read_state gives the field bit for
// bit (17 significant digits), on the grid it names.
TEST(RunFrom, StateJsonRoundTripIsExact) {
  const fs::path base = scratch("roundtrip");
  const drumcal::Scene scene = drumcal::load_scene(
      kScene, {"numerics.cell_size_m=0.01", "outputs.vtk=false", "outputs.png=false", "outputs.csv=false"});
  drumcal::RunResult r;
  r.ok = true;
  const int n = 161;
  r.last.resize(n);
  r.average.resize(n);
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (Eigen::VectorXd* v : {&r.last.alpha_s, &r.last.us_x, &r.last.us_y, &r.last.ug_x, &r.last.ug_y, &r.last.p,
                             &r.last.theta})
    for (int c = 0; c < n; ++c) (*v)[c] = u(rng) * std::pow(10.0, static_cast<int>(u(rng) * 30));
  r.simulated_time_s = 0.25;
  drumcal::write_run_outputs((base / "out").string(), scene, r);
  const drumcal::FlowField f = drumcal::read_state((base / "out").string(), scene);
  ASSERT_EQ(f.size(), n);
  EXPECT_EQ(f.alpha_s, r.last.alpha_s);
  EXPECT_EQ(f.us_x, r.last.us_x);
  EXPECT_EQ(f.us_y, r.last.us_y);
  EXPECT_EQ(f.ug_x, r.last.ug_x);
  EXPECT_EQ(f.ug_y, r.last.ug_y);
  EXPECT_EQ(f.p, r.last.p);
  EXPECT_EQ(f.theta, r.last.theta);
  // On another grid the same folder is refused.
  const drumcal::Scene other = drumcal::load_scene(kScene, {"numerics.cell_size_m=0.008"});
  EXPECT_THROW(drumcal::read_state((base / "out").string(), other), drumcal::InputError);
}
