// Targets files and fit specifications: bundled files load, bad input gives InputError naming
// the file, key and allowed range.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include <unistd.h>

#include "fit_spec.hpp"
#include "common/input_error.hpp"
#include "targets.hpp"

namespace fs = std::filesystem;
using namespace drumcal;
using namespace drumcal::inverse;

namespace {

const std::string kRoot = DRUMCAL_SOURCE_ROOT;

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("WRONG EXCEPTION TYPE: ") + e.what();
  }
  return "NO ERROR";
}

const char* kTargetsHead = R"(
[provenance]
source = "test"
how = "by hand"
)";

const char* kSpecOk = R"(
title = "t"
[model]
name = "drum_surrogate"
[targets]
file = "targets.toml"
speeds = [20, 42]
[[parameter]]
key = "wall.specularity"
bounds = [0.001, 1.0]
scale = "log"
start = 0.1
shared = true
[[parameter]]
key = "models.friction.k_lo"
bounds = [0.05, 2.0]
start = [0.3, 0.4]
per_speed = true
[optimizer]
name = "LN_BOBYQA"
fd_step = 0.02
)";

}  // namespace

TEST(InverseInputs, BundledDemTargetsLoadWithTheStatedUncertaintyPolicy) {
  const Targets t = load_targets(kRoot + "/experiments/targets/dem-drum.toml");
  ASSERT_EQ(t.speeds.size(), 3u);
  EXPECT_NE(t.provenance.label.find("not PEPT"), std::string::npos);
  const SpeedTarget& s20 = t.at(20, "test");
  EXPECT_DOUBLE_EQ(s20.angle_deg, 29.348);
  EXPECT_DOUBLE_EQ(s20.angle_sigma_deg, 0.5);
  ASSERT_EQ(s20.profile.size(), 16u);
  // First point of profile_20rpm.csv: u_t = -0.26119, stderr 0.00123 -> sigma = 0.05*|u_t|.
  EXPECT_DOUBLE_EQ(s20.profile.front().r_over_R, 0.210526);
  EXPECT_DOUBLE_EQ(s20.profile.front().u_t, -0.26119);
  EXPECT_NEAR(s20.profile.front().sigma, 0.05 * 0.26119, 1e-15);
  // Point 7 (u_t = 0.01063): the 0.01 m/s floor wins.
  EXPECT_DOUBLE_EQ(s20.profile[6].sigma, 0.01);
  EXPECT_DOUBLE_EQ(*t.at(65, "test").active_layer_m, 0.0163);
  EXPECT_EQ(t.checksums_verified, 7);  // the copied CSV/JSON files match their recorded sha256
  EXPECT_TRUE(t.warnings.empty()) << t.warnings.front();
  const std::string e = error_of([&] { t.at(30, "fit.toml: key 'targets.speeds'"); });
  EXPECT_NE(e.find("speed 30 rpm is not in targets file"), std::string::npos) << e;
  EXPECT_NE(e.find("fit.toml"), std::string::npos) << e;
  EXPECT_NE(e.find("20, 42, 65"), std::string::npos) << e;
}

TEST(InverseInputs, TargetsValidationNamesFileKeyAndRange) {
  auto parse = [](const std::string& speed) {
    return error_of([&] { parse_targets(std::string(kTargetsHead) + speed, "t.toml", "."); });
  };
  std::string e = parse("[[speed]]\nrpm = 20\nangle_of_repose_deg = 30\nangle_sigma_deg = -0.5\n");
  EXPECT_NE(e.find("t.toml:"), std::string::npos) << e;
  EXPECT_NE(e.find("angle_sigma_deg"), std::string::npos) << e;
  EXPECT_NE(e.find("must be > 0"), std::string::npos) << e;

  e = parse("[[speed]]\nrpm = 20\nangle_of_repose_deg = 30\nangle_sigma_deg = 0.5\n"
            "profile = [[0.2, -0.1, 0.01], [0.5, 0.05, -0.01]]\n");
  EXPECT_NE(e.find("sigma = -0.01"), std::string::npos) << e;
  EXPECT_NE(e.find("speed[0].profile"), std::string::npos) << e;
  EXPECT_NE(e.find("point 2"), std::string::npos) << e;

  e = parse("[[speed]]\nrpm = 20\nangle_of_repose_deg = 30\nangle_sigma_deg = 0.5\n"
            "profile = [[0.5, -0.1, 0.01], [0.4, 0.05, 0.01]]\n");
  EXPECT_NE(e.find("strictly increasing"), std::string::npos) << e;

  e = parse("[[speed]]\nrpm = 20\nangle_of_repose_deg = 30\nangle_sigma_deg = 0.5\n"
            "profile = [[0.5, -0.1, 0.01], [1.2, 0.05, 0.01]]\n");
  EXPECT_NE(e.find("outside [0, 1]"), std::string::npos) << e;

  e = parse("[[speed]]\nrpm = 20\nangle_of_repose_deg = 30\nangle_sigma_deg = 0.5\n"
            "active_layer_m = 0.01\nactive_layer_sigma_m = 0\n");
  EXPECT_NE(e.find("active_layer_sigma_m"), std::string::npos) << e;

  e = parse("[[speed]]\nrpm = 20\nangle_of_repose_deg = 30\nangle_sigma_deg = 0.5\nangel = 3\n");
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  EXPECT_NE(e.find("t.toml:9:"), std::string::npos) << e;  // the line of the typo

  e = parse("[[speed]]\nrpm = 20\nangle_of_repose_deg = 30\nangle_sigma_deg = 0.5\n"
            "profile_csv = \"does_not_exist.csv\"\n");
  EXPECT_NE(e.find("cannot open profile CSV"), std::string::npos) << e;

  // nan: no angle target at this speed (allowed); a number out of range is not.
  EXPECT_EQ(parse("[[speed]]\nrpm = 20\nangle_of_repose_deg = nan\nangle_sigma_deg = 0.5\n"), "NO ERROR");
  e = parse("[[speed]]\nrpm = 20\nangle_of_repose_deg = 95\nangle_sigma_deg = 0.5\n");
  EXPECT_NE(e.find("(-90, 90)"), std::string::npos) << e;

  // A valid inline profile passes.
  EXPECT_EQ(parse("[[speed]]\nrpm = 20\nangle_of_repose_deg = 30\nangle_sigma_deg = 0.5\n"
                  "profile = [[0.2, -0.1, 0.01], [0.5, 0.05, 0.01]]\n"),
            "NO ERROR");

  // The details document and its checksum go together.
  auto with_provenance = [](const std::string& extra) {
    return error_of([&] {
      parse_targets("[provenance]\nsource = \"test\"\nhow = \"by hand\"\n" + extra +
                        "[[speed]]\nrpm = 20\nangle_of_repose_deg = 30\nangle_sigma_deg = 0.5\n",
                    "t.toml", ".");
    });
  };
  e = with_provenance("details = \"t.details-0123456789ab.json\"\n");
  EXPECT_NE(e.find("t.toml:"), std::string::npos) << e;
  EXPECT_NE(e.find("provenance.details_sha256"), std::string::npos) << e;
  EXPECT_NE(e.find("both or neither"), std::string::npos) << e;
  EXPECT_EQ(with_provenance("details = \"d.json\"\ndetails_sha256 = \"ab\"\n"), "NO ERROR");
}

TEST(InverseInputs, ProfileCsvWithOwnSigmaPolicy) {
  const fs::path dir = fs::temp_directory_path() / ("drumcal_inv_csv_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "p.csv") << "r_over_R,u_t_m_s,u_t_stderr_m_s\n0.3,-0.2,0.05\n0.6,0.1,0.001\n";
  std::ofstream(dir / "t.toml") << kTargetsHead
                                << "[uncertainty]\nprofile_sigma_abs_m_s = 0.02\nprofile_sigma_rel = 0.1\n"
                                   "[[speed]]\nrpm = 10\nangle_of_repose_deg = 30\nangle_sigma_deg = 1\n"
                                   "profile_csv = \"p.csv\"\n";
  const Targets t = load_targets((dir / "t.toml").string());
  ASSERT_EQ(t.speeds[0].profile.size(), 2u);
  EXPECT_DOUBLE_EQ(t.speeds[0].profile[0].sigma, 0.05);  // stderr column largest
  EXPECT_DOUBLE_EQ(t.speeds[0].profile[1].sigma, 0.02);  // absolute floor
  // A recorded checksum that does not match is a warning, not an error.
  std::ofstream(dir / "t2.toml") << "[provenance]\nsource = \"s\"\nhow = \"h\"\n"
                                    "files = [ { file = \"p.csv\", sha256 = \"00ff\" } ]\n"
                                    "[[speed]]\nrpm = 10\nangle_of_repose_deg = 30\nangle_sigma_deg = 1\n";
  const Targets t2 = load_targets((dir / "t2.toml").string());
  ASSERT_EQ(t2.warnings.size(), 1u);
  EXPECT_NE(t2.warnings[0].find("p.csv' has sha256"), std::string::npos) << t2.warnings[0];
  EXPECT_EQ(t2.checksums_verified, 0);
  fs::remove_all(dir);
}

TEST(InverseInputs, FitSpecParsesAndValidates) {
  const FitSpec s = parse_fit_spec(kSpecOk, "f.toml", "/x");
  EXPECT_EQ(s.optimizer.name, "bobyqa");
  EXPECT_EQ(s.targets_file, "/x/targets.toml");
  ASSERT_EQ(s.parameters.size(), 2u);
  EXPECT_TRUE(s.parameters[1].per_speed);
  EXPECT_EQ(s.parameters[0].scale, Scale::kLog);
  EXPECT_DOUBLE_EQ(s.optimizer.fd_step, 0.02);

  auto bad = [](const std::string& from, const std::string& to) {
    std::string t = kSpecOk;
    const auto p = t.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    t.replace(p, from.size(), to);
    return error_of([&] { parse_fit_spec(t, "f.toml", "."); });
  };
  std::string e = bad("bounds = [0.001, 1.0]", "bounds = [1.0, 0.001]");
  EXPECT_NE(e.find("f.toml:"), std::string::npos) << e;
  EXPECT_NE(e.find("parameter[0].bounds"), std::string::npos) << e;
  EXPECT_NE(e.find("inverted"), std::string::npos) << e;

  e = bad("start = 0.1", "start = 2.5");
  EXPECT_NE(e.find("outside the bounds [0.001, 1]"), std::string::npos) << e;

  e = bad("name = \"LN_BOBYQA\"", "name = \"simulated_annealing\"");
  EXPECT_NE(e.find("optimizer.name"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown optimizer"), std::string::npos) << e;
  EXPECT_NE(e.find("ceres_lm"), std::string::npos) << e;  // lists the valid names

  e = bad("start = [0.3, 0.4]", "start = [0.3]");
  EXPECT_NE(e.find("1 values for 2 speeds"), std::string::npos) << e;

  e = bad("bounds = [0.001, 1.0]", "bounds = [-1.0, 1.0]");
  EXPECT_NE(e.find("log scale needs bounds > 0"), std::string::npos) << e;

  e = bad("fd_step = 0.02", "fd_step = 0");
  EXPECT_NE(e.find("optimizer.fd_step"), std::string::npos) << e;

  e = bad("name = \"drum_surrogate\"", "name = \"drum\"");
  EXPECT_NE(e.find("model.base_scene"), std::string::npos) << e;

  // a bool key takes only true or false (toml++ value<bool>() would read 0 / 1 as booleans)
  e = bad("fd_step = 0.02", "fd_step = 0.02\nbounds_line_search = 1");
  EXPECT_NE(e.find("optimizer.bounds_line_search"), std::string::npos) << e;
  EXPECT_NE(e.find("true or false"), std::string::npos) << e;

  // optimizer.derivatives: central (default) or exact; initial_trust_region_radius > 0.
  EXPECT_EQ(s.optimizer.derivatives, "central");
  EXPECT_DOUBLE_EQ(s.optimizer.initial_trust_region_radius, 1e4);
  e = bad("fd_step = 0.02", "fd_step = 0.02\nderivatives = \"analytic\"");
  EXPECT_NE(e.find("optimizer.derivatives"), std::string::npos) << e;
  EXPECT_NE(e.find("(allowed: central, exact)"), std::string::npos) << e;
  e = bad("fd_step = 0.02", "fd_step = 0.02\ninitial_trust_region_radius = 0");
  EXPECT_NE(e.find("optimizer.initial_trust_region_radius"), std::string::npos) << e;
  EXPECT_NE(e.find("is outside (0, "), std::string::npos) << e;
  {
    std::string u = kSpecOk;
    u.replace(u.find("fd_step = 0.02"), 14, "fd_step = 0.02\nderivatives = \"exact\"\ninitial_trust_region_radius = 0.5");
    const FitSpec x = parse_fit_spec(u, "f.toml", ".");
    EXPECT_EQ(x.optimizer.derivatives, "exact");
    EXPECT_DOUBLE_EQ(x.optimizer.initial_trust_region_radius, 0.5);
  }

  EXPECT_DOUBLE_EQ(s.optimizer.max_wall_time_s, 0.0);  // no wall-time budget unless asked
  std::string t = kSpecOk;
  t.replace(t.find("fd_step = 0.02"), 14, "fd_step = 0.02\nmax_wall_time_s = 3600");
  EXPECT_DOUBLE_EQ(parse_fit_spec(t, "f.toml", ".").optimizer.max_wall_time_s, 3600.0);
  e = bad("fd_step = 0.02", "fd_step = 0.02\nmax_wall_time_s = -5");
  EXPECT_NE(e.find("optimizer.max_wall_time_s"), std::string::npos) << e;
  EXPECT_NE(e.find("is outside (0, "), std::string::npos) << e;

  // Integer keys: a float that is a whole number is read (1e3); a fraction or a number beyond
  // any integer type is an error, not a silent truncation (a fuzzer found max_evaluations =
  // 2.06e47, undefined behaviour in the float-to-integer cast).
  t = kSpecOk;
  t.replace(t.find("fd_step = 0.02"), 14, "fd_step = 0.02\nmax_evaluations = 1e3");
  EXPECT_EQ(parse_fit_spec(t, "f.toml", ".").optimizer.max_evaluations, 1000);
  for (const char* v : {"2.5", "2.05555e47", "-1e300", "nan", "inf"}) {
    e = bad("fd_step = 0.02", std::string("fd_step = 0.02\nmax_evaluations = ") + v);
    EXPECT_NE(e.find("optimizer.max_evaluations"), std::string::npos) << v << ": " << e;
    EXPECT_NE(e.find("must be an integer in [1, 100000000]"), std::string::npos) << v << ": " << e;
  }
}

TEST(InverseInputs, BundledStudyFitSpecsParse) {
  for (const char* c : {"case05", "case06", "case07", "surrogate_case06"}) {
    const std::string path = kRoot + "/experiments/fits/" + c + ".toml";
    FitSpec s;
    ASSERT_NO_THROW(s = load_fit_spec(path)) << path;
    EXPECT_EQ(s.speeds.size(), 3u);
    const Targets t = load_targets(s.targets_file);
    for (double rpm : s.speeds) EXPECT_NO_THROW(t.at(rpm, path));
  }
  const FitSpec c05 = load_fit_spec(kRoot + "/experiments/fits/case05.toml");
  EXPECT_EQ(c05.model, "drum");
  EXPECT_NE(c05.base_scene.find("experiments/study/case05.toml"), std::string::npos);
  // The drum fits' fidelity: a fixed 1.5 revolutions warm, 4 revolutions from a cold start.
  for (const char* c : {"case05", "case06", "case07"}) {
    const FitSpec s = load_fit_spec(kRoot + "/experiments/fits/" + c + ".toml");
    ASSERT_EQ(s.fidelity.cold_overrides.size(), 1u) << c;
    EXPECT_EQ(s.fidelity.cold_overrides[0].first, "numerics.revolutions") << c;
  }
}
