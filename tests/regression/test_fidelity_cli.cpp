// `drumcal fidelity` end to end on a tiny ladder (case 06 on a 20 mm grid for 0.3 s): the files,
// the reference row's zero error, the Pareto flags of the written table, a failing rung kept with
// its reason, --resume, a reference read from a run folder, and bad input (exit 2, the argument named).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <unistd.h>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "common/gnuplot.hpp"
#include "support/cli_run.hpp"

namespace fs = std::filesystem;

namespace {
const std::string kScene = std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml";
// 33 cells, 300 steps: ~0.3 s a run
const std::string kTiny =
    " --set numerics.cell_size_m=0.02 --set numerics.end_time_s=0.3 --set numerics.average_revolutions=0.05";
// particles.alpha_init = 0.629 (0.001 below alpha_max) fails at t = 0 on the speed bound
// (experiments/stability/results/stability.csv, row alpha_init_0.629)
const std::string kRungs =
    " --rung 'short: numerics.end_time_s=0.15'"
    " --rung 'overpacked bed: particles.alpha_init=0.629'";

struct Cli {
  int code = -1;
  std::string out, err;
};

using test_support::slurp;

Cli fidelity(const std::string& args) {
  // per process: ctest -j runs this file's tests concurrently, each in its own process (a shared
  // file name let one test read the other's stderr)
  const std::string tag = std::to_string(::getpid());
  const fs::path o = fs::temp_directory_path() / ("drumcal_fidelity_stdout_" + tag + ".txt");
  const fs::path e = fs::temp_directory_path() / ("drumcal_fidelity_stderr_" + tag + ".txt");
  const std::string cmd = std::string(DRUMCAL_BINARY) + " fidelity " + args + " >" + o.string() + " 2>" + e.string();
  const int rc = std::system(cmd.c_str());
  Cli c;
  c.code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  c.out = slurp(o);
  c.err = slurp(e);
  std::error_code ec;
  fs::remove(o, ec);
  fs::remove(e, ec);
  return c;
}

const nlohmann::json* row_named(const nlohmann::json& rungs, const std::string& name) {
  for (const auto& r : rungs)
    if (r["rung"] == name) return &r;
  return nullptr;
}

// Independent of the library: a row is on the front iff it has all three numbers and no other such
// row is <= in all three and < in one.
void expect_pareto_flags_match_the_table(const nlohmann::json& rungs) {
  auto has = [](const nlohmann::json& r) {
    return r["angle_error_deg"].is_number() && r["profile_rms_m_s"].is_number() && r["wall_time_s"].get<double>() > 0;
  };
  for (const auto& r : rungs) {
    bool front = has(r);
    for (const auto& o : rungs) {
      if (&o == &r || !has(o) || !front) continue;
      const double t = o["wall_time_s"], a = o["angle_error_deg"], p = o["profile_rms_m_s"];
      const double T = r["wall_time_s"], A = r["angle_error_deg"], P = r["profile_rms_m_s"];
      if (t <= T && a <= A && p <= P && (t < T || a < A || p < P)) front = false;
    }
    EXPECT_EQ(r["pareto"].get<bool>(), front) << r["rung"];
  }
}
}  // namespace

TEST(FidelityCli, TinyLadderWritesTheTableWithAZeroErrorReferenceAndKeepsTheFailedRung) {
  const fs::path out = fs::temp_directory_path() / "drumcal_test_fidelity";
  fs::remove_all(out);
  const Cli c = fidelity(kScene + kTiny + kRungs + " --jobs 2 --out " + out.string());
  ASSERT_EQ(c.code, 0) << c.out << c.err;
  for (const char* f : {"ladder.csv", "ladder.json", "ladder.dat", "ladder.gp"}) EXPECT_TRUE(fs::exists(out / f)) << f;
  if (drumcal::gnuplot_available()) {
    EXPECT_TRUE(fs::exists(out / "ladder.png"));
  }
  for (const auto& e : fs::directory_iterator(out))  // nothing half-written left behind
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();

  const auto j = nlohmann::json::parse(slurp(out / "ladder.json"));
  EXPECT_EQ(j["rpm"], 20.0);
  const auto& rungs = j["rungs"];
  ASSERT_EQ(rungs.size(), 3u);
  const auto* ref = row_named(rungs, "reference");
  const auto* shorter = row_named(rungs, "short");
  const auto* bad = row_named(rungs, "overpacked bed");
  ASSERT_TRUE(ref && shorter && bad);
  EXPECT_EQ((*ref)["role"], "reference");
  EXPECT_EQ((*ref)["status"], "ok");
  EXPECT_EQ((*ref)["cells"], 33);
  EXPECT_EQ((*ref)["angle_error_deg"], 0.0);
  EXPECT_EQ((*ref)["profile_rms_m_s"], 0.0);
  EXPECT_EQ((*ref)["active_layer_error_m"], 0.0);
  EXPECT_EQ((*ref)["mode"], "transient");
  EXPECT_TRUE((*ref)["pareto"].get<bool>());  // zero error: nothing can dominate it

  EXPECT_EQ((*shorter)["status"], "ok");
  EXPECT_EQ((*shorter)["overrides"], nlohmann::json::array({"numerics.end_time_s=0.15"}));
  EXPECT_EQ((*shorter)["steps"], 150);  // half the reference's 300 fixed 1 ms steps
  EXPECT_GT((*shorter)["angle_error_deg"].get<double>(), 0.0);
  EXPECT_GT((*shorter)["profile_rms_m_s"].get<double>(), 0.0);

  EXPECT_EQ((*bad)["status"], "failed");
  EXPECT_NE((*bad)["reason"].get<std::string>().find("t = 0 s"), std::string::npos) << (*bad)["reason"];
  EXPECT_TRUE((*bad)["angle_error_deg"].is_null());
  EXPECT_FALSE((*bad)["pareto"].get<bool>());
  expect_pareto_flags_match_the_table(rungs);

  // the CSV has the same rows; each run has its `drumcal run` folder
  const std::string csv = slurp(out / "ladder.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 4);
  EXPECT_NE(csv.find("overpacked bed,rung,particles.alpha_init=0.629,failed,\"t = 0 s"), std::string::npos) << csv;
  EXPECT_TRUE(fs::exists(fs::path((*ref)["output_dir"].get<std::string>()) / "result.json"));
  // a progress line per finished run
  for (const char* name : {"reference: ok", "short: ok", "overpacked bed: failed"})
    EXPECT_NE(c.err.find(name), std::string::npos) << c.err;

  // --resume: the same ladder again reads every finished run instead of running it
  const Cli c3 = fidelity(kScene + kTiny + kRungs + " --resume --out " + out.string());
  ASSERT_EQ(c3.code, 0) << c3.out << c3.err;
  const auto j3 = nlohmann::json::parse(slurp(out / "ladder.json"));
  ASSERT_EQ(j3["rungs"].size(), 3u);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_TRUE(j3["rungs"][k]["reused"].get<bool>()) << k;
    EXPECT_EQ(j3["rungs"][k]["wall_time_s"], rungs[k]["wall_time_s"]) << k;
    EXPECT_EQ(j3["rungs"][k]["angle_error_deg"], rungs[k]["angle_error_deg"]) << k;
    EXPECT_EQ(j3["rungs"][k]["pareto"], rungs[k]["pareto"]) << k;
  }
  EXPECT_NE(c3.err.find("short: ok"), std::string::npos) << c3.err;
  EXPECT_NE(c3.err.find("(reused)"), std::string::npos) << c3.err;
  // a changed rung is run again, not reused
  const Cli c4 = fidelity(kScene + kTiny + " --rung 'short: numerics.end_time_s=0.2' --resume --out " + out.string());
  ASSERT_EQ(c4.code, 0) << c4.out << c4.err;
  const auto j4 = nlohmann::json::parse(slurp(out / "ladder.json"));
  EXPECT_TRUE(j4["rungs"][0]["reused"].get<bool>());
  EXPECT_FALSE(j4["rungs"][1]["reused"].get<bool>());
  EXPECT_EQ(j4["rungs"][1]["steps"], 200);

  // The same ladder against the reference folder: the reference is read, not run again.
  const fs::path out2 = fs::temp_directory_path() / "drumcal_test_fidelity_ref";
  fs::remove_all(out2);
  const Cli c2 = fidelity(kScene + kTiny + " --rung 'short: numerics.end_time_s=0.15' --reference " +
                          (*ref)["output_dir"].get<std::string>() + " --out " + out2.string());
  ASSERT_EQ(c2.code, 0) << c2.out << c2.err;
  const auto j2 = nlohmann::json::parse(slurp(out2 / "ladder.json"));
  ASSERT_EQ(j2["rungs"].size(), 2u);
  EXPECT_EQ(j2["rungs"][0]["wall_time_s"], (*ref)["wall_time_s"]);
  EXPECT_EQ(j2["rungs"][0]["angle_error_deg"], 0.0);
  EXPECT_EQ(c2.err.find("reference: ok"), std::string::npos) << "the reference ran again: " << c2.err;
  // deterministic solver: the same rung gives the same errors
  EXPECT_EQ(j2["rungs"][1]["angle_error_deg"], (*shorter)["angle_error_deg"]);
  EXPECT_EQ(j2["rungs"][1]["profile_rms_m_s"], (*shorter)["profile_rms_m_s"]);
  fs::remove_all(out);
  fs::remove_all(out2);
}

TEST(FidelityCli, BadInputNamesTheArgumentAndExitsBeforeRunning) {
  const fs::path out = fs::temp_directory_path() / "drumcal_test_fidelity_bad";
  fs::remove_all(out);
  {  // unknown key in a rung: the rung and the key named
    const Cli c = fidelity(kScene + kTiny + " --rung 'typo: numerics.cel_size_m=0.01' --out " + out.string());
    EXPECT_EQ(c.code, 2);
    EXPECT_NE(c.err.find("--rung 'typo: numerics.cel_size_m=0.01'"), std::string::npos) << c.err;
    EXPECT_NE(c.err.find("numerics.cel_size_m"), std::string::npos) << c.err;
    EXPECT_NE(c.err.find("numerics.cell_size_m"), std::string::npos) << "no nearest key: " << c.err;
  }
  {  // a value out of range in a rung
    const Cli c = fidelity(kScene + kTiny + " --rung 'neg: numerics.cell_size_m=-1' --out " + out.string());
    EXPECT_EQ(c.code, 2);
    EXPECT_NE(c.err.find("--rung 'neg"), std::string::npos) << c.err;
  }
  {  // malformed rung text
    const Cli c = fidelity(kScene + kTiny + " --rung 'no colon numerics.dt_s=1e-3' --out " + out.string());
    EXPECT_EQ(c.code, 2);
    EXPECT_NE(c.err.find("--rung 'no colon numerics.dt_s=1e-3'"), std::string::npos) << c.err;
  }
  {  // missing reference folder
    const Cli c = fidelity(kScene + kTiny + " --reference /nonexistent/drumcal_ref --out " + out.string());
    EXPECT_EQ(c.code, 2);
    EXPECT_NE(c.err.find("--reference /nonexistent/drumcal_ref"), std::string::npos) << c.err;
  }
  {  // two rungs with one name
    const Cli c = fidelity(kScene + kTiny + " --rung 'a: numerics.dt_s=1e-3' --rung 'a: numerics.dt_s=5e-4' --out " +
                           out.string());
    EXPECT_EQ(c.code, 2);
    EXPECT_NE(c.err.find("already used"), std::string::npos) << c.err;
  }
  {  // noise probe: not a scene key, not a float key, a change out of range
    Cli c = fidelity(kScene + kTiny + " --rung 'short: numerics.end_time_s=0.15'" + " --noise wall.specularty --out " + out.string());
    EXPECT_EQ(c.code, 2);
    EXPECT_NE(c.err.find("--noise wall.specularty: not a scene key"), std::string::npos) << c.err;
    EXPECT_NE(c.err.find("wall.specularity"), std::string::npos) << "no nearest key: " << c.err;
    c = fidelity(kScene + kTiny + " --rung 'short: numerics.end_time_s=0.15'" + " --noise numerics.auto_steady --out " + out.string());
    EXPECT_EQ(c.code, 2);
    EXPECT_NE(c.err.find("needs a float key"), std::string::npos) << c.err;
    c = fidelity(kScene + kTiny + " --rung 'short: numerics.end_time_s=0.15'" + " --noise wall.specularity=0.9 --out " + out.string());
    EXPECT_EQ(c.code, 2);
    EXPECT_NE(c.err.find("must be in [0, 0.5]"), std::string::npos) << c.err;
    c = fidelity(kScene + kTiny + " --rung 'short: numerics.end_time_s=0.15'" + " --noise wall.specularity=abc --out " + out.string());
    EXPECT_EQ(c.code, 2);
    EXPECT_NE(c.err.find("REL must be a number"), std::string::npos) << c.err;
  }
  EXPECT_FALSE(fs::exists(out)) << "bad input must stop before anything is written";
}

TEST(FidelityCli, NoiseProbeRepeatsEachRunAndReportsHowFarItsOutputsMove) {
  const fs::path out = fs::temp_directory_path() / ("drumcal_test_fidelity_noise_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const std::string rung = " --rung 'short: numerics.end_time_s=0.15'";
  // REL = 0: the same scene twice. The solver is deterministic, so both noises are exactly 0.
  Cli c = fidelity(kScene + kTiny + rung + " --noise wall.specularity=0 --quiet --out " + out.string());
  ASSERT_EQ(c.code, 0) << c.out << c.err;
  EXPECT_NE(c.out.find("noise angle [deg]"), std::string::npos) << c.out;
  auto j = nlohmann::json::parse(slurp(out / "ladder.json"));
  EXPECT_EQ(j["noise"]["key"], "wall.specularity");
  ASSERT_EQ(j["rungs"].size(), 2u);  // the probes are not rows of their own
  for (const auto& r : j["rungs"]) {
    ASSERT_TRUE(r["noise_angle_deg"].is_number()) << r;
    EXPECT_EQ(r["noise_angle_deg"].get<double>(), 0.0) << r["rung"];
    EXPECT_EQ(r["noise_profile_rms_m_s"].get<double>(), 0.0) << r["rung"];
    EXPECT_EQ(r["noise_status"], "ok");
    EXPECT_TRUE(fs::exists(r["output_dir"].get<std::string>() + "-noise/result.json")) << r["rung"];
  }
  // A finite change of the wall friction angle (30 -> 30.3 deg) moves the angle of repose.
  c = fidelity(kScene + kTiny + rung + " --noise wall.friction_angle_deg=0.01 --quiet --out " + out.string());
  ASSERT_EQ(c.code, 0) << c.out << c.err;
  j = nlohmann::json::parse(slurp(out / "ladder.json"));
  const auto* ref = row_named(j["rungs"], "reference");
  ASSERT_NE(ref, nullptr);
  EXPECT_GT((*ref)["noise_angle_deg"].get<double>(), 0.0);
  EXPECT_NE(slurp(out / "ladder.csv").find(",noise_angle_deg,noise_profile_rms_m_s,noise_status"),
            std::string::npos);
  fs::remove_all(out);
}
