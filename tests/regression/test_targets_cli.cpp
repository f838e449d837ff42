// `drumcal targets` end to end on its success path: synthetic tracer files of a rigidly rotating
// flat bed (tests/regression/synthetic_tracer.hpp), whose answers are known (angle of repose =
// the bed's surface angle, u_t = |omega| r on the profile line, no active layer), recorded in
// three drum orientations (axis along z, x and -y; "ccw" and "cw"; header or command line), and
// the targets file it writes fed into `drumcal fit`, which verifies its checksums and fits it.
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

#include <toml++/toml.h>

#include "common/sha256.hpp"
#include "support/cli_run.hpp"
#include "support/scratch_test.hpp"
#include "support/targets_details.hpp"
#include "synthetic_tracer.hpp"

namespace fs = std::filesystem;

namespace {

const double kPi = std::acos(-1.0);
const double kOmega20 = 20.0 * 2.0 * kPi / 60.0;

using Outcome = test_support::DirRun;
using test_support::run_in;

using test_support::details_of;

nlohmann::json details_json(const fs::path& toml_path) {
  return nlohmann::json::parse(std::ifstream(details_of(toml_path)));
}

class TargetsCli : public test_support::ScratchTest {
 protected:
  TargetsCli() : ScratchTest("targets_cli") {}

  /// fit.toml: the analytic surrogate fitted to the 20 rpm angle of t/targets.toml (the file
  /// `drumcal targets ... --out t/targets.toml` wrote).
  void write_fit_spec() const {
    std::ofstream(dir_ / "fit.toml") << "[model]\nname = \"drum_surrogate\"\n[targets]\nfile = \"t/targets.toml\"\n"
                                        "speeds = [20]\n[[parameter]]\nkey = \"wall.friction_angle_deg\"\n"
                                        "bounds = [5.0, 60.0]\nstart = 30.0\n";
  }

  /// The known answers of a rigid bed at 30 degrees, read from the JSON `drumcal targets` wrote.
  static void expect_rigid_bed(const nlohmann::json& speed, const std::string& sense) {
    EXPECT_EQ(speed["sense"], sense);
    EXPECT_NEAR(speed["omega_rad_s"].get<double>(), sense == "cw" ? -kOmega20 : kOmega20, 1e-9);
    ASSERT_TRUE(speed["angle_of_repose_deg"].is_number()) << speed["reason"];
    EXPECT_NEAR(speed["angle_of_repose_deg"].get<double>(), 30.0, 1.5);
    EXPECT_GT(speed["angle_sigma_deg"].get<double>(), 0.0);
    EXPECT_LT(speed["angle_sigma_deg"].get<double>(), 3.0);
    EXPECT_FALSE(speed["active_layer_ok"].get<bool>());  // u_t > 0 everywhere in a rigid bed
    int checked = 0;
    for (const auto& p : speed["profile"]) {
      const double x = p["r_over_R"].get<double>();
      if (x < 0.5 || x > 0.85) continue;
      // positive along the wall's motion, whichever the sense: |omega| r
      EXPECT_NEAR(p["u_t"].get<double>(), kOmega20 * x * 0.05, 0.006) << "r/R " << x;
      ++checked;
    }
    EXPECT_GE(checked, 4);
  }
};

}  // namespace

TEST_F(TargetsCli, ThreeDrumOrientationsAndBothSensesGiveTheKnownAnswers) {
  struct Case {
    const char* name;
    Eigen::Vector3d axis, up;
    double omega;           // in the cross-section frame: < 0 is "cw" seen from +axis
    std::string header;     // drum header
    std::string options;    // on the command line
    std::string sense;
  };
  const std::vector<Case> cases = {
      {"z_ccw", {0, 0, 1}, {0, 1, 0}, kOmega20,
       "[drum]\nunits = \"mm\"\nradius = 50.0\nrpm = 20.0\nsense = \"ccw\"\n", "", "ccw"},
      {"x_cw", {1, 0, 0}, {0, 0, 1}, -kOmega20,
       "[drum]\nunits = \"mm\"\nradius = 50.0\nrpm = 20.0\nsense = \"cw\"\naxis = [1, 0, 0]\nup = [0, 0, 1]\n", "", "cw"},
      {"minus_y_cmdline", {0, -1, 0}, {1, 0, 0}, -kOmega20, "[drum]\nunits = \"mm\"\n",
       " --radius 50 --rpm 20 --sense cw --axis 0,-1,0 --up 1,0,0", "cw"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path csv = dir_ / (std::string(c.name) + ".csv"), hdr = dir_ / (std::string(c.name) + ".toml");
    drumcal_test::write_rigid_bed_tracer(csv, c.omega, 60.0, c.axis, c.up);
    std::ofstream(hdr) << c.header;
    const fs::path out = dir_ / c.name / "targets.toml";
    const Outcome o = run_in(dir_, "targets \"" + csv.string() + "\" --drum \"" + hdr.string() + "\"" + c.options +
                                       " --bootstrap 20 --no-plots --out \"" + out.string() + "\"");
    ASSERT_EQ(o.status, 0) << o.out;
    ASSERT_TRUE(fs::exists(out));
    const auto doc = details_json(out);
    ASSERT_EQ(doc["speeds"].size(), 1u);
    expect_rigid_bed(doc["speeds"][0], c.sense);
  }
  // The wrong sense for the same data: the bed is read as its mirror image, so the answers
  // above are not met (the check can fail): the profile runs against the wall.
  const Outcome wrong = run_in(dir_, "targets \"" + (dir_ / "x_cw.csv").string() + "\" --drum \"" +
                                         (dir_ / "x_cw.toml").string() + "\" --sense ccw --bootstrap 20 --no-plots --out \"" +
                                         (dir_ / "wrong/targets.toml").string() + "\"");
  if (wrong.status == 0) {
    const auto doc = details_json(dir_ / "wrong/targets.toml");
    double u_mid = 0;
    for (const auto& p : doc["speeds"][0]["profile"])
      if (std::abs(p["r_over_R"].get<double>() - 0.7) < 0.03) u_mid = p["u_t"].get<double>();
    EXPECT_LT(u_mid, 0.0) << "the wrong sense was not noticed in the profile";
  }
}

TEST_F(TargetsCli, ItsTargetsFileIsFittedWithVerifiedChecksums) {
  const fs::path csv = dir_ / "tracer.csv", hdr = dir_ / "drum.toml";
  drumcal_test::write_rigid_bed_tracer(csv, kOmega20, 60.0, {0, 0, 1}, {0, 1, 0});
  std::ofstream(hdr) << "[drum]\nunits = \"mm\"\nradius = 50.0\nrpm = 20.0\n";
  ASSERT_EQ(run_in(dir_, "targets tracer.csv --drum drum.toml --bootstrap 20 --no-plots --out t/targets.toml").status, 0);
  // The fit reads the targets file like any other (inverse/targets.hpp) on the analytic surrogate.
  write_fit_spec();
  const Outcome f = run_in(dir_, "fit fit.toml --out fitout");
  ASSERT_EQ(f.status, 0) << f.out;
  // The tracer file and the details document.
  EXPECT_NE(f.out.find("(2 file checksum(s) verified)"), std::string::npos) << f.out;
  const auto fit = nlohmann::json::parse(std::ifstream(dir_ / "fitout/fit.json"));
  const auto targets = details_json(dir_ / "t/targets.toml");
  const double target = targets["speeds"][0]["angle_of_repose_deg"].get<double>();
  EXPECT_TRUE(std::isfinite(fit["misfit"].get<double>()));
  EXPECT_LT(fit["misfit"].get<double>(), fit["initial_misfit"].get<double>());
  // A changed tracer file no longer matches the checksum in the targets file: a warning.
  std::ofstream(csv, std::ios::app) << "60.5,1,1,10\n";
  const Outcome g = run_in(dir_, "fit fit.toml --out fitout2");
  EXPECT_NE(g.out.find("sha256"), std::string::npos) << g.out;
  (void)target;
}

// One commit point per run: the targets file names a content-addressed details file that was
// complete before the targets file was renamed into place. An append writes a new details
// file and removes the earlier one; a details file left by a run killed before its commit is
// never named and goes at the next run; a details file that does not match its checksum is
// reported by the fit's reader.
TEST_F(TargetsCli, AppendCommitsANewDetailsFileAndRemovesTheOldOne) {
  const double omega40 = 40.0 * 2.0 * kPi / 60.0;
  drumcal_test::write_rigid_bed_tracer(dir_ / "t20.csv", kOmega20, 60.0, {0, 0, 1}, {0, 1, 0});
  drumcal_test::write_rigid_bed_tracer(dir_ / "t40.csv", omega40, 60.0, {0, 0, 1}, {0, 1, 0});
  std::ofstream(dir_ / "d20.toml") << "[drum]\nunits = \"mm\"\nradius = 50.0\nrpm = 20.0\n";
  std::ofstream(dir_ / "d40.toml") << "[drum]\nunits = \"mm\"\nradius = 50.0\nrpm = 40.0\n";
  const fs::path toml = dir_ / "t/targets.toml";
  const Outcome o = run_in(dir_, "targets t20.csv --drum d20.toml --bootstrap 20 --no-plots --out t/targets.toml");
  ASSERT_EQ(o.status, 0) << o.out;
  const fs::path first = details_of(toml);
  ASSERT_TRUE(fs::exists(first));
  EXPECT_EQ(first.filename().string().rfind("targets.details-", 0), 0u) << first;
  const toml::table t1 = toml::parse_file(toml.string());
  EXPECT_EQ(t1["provenance"]["details_sha256"].value<std::string>().value_or(""), drumcal::sha256_file(first.string()));

  // A run that ends between its two writes, as a kill there would: the previous targets file
  // is unchanged and names the previous details file; the new details file is named by nothing.
  const auto slurp_file = [](const fs::path& p) { std::stringstream ss; ss << std::ifstream(p).rdbuf(); return ss.str(); };
  const std::string toml_before = slurp_file(toml);
  ::setenv("DRUMCAL_TARGETS_EXIT_BEFORE_COMMIT", "1", 1);
  const Outcome k = run_in(dir_, "targets t40.csv --drum d40.toml --bootstrap 20 --no-plots --append --out t/targets.toml");
  ::unsetenv("DRUMCAL_TARGETS_EXIT_BEFORE_COMMIT");
  EXPECT_EQ(k.status, 137) << k.out;
  EXPECT_EQ(slurp_file(toml), toml_before);
  EXPECT_EQ(details_of(toml), first);
  EXPECT_TRUE(fs::exists(first));
  int unnamed = 0;
  for (const auto& e : fs::directory_iterator(dir_ / "t"))
    if (e.path() != first && e.path().filename().string().rfind("targets.details-", 0) == 0) ++unnamed;
  EXPECT_EQ(unnamed, 1);
  // One more such file, by name only.
  const fs::path orphan = dir_ / "t/targets.details-0123456789ab.json";
  std::ofstream(orphan) << "{\"generator\": \"drumcal targets\", \"speeds\": []}";
  // A file of the user's that only looks similar stays.
  std::ofstream(dir_ / "t/targets.details-notes.json") << "{}";

  const Outcome a = run_in(dir_, "targets t40.csv --drum d40.toml --bootstrap 20 --no-plots --append --out t/targets.toml");
  ASSERT_EQ(a.status, 0) << a.out;
  const fs::path second = details_of(toml);
  EXPECT_NE(second, first);
  EXPECT_TRUE(fs::exists(second));
  EXPECT_FALSE(fs::exists(first)) << "the earlier details file was kept";
  EXPECT_FALSE(fs::exists(orphan)) << "the uncommitted details file was kept";
  EXPECT_TRUE(fs::exists(dir_ / "t/targets.details-notes.json"));
  EXPECT_NE(a.out.find("earlier details file(s) of"), std::string::npos) << a.out;
  for (const auto& e : fs::directory_iterator(dir_ / "t")) {
    const std::string name = e.path().filename().string();
    if (name.rfind("targets.details-", 0) == 0 && name != "targets.details-notes.json") {
      EXPECT_EQ(e.path(), second) << "a details file the targets file does not name: " << name;
    }
  }
  const auto doc = details_json(toml);
  ASSERT_EQ(doc["speeds"].size(), 2u);
  EXPECT_DOUBLE_EQ(doc["speeds"][0]["rpm"].get<double>(), 20.0);
  EXPECT_DOUBLE_EQ(doc["speeds"][1]["rpm"].get<double>(), 40.0);
  const toml::table t2 = toml::parse_file(toml.string());
  EXPECT_EQ(t2["speed"].as_array()->size(), 2u);

  // The fit's reader verifies the pair; a changed details file is reported.
  write_fit_spec();
  const Outcome f = run_in(dir_, "fit fit.toml --out fitout");
  ASSERT_EQ(f.status, 0) << f.out;
  EXPECT_NE(f.out.find("(3 file checksum(s) verified)"), std::string::npos) << f.out;
  std::ofstream(second, std::ios::app) << " ";
  const Outcome g = run_in(dir_, "fit fit.toml --out fitout2");
  EXPECT_NE(g.out.find(second.filename().string()), std::string::npos) << g.out;
  EXPECT_NE(g.out.find("sha256"), std::string::npos) << g.out;

  // An append whose details file is gone is refused before any work.
  fs::remove(second);
  const Outcome m = run_in(dir_, "targets t40.csv --drum d40.toml --bootstrap 20 --no-plots --append --out t/targets.toml");
  EXPECT_EQ(m.status, 2) << m.out;
  EXPECT_NE(m.out.find(second.filename().string()), std::string::npos) << m.out;
  EXPECT_NE(m.out.find("is missing"), std::string::npos) << m.out;
}
