// Issue 7, point 3: bad input to the drumcal executable. Each case runs the built binary on a
// hand-written bad file (tests/data/{scenes,targets,fits,studies,pept}/) and checks that it
// exits with status 2 (InputError), that the message names the file, the key and the allowed
// range where there is one, and that the output folder was not created (or holds no file) and no
// temporary "*.tmp.*" file is left. Every case fails while parsing, before any forward run, so
// each takes well under a second. The scene parser's messages are checked in detail by
// tests/unit/test_scene.cpp; here the scenes only check the command's exit and its output folder.
// The last test checks the atomic writer itself: an error while writing leaves no partial file.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <stdexcept>
#include <vector>

#include "common/atomic_file.hpp"
#include "support/cli_run.hpp"
#include "support/scratch_test.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kRoot = DRUMCAL_SOURCE_ROOT;
std::string data(const std::string& f) { return kRoot + "/tests/data/" + f; }

using Outcome = test_support::ErrRun;

/// A fresh scratch folder per test (removed at the end of the test).
class BadInput : public test_support::ScratchTest {
 protected:
  BadInput() : ScratchTest("bad_input") {}

  /// Runs `drumcal ARGS` in the scratch folder; stdout is dropped, stderr captured.
  Outcome run(const std::string& args) const { return test_support::run_in_stderr(dir_, args); }

  /// Files below `d` (recursively); none when `d` does not exist.
  static std::vector<std::string> files_below(const fs::path& d) {
    std::vector<std::string> out;
    if (!fs::exists(d)) return out;
    for (const auto& e : fs::recursive_directory_iterator(d))
      if (!e.is_directory()) out.push_back(e.path().string());
    return out;
  }

  /// The rule of the issue for one bad input: exit status 2, "drumcal: error:" with every
  /// `expect` substring, and nothing written: `out` absent (or without files) and no file at all
  /// left in the scratch folder (no result, no *.tmp.*).
  void expect_rejected(const std::string& args, const std::vector<std::string>& expect,
                       const fs::path& out) const {
    const Outcome o = run(args);
    EXPECT_EQ(o.status, 2) << args << "\n" << o.err;
    EXPECT_NE(o.err.find("drumcal: error: "), std::string::npos) << o.err;
    for (const auto& e : expect) EXPECT_NE(o.err.find(e), std::string::npos) << "want '" << e << "' in: " << o.err;
    EXPECT_FALSE(fs::exists(out)) << out << " was created for: " << args;
    EXPECT_TRUE(files_below(dir_).empty()) << "files left by: " << args << ": " << files_below(dir_).front();
  }

  /// A regular file in the scratch folder: a folder below it can never be created, whoever runs
  /// the test (root included, who may write into read-only folders).
  fs::path blocker() const {
    const fs::path f = dir_ / "blocker";
    std::ofstream(f) << "a file, not a folder\n";
    return f;
  }
};

}  // namespace

TEST_F(BadInput, SceneErrorsExitTwoAndCreateNoOutputFolder) {
  // Malformed TOML, unknown key, wrong type, out-of-range value, missing base scene.
  const fs::path out = dir_ / "out";
  struct Case {
    const char* file;
    std::vector<std::string> expect;
  };
  const std::vector<Case> cases = {
      {"bad_syntax.toml", {"bad_syntax.toml:2:", "TOML syntax error"}},
      {"unknown_key.toml", {"unknown_key.toml:3", "'wall.specularty'", "did you mean 'wall.specularity'"}},
      {"wrong_type.toml", {"wrong_type.toml:3", "'drum.diameter_m'", "(0, inf) m"}},
      {"specularity_gt_1.toml", {"specularity_gt_1.toml:3", "'wall.specularity'", "[0, 1]"}},
      {"missing_base.toml", {"missing_base.toml:1", "'base'", "no_such_base.toml", "not found"}},
  };
  for (const auto& c : cases) {
    const std::string scene = "\"" + data("scenes/") + c.file + "\"";
    expect_rejected("run " + scene + " --quiet --out \"" + out.string() + "\"", c.expect, out);
    expect_rejected("check " + scene, c.expect, out);
  }
  expect_rejected("check \"" + data("scenes/does_not_exist.toml") + "\"",
                  {"does_not_exist.toml", "not found"}, out);
  // `run` checks that the scene exists in its command line (CLI11's own exit status, 105).
  const Outcome o = run("run \"" + data("scenes/does_not_exist.toml") + "\" --out \"" + out.string() + "\"");
  EXPECT_NE(o.status, 0) << o.err;
  EXPECT_NE(o.err.find("does_not_exist.toml"), std::string::npos) << o.err;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(BadInput, RunIntoAnUnwritableOutputFolderStopsBeforeTheSolver) {
  const fs::path out = blocker() / "out";
  const Outcome o = run("run \"" + kRoot + "/experiments/study/case06.toml\" --quiet --out \"" +
                        out.string() + "\"");
  EXPECT_EQ(o.status, 2) << o.err;
  EXPECT_NE(o.err.find("cannot create output folder"), std::string::npos) << o.err;
  EXPECT_NE(o.err.find(out.string()), std::string::npos) << o.err;
  EXPECT_EQ(files_below(dir_).size(), 1u);  // the blocker only
}

TEST_F(BadInput, TargetsFileErrorsThroughFit) {
  // A targets file is read by `drumcal fit`: each bad one behind the same valid fit spec.
  const fs::path out = dir_ / "out";
  struct Case {
    const char* file;
    std::vector<std::string> expect;
  };
  const std::vector<Case> cases = {
      {"negative_sigma.toml",
       {"negative_sigma.toml:9", "'speed[0].angle_sigma_deg'", "= -0.5 must be > 0", "(0, inf) degrees"}},
      {"missing_rpm.toml", {"missing_rpm.toml:", "'speed[0].rpm'", "missing"}},
      {"profile_negative_sigma.toml",
       {"profile_negative_sigma.toml:10", "'speed[0].profile'", "sigma = -0.02", "(0, inf) m/s"}},
      {"uncertainty_not_table.toml", {"uncertainty_not_table.toml:2", "'uncertainty'", "must be a table"}},
      {"bad_syntax.toml", {"bad_syntax.toml:2", "TOML syntax error"}},
      {"unknown_key.toml",
       {"unknown_key.toml:9", "'speed[0].angle_sigma_dg'", "unknown key", "angle_sigma_deg"}},
      {"angle_out_of_range.toml",
       {"angle_out_of_range.toml:8", "'speed[0].angle_of_repose_deg'", "120", "(-90, 90) degrees"}},
  };
  for (const auto& c : cases) {
    const fs::path spec = dir_ / "spec.toml";
    std::ofstream(spec) << "[model]\nname = \"drum_surrogate\"\n[targets]\nfile = \""
                        << data("targets/") << c.file
                        << "\"\nspeeds = [20]\n[[parameter]]\nkey = \"wall.specularity\"\n"
                           "bounds = [0.001, 1.0]\nstart = 0.1\n";
    const Outcome o = run("fit \"" + spec.string() + "\" --quiet --out \"" + out.string() + "\"");
    fs::remove(spec);
    EXPECT_EQ(o.status, 2) << c.file << "\n" << o.err;
    for (const auto& e : c.expect) EXPECT_NE(o.err.find(e), std::string::npos) << "want '" << e << "' in: " << o.err;
    EXPECT_FALSE(fs::exists(out)) << c.file;
    EXPECT_TRUE(files_below(dir_).empty()) << c.file;
  }
}

TEST_F(BadInput, FitSpecErrors) {
  const fs::path out = dir_ / "out";
  struct Case {
    const char* file;
    std::vector<std::string> expect;
  };
  const std::vector<Case> cases = {
      {"inverted_bounds.toml",
       {"inverted_bounds.toml:9", "'parameter[0].bounds'", "inverted or empty bounds [1, 0.001]", "need lo < hi"}},
      {"start_outside_bounds.toml",
       {"start_outside_bounds.toml:10", "'parameter[0].start'", "start 0.8 is outside the bounds [0.001, 0.5]"}},
      {"missing_speed.toml",
       {"missing_speed.toml", "'targets.speeds'", "speed 42 rpm is not in targets file", "speeds there: 20"}},
      {"missing_base_scene.toml",
       {"missing_base_scene.toml:4", "'model.base_scene'", "no_such_scene.toml", "not found"}},
      {"missing_targets_file.toml",
       {"missing_targets_file.toml:5", "'targets.file'", "no_such_targets.toml", "not found"}},
      {"unknown_key.toml", {"unknown_key.toml:10", "'parameter[0].strat'", "unknown key", "start"}},
      {"wrong_type.toml", {"wrong_type.toml:10", "'parameter[0].start'", "must be a finite number"}},
      {"weights_not_table.toml", {"weights_not_table.toml:2", "'weights'", "must be a table"}},
      {"bad_syntax.toml", {"bad_syntax.toml:10", "TOML syntax error"}},
      {"drum_bounds_outside_key_range.toml",
       {"drum_bounds_outside_key_range.toml:8", "'parameter[0].bounds'", "[0.001, 2.0]",
        "allowed range of 'wall.specularity' [0, 1]"}},
      {"drum_not_a_scene_key.toml",
       {"drum_not_a_scene_key.toml:8", "'parameter[0].key'", "'wall.specularty' is not a scene key",
        "did you mean 'wall.specularity'"}},
      {"drum_bad_fidelity_override.toml",
       {"drum_bad_fidelity_override.toml: [fidelity] overrides", "'numerics.cell_size_m'",
        "value -1.0 is outside the allowed range (0, inf)"}},
      {"drum_bad_cold_override.toml",
       {"drum_bad_cold_override.toml: [fidelity] cold_overrides", "'numerics.revolutoins'",
        "did you mean 'numerics.revolutions'"}},
  };
  for (const auto& c : cases)
    expect_rejected("fit \"" + data("fits/") + c.file + "\" --quiet --out \"" + out.string() + "\"",
                    c.expect, out);
}

TEST_F(BadInput, StudySpecErrors) {
  const fs::path out = dir_ / "out";
  struct Case {
    const char* file;
    std::vector<std::string> expect;
  };
  const std::vector<Case> cases = {
      {"zero_samples.toml", {"zero_samples.toml:28", "'method.samples'", "is 0", "allowed range [2, 2^30]"}},
      {"inverted_uniform.toml", {"inverted_uniform.toml:8", "'parameter[0].lo'", "must be < hi"}},
      {"negative_sigma.toml", {"negative_sigma.toml:9", "'parameter[0].sigma'", "is -1", "must be > 0"}},
      {"unknown_key.toml", {"unknown_key.toml:29", "'method.sed'", "did you mean 'method.seed'"}},
      {"wrong_type.toml", {"wrong_type.toml:28", "'method.samples'", "must be an integer"}},
      {"bad_syntax.toml", {"bad_syntax.toml:26", "TOML syntax error"}},
      {"missing_base_scene.toml",
       {"missing_base_scene.toml:4", "'model.base_scene'", "no_such_scene.toml", "not found"}},
      {"drum_support_outside_key_range.toml",
       {"drum_support_outside_key_range.toml:6", "'parameter.lo'", "[0.1, 1.5]",
        "allowed range of 'wall.specularity' [0, 1]"}},
      {"drum_bad_fidelity_override.toml",
       {"drum_bad_fidelity_override.toml: [fidelity] overrides", "'numerics.cell_size_m'",
        "value -1.0 is outside the allowed range (0, inf)"}},
  };
  expect_rejected("ensemble \"" + data("studies/no_such_study.toml") + "\" --quiet --out \"" + out.string() + "\"",
                  {"no_such_study.toml", "cannot read the study file"}, out);
  for (const auto& c : cases)
    expect_rejected("ensemble \"" + data("studies/") + c.file + "\" --quiet --out \"" + out.string() + "\"",
                    c.expect, out);
}

TEST_F(BadInput, PeptHeaderErrors) {
  const fs::path out = dir_ / "out";
  const std::string tracer = "\"" + data("pept/short_tracer.csv") + "\"";
  struct Case {
    const char* file;
    std::vector<std::string> expect;
  };
  const std::vector<Case> cases = {
      {"radius_not_finite.toml", {"radius_not_finite.toml:4", "'drum.radius'", "finite"}},
      {"unknown_key.toml", {"unknown_key.toml:6", "'drum.radus'", "unknown key", "radius"}},
      {"rpm_out_of_range.toml", {"rpm_out_of_range.toml", "'drum.rpm'", "(0, 1000] rpm"}},
  };
  for (const auto& c : cases)
    expect_rejected("targets " + tracer + " --drum \"" + data("pept/") + c.file + "\" --out \"" +
                        (out / "t.toml").string() + "\"",
                    c.expect, out);
  // Too few samples for the velocity window: found after the folders were made; they go again.
  expect_rejected("targets " + tracer + " --drum \"" + data("pept/ok.toml") + "\" --out \"" +
                      (out / "t.toml").string() + "\"",
                  {"no trajectory segment is longer than the velocity window"}, out);
}

TEST_F(BadInput, UnwritableOutputFolderForFitEnsembleAndTargets) {
  const fs::path out = blocker() / "out";
  Outcome o = run("fit \"" + data("fits/ok.toml") + "\" --quiet --out \"" + out.string() + "\"");
  EXPECT_EQ(o.status, 2) << o.err;
  EXPECT_NE(o.err.find("--out: cannot create output folder '" + out.string() + "'"), std::string::npos) << o.err;

  o = run("ensemble \"" + data("studies/ok.toml") + "\" --quiet --out \"" + out.string() + "\"");
  EXPECT_EQ(o.status, 2) << o.err;
  EXPECT_NE(o.err.find("--out: cannot create output folder '" + out.string() + "'"), std::string::npos) << o.err;

  o = run("targets \"" + data("pept/short_tracer.csv") + "\" --drum \"" + data("pept/ok.toml") +
          "\" --out \"" + (out / "t.toml").string() + "\"");
  EXPECT_EQ(o.status, 2) << o.err;
  EXPECT_NE(o.err.find("--out: cannot create output folder '" + out.string() + "'"), std::string::npos) << o.err;

  EXPECT_EQ(files_below(dir_).size(), 1u);  // the blocker only
}

// The writer every output goes through (common/atomic_file.hpp): an error raised while
// writing leaves neither the file nor its temporary, and an existing result stays as it was.
TEST_F(BadInput, AnErrorWhileWritingLeavesNoPartialFile) {
  const fs::path f = dir_ / "result.json";
  EXPECT_THROW(drumcal::write_file_atomically(f.string(),
                                              [](std::ostream& o) {
                                                o << "{\"half\": ";
                                                throw std::runtime_error("failed midway");
                                              }),
               std::runtime_error);
  EXPECT_TRUE(files_below(dir_).empty());

  drumcal::write_text_atomically(f.string(), "{\"complete\": true}\n");
  EXPECT_THROW(drumcal::write_file_atomically(f.string(),
                                              [](std::ostream& o) {
                                                o << "{\"replacement\": ";
                                                throw std::runtime_error("failed midway");
                                              }),
               std::runtime_error);
  std::ifstream in(f);
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), "{\"complete\": true}\n");  // the old result, whole
  EXPECT_EQ(files_below(dir_).size(), 1u);        // and no *.tmp.* beside it

  const fs::path into_file = blocker() / "result.json";
  EXPECT_THROW(drumcal::write_text_atomically(into_file.string(), "x"), std::runtime_error);
  EXPECT_THROW(drumcal::ensure_writable_directory((blocker() / "out").string()), std::runtime_error);
  EXPECT_EQ(files_below(dir_).size(), 2u);  // result.json and the blocker
}
