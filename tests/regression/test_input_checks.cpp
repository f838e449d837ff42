// Input checks of every command (docs/reliability.md lists the probes): each case runs the
// built binary on one bad input and checks the exit status, the message (the "drumcal: error: "
// prefix, the option or key and the allowed range) and that nothing was computed or written.
// Every case is refused while reading the input, so each takes well under a second; the
// targets cases that need data write a small synthetic tracer file first (rigid rotation of a
// flat bed, as tests/unit/test_pept.cpp).
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "pept/lagrangian_eulerian.hpp"
#include "pept/pept_targets.hpp"
#include "scene/schema.hpp"
#include "support/cli_run.hpp"
#include "support/scratch_test.hpp"
#include "support/targets_details.hpp"
#include "synthetic_tracer.hpp"

namespace fs = std::filesystem;

using drumcal_test::write_rigid_bed_tracer;

namespace {

const std::string kRoot = DRUMCAL_SOURCE_ROOT;
std::string data(const std::string& f) { return kRoot + "/tests/data/" + f; }
using test_support::details_of;

std::string q(const fs::path& p) { return "\"" + p.string() + "\""; }

using Outcome = test_support::ErrRun;

class InputChecks : public test_support::ScratchTest {
 protected:
  InputChecks() : ScratchTest("input_checks") {}

  Outcome run(const std::string& args) const { return test_support::run_in_stderr(dir_, args); }

  /// Files below the scratch folder other than the ones the test wrote itself.
  std::vector<std::string> new_files(const std::vector<fs::path>& own) const {
    std::vector<std::string> out;
    for (const auto& e : fs::recursive_directory_iterator(dir_)) {
      if (e.is_directory()) continue;
      bool mine = false;
      for (const auto& f : own) mine = mine || fs::equivalent(e.path(), f);
      if (!mine) out.push_back(e.path().string());
    }
    return out;
  }

  /// Exit 2 with the prefix and every `expect` piece, and no file written by the command (the
  /// files there before it ran are its inputs).
  void expect_rejected(const std::string& args, const std::vector<std::string>& expect) const {
    std::vector<fs::path> own;
    for (const auto& e : fs::recursive_directory_iterator(dir_))
      if (!e.is_directory()) own.push_back(e.path());
    const Outcome o = run(args);
    EXPECT_EQ(o.status, 2) << args << "\n" << o.err;
    EXPECT_EQ(o.err.rfind("drumcal: error: ", 0), 0u) << args << "\n" << o.err;
    for (const auto& e : expect) EXPECT_NE(o.err.find(e), std::string::npos) << "want '" << e << "' in: " << o.err;
    const auto extra = new_files(own);
    EXPECT_TRUE(extra.empty()) << args << " left " << extra.front();
  }

  fs::path write(const std::string& name, const std::string& text) const {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p;
  }

};

const std::string kCase06 = kRoot + "/experiments/study/case06.toml";

}  // namespace

// CLI11's own errors (unknown option, missing argument, a value of the wrong type) used to exit
// 104-114 without the prefix; --help and --version still exit 0.
TEST_F(InputChecks, CommandLineParseErrorsExitTwoWithThePrefix) {
  expect_rejected("", {"subcommand"});
  expect_rejected("nosuchcommand", {"subcommand"});
  expect_rejected("check", {"scene is required"});
  expect_rejected("check \"" + kCase06 + "\" --bogus", {"--bogus"});
  expect_rejected("targets x.csv --out t.toml --window-s abc", {"--window-s", "abc"});
  expect_rejected("ensemble \"" + data("studies/ok.toml") + "\" --samples 1", {"--samples"});
  // nan passed CLI11's PositiveNumber: --max-wall-time nan ran without a budget.
  expect_rejected("fit \"" + data("fits/ok.toml") + "\" --max-wall-time nan --out o", {"--max-wall-time", "(0, inf)"});
  expect_rejected("fidelity \"" + kCase06 + "\" --jobs 0 --out o", {"--jobs", "0 is outside the allowed range (0, inf)"});
  expect_rejected("targets x.csv --out t.toml --seed -1", {"--seed", "[0, inf)"});
  EXPECT_EQ(run("--help").status, 0);
  EXPECT_EQ(run("--version").status, 0);
  EXPECT_EQ(run("targets --help").status, 0);
}

// A folder given where a file is expected says so ("not found" before).
TEST_F(InputChecks, AFolderWhereAFileIsExpectedSaysSo) {
  const fs::path d = dir_ / "a_folder";
  fs::create_directories(d);
  expect_rejected("check " + q(d), {"a_folder", "is a folder, not a file"});
  expect_rejected("fit " + q(d) + " --out " + q(dir_ / "o"), {"a_folder", "is a folder, not a file"});
  expect_rejected("ensemble " + q(d) + " --out " + q(dir_ / "o"), {"a_folder", "is a folder, not a file"});
  expect_rejected("targets " + q(d) + " --drum \"" + data("pept/ok.toml") + "\" --out " + q(dir_ / "o/t.toml"),
                  {"a_folder", "tracer file is a folder, not a file"});
  expect_rejected("targets \"" + data("pept/short_tracer.csv") + "\" --drum " + q(d) + " --out " + q(dir_ / "o/t.toml"),
                  {"a_folder", "drum header: is a folder, not a file"});
  const fs::path base = write("child.toml", "base = \"a_folder\"\n");
  expect_rejected("check " + q(base), {"key 'base'", "is a folder, not a file"});
  const fs::path fit = write("fit.toml", "[model]\nname = \"drum_surrogate\"\n[targets]\nfile = \"a_folder\"\n"
                                         "speeds = [20]\n[[parameter]]\nkey = \"wall.specularity\"\n"
                                         "bounds = [0.001, 1.0]\nstart = 0.1\n");
  expect_rejected("fit " + q(fit) + " --out " + q(dir_ / "o"), {"'targets.file'", "is a folder, not a file"});
}

// "did you mean" only for a near key; an unrelated word gets the list command alone (every
// unknown key used to get "did you mean 'wall.gas'?").
TEST_F(InputChecks, UnknownKeysGetASuggestionOnlyWhenItIsNear) {
  EXPECT_EQ(drumcal::key_hint("wall.specularty"), "did you mean 'wall.specularity'? 'drumcal keys' lists all");
  EXPECT_EQ(drumcal::key_hint("drum.rpm"), "did you mean 'operation.rpm'? 'drumcal keys' lists all");
  EXPECT_EQ(drumcal::key_hint("specularity"), "did you mean 'wall.specularity'? 'drumcal keys' lists all");
  for (const char* unrelated : {"foo", "zzz.qqq", "colour", "banana.split_here"})
    EXPECT_EQ(drumcal::key_hint(unrelated), "'drumcal keys' lists all") << unrelated;
  const Outcome o = run("check \"" + kCase06 + "\" --set banana.split_here=1");
  EXPECT_EQ(o.status, 2);
  EXPECT_NE(o.err.find("'banana.split_here'"), std::string::npos) << o.err;
  EXPECT_EQ(o.err.find("did you mean"), std::string::npos) << o.err;
  const fs::path scene = write("s.toml", "base = \"" + kCase06 + "\"\n[wall]\nbanana = 1\nspecularty = 0.2\n");
  const Outcome o2 = run("check " + q(scene));
  EXPECT_EQ(o2.status, 2);
  EXPECT_EQ(o2.err.find("did you mean"), std::string::npos) << o2.err;  // wall.banana: nothing near
}

// drumcal targets: every option is checked against its range before the folders are made.
TEST_F(InputChecks, TargetsOptionRangesAreCheckedBeforeWork) {
  const std::string tr = "\"" + data("pept/short_tracer.csv") + "\" --drum \"" + data("pept/ok.toml") +
                         "\" --out " + q(dir_ / "o/t.toml");
  // --window-s used to overflow an int: 3e6 crashed (SIGSEGV), 1e8 became 5 samples.
  expect_rejected("targets " + tr + " --window-s 3e6", {"--window-s", "(0, 1] s"});
  expect_rejected("targets " + tr + " --window-s 1e8", {"--window-s", "(0, 1] s"});
  expect_rejected("targets " + tr + " --window-s 0", {"--window-s", "(0, 1] s"});
  expect_rejected("targets " + tr + " --block-s -1", {"--block-s", "-1", "0 (one revolution) or a finite time > 0 s"});
  expect_rejected("targets " + tr + " --radius 0", {"--radius", "(0, inf)"});
  expect_rejected("targets " + tr + " --rpm 0", {"--rpm", "(0, 1000] rpm"});
  expect_rejected("targets " + tr + " --alpha-bulk 0", {"--alpha-bulk", "(0, 1)"});
  expect_rejected("targets " + tr + " --bootstrap 0", {"--bootstrap", "[20, 100000]"});
  expect_rejected("targets " + tr + " --bootstrap 2000000000", {"--bootstrap", "[20, 100000]", "GB"});
  expect_rejected("targets " + tr + " --wall-margin -1", {"--wall-margin", "(0, R)"});
  expect_rejected("targets " + tr + " --centre 1,2,nan", {"'drum.centre'", "three finite numbers"});
  // A missing reference profile was found only after the computation, when drawing it.
  expect_rejected("targets " + tr + " --reference-profile nosuch.csv", {"nosuch.csv", "--reference-profile", "not found"});
  // --out a folder: refused before the computation, not after it.
  fs::create_directories(dir_ / "outdir");
  expect_rejected("targets \"" + data("pept/short_tracer.csv") + "\" --drum \"" + data("pept/ok.toml") +
                      "\" --out " + q(dir_ / "outdir"),
                  {"--out", "is a folder"});
  expect_rejected("targets \"" + data("pept/short_tracer.csv") + "\" --drum \"" + data("pept/ok.toml") +
                      "\" --out " + q(dir_ / "o") + "/",
                  {"--out", "is a folder"});
}

// Unsorted or repeated time stamps are an error naming the line (they were sorted and dropped
// without a word); --sort-times does it explicitly and says how many rows it moved or dropped.
TEST_F(InputChecks, TracerTimeStampsMustIncreaseUnlessSortTimesIsGiven) {
  const fs::path hdr = write("drum.toml", "[drum]\nunits = \"mm\"\nradius = 50.0\nrpm = 20.0\n");
  const fs::path good = dir_ / "good.csv";
  write_rigid_bed_tracer(good, 2.0 * std::acos(-1.0) / 3.0, 30.0, {0, 0, 1}, {0, 1, 0});
  std::vector<std::string> rows;
  {
    std::ifstream in(good);
    for (std::string l; std::getline(in, l);) rows.push_back(l);
  }
  std::vector<std::string> swapped = rows, repeated = rows;
  std::swap(swapped[100], swapped[101]);         // lines 101 and 102 of the file
  repeated.insert(repeated.begin() + 201, repeated[200]);  // line 202 repeats line 201
  auto save = [&](const std::string& name, const std::vector<std::string>& v) {
    std::ofstream o(dir_ / name);
    for (const auto& l : v) o << l << "\n";
    return dir_ / name;
  };
  const fs::path unsorted = save("unsorted.csv", swapped), dup = save("dup.csv", repeated);
  expect_rejected("targets " + q(unsorted) + " --drum " + q(hdr) + " --no-plots --bootstrap 20 --out " + q(dir_ / "o/t.toml"),
                  {"unsorted.csv:102", "key 't_s'", "is before the", "of line 101", "--sort-times"});
  expect_rejected("targets " + q(dup) + " --drum " + q(hdr) + " --no-plots --bootstrap 20 --out " + q(dir_ / "o/t.toml"),
                  {"dup.csv:202", "is the same as", "--sort-times"});
  const Outcome o = run("targets " + q(dup) + " --drum " + q(hdr) + " --no-plots --bootstrap 20 --sort-times --out " +
                        q(dir_ / "o/t.toml"));
  EXPECT_EQ(o.status, 0) << o.err;
  EXPECT_NE(o.err.find("--sort-times moved 0 row(s) into time order and dropped 1 repeated time stamp(s)"),
            std::string::npos) << o.err;
  const auto j = nlohmann::json::parse(std::ifstream(details_of(dir_ / "o/t.toml")));
  EXPECT_EQ(j["speeds"][0]["files"][0]["rows_repeated_time_dropped"], 1);
}

// --append: refused when the details file that holds the speeds of the TOML is missing (it dropped
// them); a failed speed is not recorded (the next append wrote angle_of_repose_deg = nan).
TEST_F(InputChecks, TargetsAppendKeepsTheSpeedsAndNeverRecordsAFailedOne) {
  const double w20 = 2.0 * std::acos(-1.0) / 3.0;
  const fs::path h20 = write("d20.toml", "[drum]\nunits = \"mm\"\nradius = 50.0\nrpm = 20.0\n");
  const fs::path h40 = write("d40.toml", "[drum]\nunits = \"mm\"\nradius = 50.0\nrpm = 40.0\n");
  const fs::path h60 = write("d60.toml", "[drum]\nunits = \"mm\"\nradius = 50.0\nrpm = 60.0\n");
  const fs::path tr = dir_ / "tr.csv", tiny = dir_ / "tiny.csv";
  write_rigid_bed_tracer(tr, w20, 30.0, {0, 0, 1}, {0, 1, 0});
  {
    // Two short arcs near the centre: the trajectories never outline a bed surface.
    std::ofstream o(tiny);
    o << "t_s,x_mm,y_mm,z_mm\n";
    for (int i = 0; i < 4000; ++i) o << 1e-3 * i << "," << 2.0 * std::cos(1e-3 * i) << "," << 2.0 * std::sin(1e-3 * i) << ",0\n";
  }
  const fs::path out = dir_ / "o/t.toml";
  const std::string opts = " --no-plots --bootstrap 20 --out " + q(out);
  ASSERT_EQ(run("targets " + q(tr) + " --drum " + q(h20) + opts).status, 0);
  ASSERT_EQ(run("targets " + q(tr) + " --drum " + q(h40) + opts + " --append").status, 0);
  const fs::path js = details_of(out);
  const auto doc = nlohmann::json::parse(std::ifstream(js));
  ASSERT_EQ(doc["speeds"].size(), 2u);
  // A failed append: exit non-zero, the TOML and the JSON unchanged, a failure record beside.
  const auto before_toml = [&] { std::stringstream s; s << std::ifstream(out).rdbuf(); return s.str(); }();
  const Outcome f = run("targets " + q(tiny) + " --drum " + q(h60) + opts + " --append");
  EXPECT_NE(f.status, 0) << f.err;
  EXPECT_NE(f.err.find("no angle of repose"), std::string::npos) << f.err;
  EXPECT_EQ(details_of(out), js);
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(js))["speeds"].size(), 2u);
  EXPECT_TRUE(fs::exists(dir_ / "o/t_60rpm.failed.json"));
  // The next append: still the two speeds plus the new one, no nan anywhere.
  ASSERT_EQ(run("targets " + q(tr) + " --drum " + q(h60) + opts + " --append").status, 0);
  std::stringstream now;
  now << std::ifstream(out).rdbuf();
  EXPECT_EQ(now.str().find("= nan"), std::string::npos) << now.str();
  EXPECT_NE(now.str().find("rpm = 20"), std::string::npos);
  EXPECT_NE(now.str().find("rpm = 40"), std::string::npos);
  EXPECT_NE(now.str().find("rpm = 60"), std::string::npos);
  EXPECT_NE(before_toml, now.str());
  // The details gone: an append would drop 20, 40 and 60 rpm; refused before any work.
  fs::remove(details_of(out));
  const Outcome m = run("targets " + q(tr) + " --drum " + q(h20) + opts + " --append");
  EXPECT_EQ(m.status, 2) << m.err;
  EXPECT_NE(m.err.find("--append"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find("is missing"), std::string::npos) << m.err;
  std::stringstream after;
  after << std::ifstream(out).rdbuf();
  EXPECT_EQ(after.str(), now.str());
}

// A document of an earlier version may hold a speed without an angle: it is left out of the
// targets file with a comment, never written as nan; merging such a speed is refused.
TEST(InputChecksUnit, TargetsTomlNeverWritesNan) {
  const std::string doc = R"({"label": "x", "date": "d", "speeds": [
    {"rpm": 20, "reason": "no surface", "angle_of_repose_deg": null, "angle_sigma_deg": 0,
     "active_layer_m": null, "profile": [], "files": [],
     "settings": {"samples": 1, "median_dt_s": 0.001, "velocity_method": "v", "window_samples": 5,
       "cell_size_m": 0.005, "cells": 1, "alpha_bulk": 0.6, "iso_level": 0.3, "fit_fraction": 0.8,
       "profile_angle_deg": 30, "wall_margin_m": 0.003, "use_fraction": 1, "bootstrap_replicates": 0,
       "bootstrap_blocks": 1, "block_s": 3, "seed": 1}}]})";
  const std::string toml = drumcal::pept::targets_toml(doc);
  EXPECT_EQ(toml.find("= nan"), std::string::npos) << toml;
  EXPECT_EQ(toml.find("[[speed]]"), std::string::npos) << toml;
  EXPECT_NE(toml.find("20 rpm left out: no angle of repose (no surface)"), std::string::npos) << toml;
  EXPECT_THROW(drumcal::pept::merge_speed_document("", R"({"rpm": 20, "angle_of_repose_deg": null})", "x", "d"),
               std::invalid_argument);
}

// The window's half-width in samples was converted to int unchecked: 3e6 s at 1 ms wrapped to a
// negative width (SIGSEGV), 1e8 s to the 5-sample minimum.
TEST(InputChecksUnit, VelocityWindowWidthDoesNotOverflow) {
  EXPECT_EQ(drumcal::pept::window_half_width(0.021, 1e-3), 10);
  EXPECT_EQ(drumcal::pept::window_half_width(3e6, 1e-3), 1 << 29);
  EXPECT_EQ(drumcal::pept::window_half_width(1e8, 1e-3), 1 << 29);
  EXPECT_EQ(drumcal::pept::window_half_width(1e300, 1e-3), 1 << 29);
  EXPECT_EQ(drumcal::pept::window_half_width(1.0, 1e-300), 1 << 29);
  // a segment shorter than such a window is dropped, not read past its end
  drumcal::pept::TrackSegment seg;
  for (int i = 0; i < 100; ++i) {
    seg.t.push_back(1e-3 * i);
    seg.xy.emplace_back(0.0, 0.0);
  }
  EXPECT_TRUE(drumcal::pept::estimate_kinematics({seg}, drumcal::pept::window_half_width(1e8, 1e-3)).empty());
}

// Studies: speeds outside operation.rpm's range, operation.rpm as a parameter, overrides the
// cases would replace and more members than memory holds, all refused before a member runs.
TEST_F(InputChecks, StudyInputsThatCannotRunAreRefused) {
  const std::string drum_head = "[model]\nname = \"drum\"\nbase_scene = \"" + kCase06 + "\"\n";
  const std::string param = "[[parameter]]\nkey = \"wall.specularity\"\ndistribution = \"uniform\"\nlo = 0.1\nhi = 0.5\n";
  const std::string method = "[method]\nname = \"propagation\"\nsamples = 2\nseed = 1\n";
  const fs::path s500 = write("s500.toml", drum_head + param + "[outputs]\nspeeds_rpm = [500]\n" + method);
  expect_rejected("ensemble " + q(s500) + " --quiet --out " + q(dir_ / "o"),
                  {"s500.toml:10", "'outputs.speeds_rpm[0]'", "500.0 rpm", "'operation.rpm' [-200, 200] rpm"});
  const fs::path rpmp = write("rpmp.toml", drum_head +
                                               "[[parameter]]\nkey = \"operation.rpm\"\ndistribution = \"uniform\"\n"
                                               "lo = 10\nhi = 30\nrpm = 20\n[outputs]\nspeeds_rpm = [20]\n" + method);
  expect_rejected("ensemble " + q(rpmp) + " --quiet --out " + q(dir_ / "o"),
                  {"rpmp.toml:4", "'operation.rpm' is the speed of each case", "outputs.speeds_rpm"});
  const fs::path ovr = write("ovr.toml", drum_head + "overrides = [\"operation.rpm=42\"]\n" + param +
                                             "[outputs]\nspeeds_rpm = [20]\n" + method);
  expect_rejected("ensemble " + q(ovr) + " --quiet --out " + q(dir_ / "o"),
                  {"'model.overrides'", "'operation.rpm' would be ignored"});
  const fs::path ovp = write("ovp.toml", drum_head + param + "[fidelity]\noverrides = [\"wall.specularity=0.3\"]\n"
                                             "[outputs]\nspeeds_rpm = [20]\n" + method);
  expect_rejected("ensemble " + q(ovp) + " --quiet --out " + q(dir_ / "o"),
                  {"'fidelity.overrides'", "'wall.specularity' would be ignored", "uncertain parameter"});
  // 1e8 Sobol rows of the 3-input Ishigami function: 5e8 members (std::bad_alloc before).
  std::string big;
  {
    std::stringstream ss;
    ss << std::ifstream(data("studies/ok.toml")).rdbuf();
    big = ss.str();
    big.replace(big.find("name = \"propagation\""), 20, "name = \"sobol\"");
    big.replace(big.find("samples = 4"), 11, "samples = 100000000");
  }
  // A lognormal whose draws overflow (exp(800) = inf) aborted the ensemble (exit 134).
  std::string logn;
  {
    std::stringstream ss;
    ss << std::ifstream(data("studies/ok.toml")).rdbuf();
    logn = ss.str();
    const std::string u = "distribution = \"uniform\"\nlo = -3.14159\nhi = 3.14159";
    logn.replace(logn.find(u), u.size(), "distribution = \"lognormal\"\nmu_log = 800.0\nsigma_log = 1.0");
  }
  const fs::path ln = write("ln.toml", logn);
  expect_rejected("ensemble " + q(ln) + " --quiet --out " + q(dir_ / "o"),
                  {"ln.toml:5", "'parameter[0].distribution'", "lognormal", "finite"});
  const fs::path sob = write("sob.toml", big);
  expect_rejected("ensemble " + q(sob) + " --quiet --out " + q(dir_ / "o"),
                  {"sob.toml:28", "'method.samples'", "500000000 members", "GB", "at most 10000000 members"});
  expect_rejected("ensemble \"" + data("studies/ok.toml") + "\" --samples 100000000 --quiet --out " + q(dir_ / "o"),
                  {"'method.samples'", "100000000 members", "GB"});
}

// A study in which every member fails exited 0; it exits 3 and says so (and still writes its
// study.json and members.csv). One member failing of several is no error.
TEST_F(InputChecks, AStudyWhoseEveryMemberFailsExitsNonZero) {
  std::string text;
  {
    std::stringstream ss;
    ss << std::ifstream(data("studies/ok.toml")).rdbuf();
    text = ss.str();
  }
  const fs::path all = write("all.toml", text + "\n[[model.fail_region]]\nkey = \"x1\"\nlo = -4.0\nhi = 4.0\n");
  // TOML: [[model.fail_region]] after [method] is still the model's array of tables.
  const Outcome o = run("ensemble " + q(all) + " --quiet --out " + q(dir_ / "o"));
  EXPECT_EQ(o.status, 3) << o.err;
  EXPECT_NE(o.err.find("drumcal: error: every member of the study failed (4 of 4)"), std::string::npos) << o.err;
  EXPECT_TRUE(fs::exists(dir_ / "o/study.json"));
  const fs::path some = write("some.toml", text + "\n[[model.fail_region]]\nkey = \"x1\"\nlo = 0.0\nhi = 4.0\n");
  const Outcome s = run("ensemble " + q(some) + " --quiet --out " + q(dir_ / "o2"));
  const auto j = nlohmann::json::parse(std::ifstream(dir_ / "o2/study.json"));
  ASSERT_GT(j["members"]["failed"].get<long>(), 0);
  ASSERT_LT(j["members"]["failed"].get<long>(), 4);
  EXPECT_EQ(s.status, 0) << s.err;
}

// Fits: operation.rpm as a fitted parameter, speeds outside its range and overrides the cases
// would replace (or that would replace the fitted value) are refused before anything runs.
TEST_F(InputChecks, FitInputsThatWouldBeIgnoredAreRefused) {
  const fs::path tg = write("tg.toml", "[provenance]\nsource = \"by hand\"\nhow = \"by hand\"\n[[speed]]\nrpm = 20.0\nangle_of_repose_deg = 30.0\nangle_sigma_deg = 0.5\n"
                                       "[[speed]]\nrpm = 500.0\nangle_of_repose_deg = 30.0\nangle_sigma_deg = 0.5\n");
  auto spec = [&](const std::string& name, const std::string& model_extra, const std::string& key,
                  const std::string& speeds, const std::string& tail) {
    return write(name, "[model]\nname = \"drum\"\nbase_scene = \"" + kCase06 + "\"\n" + model_extra +
                           "[targets]\nfile = \"tg.toml\"\nspeeds = " + speeds + "\n[[parameter]]\nkey = \"" + key +
                           "\"\nbounds = [10.0, 30.0]\nstart = 20.0\n" + tail);
  };
  const fs::path f1 = spec("f1.toml", "", "operation.rpm", "[20]", "");
  expect_rejected("fit " + q(f1) + " --quiet --out " + q(dir_ / "o"),
                  {"f1.toml:7", "'parameter[0].key'", "'operation.rpm' is the speed of each case"});
  const fs::path f2 = spec("f2.toml", "overrides = [\"operation.rpm=42\"]\n", "wall.friction_angle_deg", "[20]", "");
  expect_rejected("fit " + q(f2) + " --quiet --out " + q(dir_ / "o"),
                  {"'model.overrides (or --set)'", "'operation.rpm=42' would be ignored"});
  const fs::path f3 = spec("f3.toml", "", "wall.friction_angle_deg", "[20]", "");
  expect_rejected("fit " + q(f3) + " --set wall.friction_angle_deg=25 --quiet --out " + q(dir_ / "o"),
                  {"'wall.friction_angle_deg=25' conflicts with the fit", "the fitted value replaces this override"});
  const fs::path f4 = spec("f4.toml", "", "wall.friction_angle_deg", "[20]",
                           "[fidelity]\ncold_overrides = [\"wall.friction_angle_deg=25\"]\n");
  expect_rejected("fit " + q(f4) + " --quiet --out " + q(dir_ / "o"),
                  {"'fidelity.cold_overrides'", "would replace the fitted value on every cold start"});
  const fs::path f5 = spec("f5.toml", "", "wall.friction_angle_deg", "[20, 500]", "");
  expect_rejected("fit " + q(f5) + " --quiet --out " + q(dir_ / "o"),
                  {"'targets.speeds'", "500.0 rpm", "'operation.rpm' [-200, 200] rpm"});
}

// A targets file whose only speed has no angle (nan, "no angle target") and no profile gives no
// residual: the message said only "weights"; it names what the targets hold.
TEST_F(InputChecks, ATargetsFileWithNothingToFitSaysWhatItHolds) {
  write("tg.toml", "[provenance]\nsource = \"by hand\"\nhow = \"by hand\"\n[[speed]]\nrpm = 20.0\n"
                   "angle_of_repose_deg = nan\nangle_sigma_deg = 0.5\n");
  const fs::path f = write("f.toml", "[model]\nname = \"drum_surrogate\"\n[targets]\nfile = \"tg.toml\"\nspeeds = [20]\n"
                                     "[[parameter]]\nkey = \"wall.specularity\"\nbounds = [0.001, 1.0]\nstart = 0.1\n");
  expect_rejected("fit " + q(f) + " --quiet --out " + q(dir_ / "o"),
                  {"no residuals", "holds 20 rpm: angle nan (none), 0 profile points"});
}

// A transient run shorter than one time step (or whose averaging window holds none) reported
// status ok with the initial state as its result.
TEST_F(InputChecks, ARunShorterThanOneTimeStepIsAnInputError) {
  expect_rejected("check \"" + kCase06 + "\" --set numerics.revolutions=1e-300",
                  {"'numerics.revolutions'", "shorter than one time step", "at least one step"});
  expect_rejected("run \"" + kCase06 + "\" --quiet --set numerics.revolutions=1e-300 --out " + q(dir_ / "o"),
                  {"'numerics.revolutions'", "shorter than one time step"});
  expect_rejected("check \"" + kCase06 + "\" --set numerics.end_time_s=1e-5",
                  {"'numerics.end_time_s'", "shorter than one time step"});
  expect_rejected("check \"" + kCase06 + "\" --set numerics.average_revolutions=1e-9",
                  {"'numerics.average_revolutions'", "holds no time step"});
}
