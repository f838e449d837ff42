/// Scene files: the study's scenes, base chains, --set, the speed-dependent table, overrides
/// from threads, the schema's coverage of the Scene, and malformed scenes with their messages.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <ostream>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "forward/fitted_scene.hpp"
#include "inverse/analytic_models.hpp"
#include "inverse/fit.hpp"
#include "inverse/fit_spec.hpp"
#include "inverse/targets.hpp"
#include "scene/scene_io.hpp"

namespace drumcal {
namespace {

const std::string kRoot = DRUMCAL_SOURCE_ROOT;
std::string study(const std::string& f) { return kRoot + "/experiments/study/" + f; }
std::string bad(const std::string& f) { return kRoot + "/tests/data/scenes/" + f; }
constexpr double kDeg = kPi / 180.0;

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "<no InputError>";
}

TEST(Scene, StudyBaseLoadsWithTable1Values) {
  const Scene s = load_scene(study("base.toml"));
  EXPECT_EQ(s.drum.diameter_m, 0.1);
  EXPECT_EQ(s.drum.fill_fraction, 0.35);
  EXPECT_EQ(s.particles.diameter_m, 0.003);
  EXPECT_EQ(s.particles.density_kgm3, 2500.0);
  EXPECT_EQ(s.particles.restitution, 0.9);
  EXPECT_EQ(s.particles.alpha_init, 0.6);
  EXPECT_EQ(s.particles.alpha_max, 0.63);
  EXPECT_EQ(s.models.friction.alpha_min, 0.5);
  EXPECT_EQ(s.models.friction.model, "proposed");
  EXPECT_EQ(s.models.friction.k_lo, 0.35);
  EXPECT_EQ(s.models.friction.k_hi, 0.2);
  EXPECT_EQ(s.models.friction.alpha_split, 0.6);
  EXPECT_EQ(s.wall.solids, "johnson_jackson");
  EXPECT_EQ(s.numerics.cell_size_m, 0.005);
  EXPECT_EQ(s.numerics.dt_s, 1e-3);
  EXPECT_EQ(s.numerics.revolutions, 6.0);
  EXPECT_EQ(s.operation.rpm, 20.0);
  EXPECT_NEAR(s.operation.omega(), 20.0 * 2 * kPi / 60, 1e-15);
  EXPECT_FALSE(s.title.empty());
  EXPECT_FALSE(s.reference.empty());
  EXPECT_TRUE(s.speed_dependent.empty());
  EXPECT_EQ(s.key_origin.at("drum.diameter_m"), study("base.toml") + ":10");
}

// Table 2 of the study, per case and speed: model, collisional/frictional parts, phi, delta, k_lo.
struct CaseRow {
  std::string file;
  std::string model;
  bool collisional, frictional;
  double phi[3];
  double delta_deg[3];  // < 0: the frictional part is off (value unchecked)
  double k_lo[3];
};

TEST(Scene, StudyCasesFollowTable2AtEverySpeed) {
  const double rpm[3] = {20, 42, 65};
  const std::vector<CaseRow> rows = {
      {"case01.toml", "schaeffer", true, false, {0.15, 0.15, 0.15}, {-1, -1, -1}, {0.35, 0.35, 0.35}},
      {"case02.toml", "schaeffer", true, false, {0.9, 0.9, 0.9}, {-1, -1, -1}, {0.35, 0.35, 0.35}},
      {"case03.toml", "johnson_jackson", true, false, {0.15, 0.15, 0.15}, {-1, -1, -1}, {0.35, 0.35, 0.35}},
      {"case04.toml", "johnson_jackson", true, false, {0.9, 0.9, 0.9}, {-1, -1, -1}, {0.35, 0.35, 0.35}},
      {"case05.toml", "proposed", true, false, {0.35, 0.25, 0.15}, {-1, -1, -1}, {0.35, 0.40, 0.50}},
      {"case06.toml", "proposed", true, true, {0.015, 0.015, 0.015}, {30, 30, 30}, {0.35, 0.40, 0.50}},
      {"case07.toml", "proposed", false, true, {-1, -1, -1}, {35, 40, 45}, {0.35, 0.40, 0.50}},
      {"case08.toml", "proposed", false, true, {-1, -1, -1}, {30, 30, 30}, {0.35, 0.40, 0.50}},
      {"case09.toml", "proposed", true, false, {0.015, 0.015, 0.015}, {-1, -1, -1}, {0.35, 0.40, 0.50}},
  };
  for (const auto& r : rows) {
    for (int i = 0; i < 3; ++i) {
      SCOPED_TRACE(r.file + " at " + std::to_string(rpm[i]) + " rpm");
      const Scene s = load_scene(study(r.file), {"operation.rpm=" + format_double(rpm[i])});
      EXPECT_EQ(s.operation.rpm, rpm[i]);
      EXPECT_EQ(s.models.friction.model, r.model);
      EXPECT_EQ(s.wall.solids, "johnson_jackson");
      EXPECT_EQ(s.wall.collisional, r.collisional);
      EXPECT_EQ(s.wall.frictional, r.frictional);
      if (r.phi[i] >= 0) {
        EXPECT_DOUBLE_EQ(s.wall.specularity, r.phi[i]);
      }
      if (r.delta_deg[i] >= 0) {
        EXPECT_NEAR(s.wall.friction_angle_rad, r.delta_deg[i] * kDeg, 1e-15);
      }
      if (r.model == "proposed") {
        EXPECT_DOUBLE_EQ(s.models.friction.k_lo, r.k_lo[i]);
      }
      EXPECT_EQ(s.models.friction.k_hi, 0.2);
      EXPECT_EQ(s.drum.fill_fraction, 0.35);  // inherited from base.toml
    }
  }
}

TEST(Scene, BaseChainAndDeepMerge) {
  // tests/data/scenes/base_ok_child.toml -> case06.toml -> base.toml
  const Scene s = load_scene(bad("base_ok_child.toml"));
  EXPECT_EQ(s.title, "test child");                  // child wins
  EXPECT_EQ(s.models.friction.k_hi, 0.25);           // child wins, key by key
  EXPECT_EQ(s.models.friction.model, "proposed");    // same table, from base.toml
  EXPECT_EQ(s.models.friction.alpha_split, 0.6);     // same table, from base.toml
  EXPECT_EQ(s.wall.specularity, 0.015);              // from case06.toml
  EXPECT_EQ(s.models.friction.k_lo, 0.35);           // case06's speed table at 20 rpm
  EXPECT_EQ(s.reference, "Reference study, Table 2 case 06 and Fig. 7");  // from case06
  EXPECT_EQ(s.particles.density_kgm3, 2500.0);       // from base.toml
  EXPECT_NE(s.key_origin.at("particles.density_kgm3").find("base.toml:"), std::string::npos);
  EXPECT_NE(s.key_origin.at("models.friction.k_hi").find("base_ok_child.toml:6"), std::string::npos);
}

TEST(Scene, SetOverridesWithTheSameChecks) {
  const Scene s = load_scene(study("base.toml"),
                             {"models.friction.k_lo=0.4", "numerics.mode=steady",
                              "wall.friction_angle_deg = 45", "wall.frictional=false",
                              "title=\"quoted string\"", "numerics.max_steady_iterations=50"});
  EXPECT_EQ(s.models.friction.k_lo, 0.4);
  EXPECT_EQ(s.numerics.mode, "steady");
  EXPECT_NEAR(s.wall.friction_angle_rad, kPi / 4, 1e-15);
  EXPECT_FALSE(s.wall.frictional);
  EXPECT_EQ(s.title, "quoted string");
  EXPECT_EQ(s.numerics.max_steady_iterations, 50);
  EXPECT_EQ(load_scene(study("base.toml"), {"numerics.mode=\"steady\""}).numerics.mode, "steady");
}

// A fuzzer found a 2.6 kB dotted key whose hint (edit distances to every scene key, twice)
// took over 10 s under the sanitisers: a key over 256 characters gets no suggestion.
TEST(Scene, AVeryLongUnknownKeyGetsNoSuggestion) {
  std::string key = "numerics";
  while (key.size() < 3000) key += ".regularisation_theta_max";
  EXPECT_EQ(drumcal::key_hint(key), "'drumcal keys' lists all");
  EXPECT_EQ(drumcal::nearest_key(key), "");
  // A short typo still gets one.
  EXPECT_NE(drumcal::key_hint("wall.specularty").find("did you mean 'wall.specularity'"), std::string::npos);
}

TEST(Scene, BadSetIsAnErrorNamingTheKey) {
  const std::string b = study("base.toml");
  std::string m = error_of([&] { load_scene(b, {"friction.k_lo=0.3"}); });
  EXPECT_NE(m.find("did you mean 'models.friction.k_lo'"), std::string::npos) << m;
  m = error_of([&] { load_scene(b, {"models.friction.k_lo=abc"}); });
  EXPECT_NE(m.find("cannot read 'abc'"), std::string::npos) << m;
  EXPECT_NE(m.find("models.friction.k_lo"), std::string::npos) << m;
  m = error_of([&] { load_scene(b, {"wall.specularity=2"}); });
  EXPECT_NE(m.find("--set wall.specularity=2"), std::string::npos) << m;
  EXPECT_NE(m.find("[0, 1]"), std::string::npos) << m;
  m = error_of([&] { load_scene(b, {"numerics.mode=stedy"}); });
  EXPECT_NE(m.find("(allowed: steady, transient)"), std::string::npos) << m;
  m = error_of([&] { load_scene(b, {"models.friction.k_lo"}); });
  EXPECT_NE(m.find("KEY=VALUE"), std::string::npos) << m;
  m = error_of([&] { load_scene(b, {"numerics.max_steady_iterations=2.5"}); });
  EXPECT_NE(m.find("expected an integer"), std::string::npos) << m;
  m = error_of([&] { load_scene(b, {"particles.alpha_init=0.7"}); });  // cross-field after --set
  EXPECT_NE(m.find("particles.alpha_init"), std::string::npos) << m;
  EXPECT_NE(m.find("alpha_max"), std::string::npos) << m;
}

TEST(Scene, MuIParametersAreCheckedAcrossFields) {
  const std::string b = study("base.toml");
  const Scene s = load_scene(b, {"models.friction.model=mu_i", "models.friction.mu_s=0.4",
                                 "models.friction.mu_2=0.7", "models.friction.I_0=0.3"});
  EXPECT_EQ(s.models.friction.model, "mu_i");
  EXPECT_EQ(s.models.friction.mu_s, 0.4);
  EXPECT_EQ(s.models.friction.mu_2, 0.7);
  EXPECT_EQ(s.models.friction.I_0, 0.3);
  // mu_2 <= mu_s is no mu(I) curve.
  std::string m = error_of([&] { load_scene(b, {"models.friction.model=mu_i", "models.friction.mu_2=0.3"}); });
  EXPECT_NE(m.find("models.friction.mu_2"), std::string::npos) << m;
  EXPECT_NE(m.find("must be > models.friction.mu_s"), std::string::npos) << m;
  // mu_2 - mu_s = 0.01 leaves Jop's curve ill posed everywhere: no Barker-Gray junction.
  m = error_of([&] { load_scene(b, {"models.friction.model=mu_i", "models.friction.mu_2=0.39"}); });
  EXPECT_NE(m.find("no well-posed range"), std::string::npos) << m;
  // ... which is allowed without the regularisation.
  EXPECT_NO_THROW(load_scene(b, {"models.friction.model=mu_i", "models.friction.mu_2=0.39",
                                 "numerics.regularisation.mu_i_barker_gray=false"}));
  m = error_of([&] { load_scene(b, {"numerics.regularisation.mu_i_barker_gray_alpha=2"}); });
  EXPECT_NE(m.find("(0, 2)"), std::string::npos) << m;
}

TEST(Scene, SpeedDependentTableFollowsRpm) {
  const Scene s42 = load_scene(study("case05.toml"), {"operation.rpm=42"});
  EXPECT_EQ(s42.wall.specularity, 0.25);
  EXPECT_EQ(s42.models.friction.k_lo, 0.40);
  // An explicit --set of the same key wins over the table, in either order.
  for (const auto& sets : std::vector<std::vector<std::string>>{
           {"wall.specularity=0.5", "operation.rpm=65"}, {"operation.rpm=65", "wall.specularity=0.5"}}) {
    const Scene s = load_scene(study("case05.toml"), sets);
    EXPECT_EQ(s.wall.specularity, 0.5);
    EXPECT_EQ(s.models.friction.k_lo, 0.50);
  }
  // apply_override of the speed re-applies the table (the forward model changes rpm per case).
  Scene s = load_scene(study("case05.toml"));
  EXPECT_EQ(s.wall.specularity, 0.35);
  apply_override(s, "operation.rpm", "65", "case");
  EXPECT_EQ(s.wall.specularity, 0.15);
  EXPECT_EQ(s.models.friction.k_lo, 0.50);
  apply_parameter(s, "operation.rpm", 42.0, "case");
  EXPECT_EQ(s.wall.specularity, 0.25);
  // A parameter set explicitly is pinned: later speed changes leave it alone.
  apply_parameter(s, "models.friction.k_lo", 0.45, "fit parameter");
  apply_parameter(s, "operation.rpm", 20.0, "case");
  EXPECT_EQ(s.models.friction.k_lo, 0.45);
  EXPECT_EQ(s.wall.specularity, 0.35);
  validate_scene(s, "test");
  // A speed the table does not list is an error naming the listed speeds.
  const std::string m = error_of([&] { apply_parameter(s, "operation.rpm", 30.0, "case"); });
  EXPECT_NE(m.find("listed: 20.0, 42.0, 65.0"), std::string::npos) << m;
  EXPECT_NE(m.find("case05.toml:17"), std::string::npos) << m;  // the table's line
  // The delta of case 07 is in degrees in the table and in radians in the Scene.
  EXPECT_NEAR(load_scene(study("case07.toml"), {"operation.rpm=65"}).wall.friction_angle_rad,
              45 * kDeg, 1e-15);
}

TEST(Scene, SpeedDependentTableInterpolatesLinearlyOnlyWhenAsked) {
  const std::string table = std::string("base = \"") + study("base.toml") +
                            "\"\n[operation]\nrpm = 31.0\n[speed_dependent]\nrpm = [42.0, 20.0, 65.0]\n"
                            "\"wall.specularity\" = [0.25, 0.35, 0.15]\n"
                            "\"wall.friction_angle_deg\" = [40.0, 35.0, 45.0]\n";
  // Linear in rpm between the two nearest listed speeds (the list need not be sorted):
  // at 31 rpm, 11/22 of the way from 20 to 42 rpm.
  const Scene s = parse_scene_string(table + "interpolate = \"linear\"\n", "lin.toml");
  EXPECT_NEAR(s.wall.specularity, 0.35 + 0.5 * (0.25 - 0.35), 1e-15);
  EXPECT_NEAR(s.wall.friction_angle_rad, 37.5 * kDeg, 1e-14);
  // A listed speed gets its listed value; 53.5 rpm lies half-way between 42 and 65.
  Scene t = s;
  apply_parameter(t, "operation.rpm", 65.0, "case");
  EXPECT_EQ(t.wall.specularity, 0.15);
  apply_parameter(t, "operation.rpm", 53.5, "case");
  EXPECT_NEAR(t.wall.specularity, 0.20, 1e-15);
  // Outside [20, 65] is an error that says so, never an extrapolation.
  std::string m = error_of([&] { apply_parameter(t, "operation.rpm", 80.0, "case"); });
  EXPECT_NE(m.find("80.0 rpm is outside"), std::string::npos) << m;
  EXPECT_NE(m.find("never extrapolates"), std::string::npos) << m;
  EXPECT_NE(m.find("[20.0, 65.0] rpm"), std::string::npos) << m;
  m = error_of([&] { apply_parameter(t, "operation.rpm", 19.9, "case"); });
  EXPECT_NE(m.find("19.9 rpm is outside"), std::string::npos) << m;
  // Without the option (or with "exact") the exact-match rule stays, and the message says how
  // to ask for interpolation.
  for (const std::string& extra : {std::string(), std::string("interpolate = \"exact\"\n")}) {
    m = error_of([&] { parse_scene_string(table + extra, "exact.toml"); });
    EXPECT_NE(m.find("31.0 rpm is not one of the speeds"), std::string::npos) << m;
    EXPECT_NE(m.find("interpolate = \"linear\""), std::string::npos) << m;
  }
  // Bad values and a table without speeds.
  m = error_of([&] { parse_scene_string(table + "interpolate = \"cubic\"\n", "bad.toml"); });
  EXPECT_NE(m.find("bad.toml:8"), std::string::npos) << m;
  EXPECT_NE(m.find("speed_dependent.interpolate"), std::string::npos) << m;
  EXPECT_NE(m.find("allowed: linear, exact"), std::string::npos) << m;
  m = error_of([&] { parse_scene_string("[speed_dependent]\ninterpolate = \"linear\"\n", "norpm.toml"); });
  EXPECT_NE(m.find("needs rpm = [...]"), std::string::npos) << m;
  // The resolved scene keeps the option, and reads back to the same values.
  const std::string text = scene_to_toml(s);
  EXPECT_NE(text.find("interpolate = \"linear\""), std::string::npos) << text;
  Scene back = parse_scene_string(text, "back.toml");
  EXPECT_TRUE(back.speed_dependent.linear);
  apply_parameter(back, "operation.rpm", 53.5, "case");
  EXPECT_NEAR(back.wall.specularity, 0.20, 1e-15);
  // The pure function behind it.
  EXPECT_FALSE(speed_table_value({20, 42}, {1, 2}, 30, false).has_value());
  EXPECT_NEAR(*speed_table_value({20, 42}, {1, 2}, 31, true), 1.5, 1e-15);
  EXPECT_FALSE(speed_table_value({20, 42}, {1, 2}, 42.5, true).has_value());
}

TEST(Scene, StringsWithControlCharactersPrintAsTomlThatReadsBack) {
  // Found by the scene fuzzer (2026-12-22): a title holding a carriage return ("\r" in the file)
  // printed raw, and TOML rejects a raw control character in a basic string. Every control
  // character but tab is now escaped (\r, \b, \f, \uXXXX), so the printed scene reads back.
  const Scene s = parse_scene_string(
      "title = \"a\\rb\\u0001c\\u007fd\\be\\ff\\tg\\\"h\\\\i\\nj \u00e9\"\n", "ctl.toml");
  EXPECT_EQ(s.title, std::string("a\rb\x01") + "c\x7f" + "d\be\ff\tg\"h\\i\nj \u00e9");
  const std::string text = scene_to_toml(s);
  EXPECT_NE(text.find("title = \"a\\rb\\u0001c\\u007Fd\\be\\ff\\tg\\\"h\\\\i\\nj \u00e9\""), std::string::npos) << text;
  const Scene back = parse_scene_string(text, "back.toml");
  EXPECT_EQ(back.title, s.title);
}

/// A fit of the drum_surrogate analytic model (its parameters are scene keys) with k_lo per speed
/// and phi, delta shared; its fitted.toml on the study's case 06 scene must carry exactly the
/// fitted values: shared ones as keys, k_lo as a [speed_dependent] entry at the fit's speeds.
TEST(Scene, FittedSceneCarriesTheFittedValues) {
  const std::string spec_text = R"(
[model]
name = "drum_surrogate"
[targets]
file = "../targets/dem-drum.toml"
speeds = [20, 42, 65]
[[parameter]]
key = "models.friction.k_lo"
bounds = [0.05, 2.0]
scale = "log"
start = 0.3
per_speed = true
[[parameter]]
key = "wall.specularity"
bounds = [0.001, 1.0]
scale = "log"
start = 0.05
[[parameter]]
key = "wall.friction_angle_deg"
bounds = [10.0, 60.0]
start = 25.0
[optimizer]
max_evaluations = 80
[fidelity]
overrides = ["numerics.cell_size_m=0.01"]
cold_overrides = ["numerics.revolutions=4"]
)";
  const auto spec = inverse::parse_fit_spec(spec_text, "surrogate.toml", kRoot + "/experiments/fits");
  const auto targets = inverse::load_targets(spec.targets_file);
  const auto model = inverse::make_analytic_model("drum_surrogate");
  inverse::FitRunOptions ro;
  ro.progress = false;
  const auto r = inverse::run_fit(spec, targets, *model, ro);
  ASSERT_TRUE(r.best) << r.message;
  ASSERT_EQ(r.parameters.size(), 5u);
  std::vector<FittedValue> values;
  for (size_t i = 0; i < r.parameters.size(); ++i)
    values.push_back({r.parameters[i].key, r.parameters[i].rpm, r.x[i]});
  const std::string text =
      fitted_scene_toml(study("case06.toml"), {{"wall.frictional", "true"}}, spec.fidelity,
                        spec.speeds, values, "fitted: test", "a fitted scene");
  const std::string dir = ::testing::TempDir() + "/fitted_scene_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/fitted.toml";
  std::ofstream(path) << text;
  for (size_t i = 0; i < spec.speeds.size(); ++i) {
    const double rpm = spec.speeds[i];
    const Scene s = load_scene(path, {"operation.rpm=" + format_double(rpm)});
    EXPECT_EQ(s.title, "fitted: test");
    EXPECT_EQ(s.numerics.cell_size_m, 0.01);   // the fidelity the values were fitted at
    EXPECT_EQ(s.numerics.revolutions, 4.0);    // cold-start overrides: a run starts cold
    for (size_t k = 0; k < r.parameters.size(); ++k) {
      const auto& p = r.parameters[k];
      if (p.rpm && *p.rpm != rpm) continue;
      if (p.key == "models.friction.k_lo") {
        EXPECT_DOUBLE_EQ(s.models.friction.k_lo, r.x[k]) << rpm;
      }
      if (p.key == "wall.specularity") {
        EXPECT_DOUBLE_EQ(s.wall.specularity, r.x[k]);
      }
      if (p.key == "wall.friction_angle_deg") {
        EXPECT_NEAR(s.wall.friction_angle_rad, r.x[k] * kDeg, 1e-12);
      }
    }
  }
  // The fitted per-speed k_lo replaced case 06's own table (0.35 / 0.40 / 0.50), and the table
  // keeps the exact-match rule of the base scene.
  const Scene s = load_scene(path);
  ASSERT_EQ(s.speed_dependent.values.size(), 1u);
  EXPECT_EQ(s.speed_dependent.values[0].key, "models.friction.k_lo");
  EXPECT_FALSE(s.speed_dependent.linear);
  EXPECT_NE(error_of([&] { load_scene(path, {"operation.rpm=30"}); }).find("not one of the speeds"),
            std::string::npos);
  // A shared-only fit writes no table, and case 06's k_lo table is carried over at the speeds.
  const std::string shared = fitted_scene_toml(study("case06.toml"), {}, {}, {20, 65},
                                               {{"wall.specularity", std::nullopt, 0.123}}, "t", "d");
  const Scene s65 = parse_scene_string(shared, dir + "/shared.toml");
  EXPECT_EQ(s65.wall.specularity, 0.123);
  ASSERT_EQ(s65.speed_dependent.values.size(), 1u);
  EXPECT_EQ(s65.speed_dependent.values[0].values, (std::vector<double>{0.35, 0.50}));
  std::filesystem::remove_all(dir);
}

TEST(Scene, ApplyParameterChecksTypeAndRange) {
  Scene s = load_scene(study("case06.toml"));
  EXPECT_NE(error_of([&] { apply_parameter(s, "wall.specularity", 1.2, "fit"); }).find("[0, 1]"),
            std::string::npos);
  EXPECT_NE(error_of([&] { apply_parameter(s, "numerics.mode", 1.0, "fit"); }).find("enum"),
            std::string::npos);
  EXPECT_NE(error_of([&] { apply_parameter(s, "wall.specularty", 0.1, "fit"); })
                .find("did you mean 'wall.specularity'"),
            std::string::npos);
  apply_parameter(s, "wall.friction_angle_deg", 40.0, "fit");
  EXPECT_NEAR(s.wall.friction_angle_rad, 40 * kDeg, 1e-15);
  apply_parameter(s, "numerics.max_steady_iterations", 7.0, "fit");
  EXPECT_EQ(s.numerics.max_steady_iterations, 7);
  // Cross-field rules are checked by validate_scene after the overrides.
  apply_parameter(s, "models.friction.alpha_split", 0.64, "fit");
  const std::string m = error_of([&] { validate_scene(s, "fit"); });
  EXPECT_NE(m.find("models.friction.alpha_split"), std::string::npos) << m;
  EXPECT_NE(m.find("fit"), std::string::npos) << m;
}

TEST(Scene, OverridesAreThreadSafeAndCheap) {
  const Scene base = load_scene(study("case05.toml"));
  std::atomic<int> wrong{0};
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::thread> pool;
  constexpr int kPerThread = 2000;
  for (int t = 0; t < 4; ++t) {
    pool.emplace_back([&, t] {
      const double speeds[3] = {20, 42, 65}, phi[3] = {0.35, 0.25, 0.15};
      for (int i = 0; i < kPerThread; ++i) {
        Scene s = base;
        const int k = (i + t) % 3;
        apply_override(s, "operation.rpm", format_double(speeds[k]), "case");
        apply_parameter(s, "models.friction.k_hi", 0.1 + 0.001 * t, "param");
        validate_scene(s, "case");
        if (s.wall.specularity != phi[k] || s.models.friction.k_hi != 0.1 + 0.001 * t) ++wrong;
      }
    });
  }
  for (auto& th : pool) th.join();
  const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() /
                    (4.0 * kPerThread);
  EXPECT_EQ(wrong.load(), 0);
  // The cost is a benchmark figure, printed, not asserted (the machine is shared).
  std::printf("[scene] %.1f microseconds per copy + override + parameter + validate\n", us);
}

TEST(Scene, ResolvedTomlReadsBackToTheSameScene) {
  for (const auto& sets : std::vector<std::vector<std::string>>{
           {}, {"operation.rpm=65", "wall.specularity=0.123456789", "numerics.mode=steady"}}) {
    const Scene a = load_scene(study("case05.toml"), sets);
    const std::string text = scene_to_toml(a);
    const std::string path =
        (std::filesystem::temp_directory_path() / ("drumcal_roundtrip_" + std::to_string(::getpid()) + ".toml")).string();
    {
      std::ofstream(path) << text;
    }
    const Scene b = load_scene(path);
    std::filesystem::remove(path);
    for (const auto& k : scene_keys())
      EXPECT_EQ(key_value_text(a, k), key_value_text(b, k)) << k.path;
    EXPECT_EQ(a.speed_dependent.rpm, b.speed_dependent.rpm);
    ASSERT_EQ(a.speed_dependent.values.size() - (sets.empty() ? 0 : 1), b.speed_dependent.values.size());
    // Re-reading at another speed gives the same values as the original at that speed.
    Scene a65 = a, b65 = b;
    apply_override(a65, "operation.rpm", "42", "test");
    apply_override(b65, "operation.rpm", "42", "test");
    for (const auto& k : scene_keys())
      EXPECT_EQ(key_value_text(a65, k), key_value_text(b65, k)) << k.path;
  }
}

TEST(Schema, PublicKeysExist) {
  for (const char* k :
       {"operation.rpm", "drum.diameter_m", "drum.fill_fraction", "particles.diameter_m",
        "particles.density_kgm3", "particles.restitution", "models.friction.model",
        "models.friction.k_lo", "models.friction.k_hi", "models.friction.alpha_split",
        "wall.specularity", "wall.friction_angle_deg", "numerics.cell_size_m", "numerics.mode",
        "models.friction.mu_s", "models.friction.mu_2", "models.friction.I_0",
        "numerics.regularisation.mu_i_barker_gray_alpha", "wall.solids", "wall.collisional", "wall.frictional",
        "numerics.regularisation.g0_alpha_ratio", "diagnostics.profile_angle_deg"})
    EXPECT_NE(find_key(k), nullptr) << k;
}

TEST(Schema, EveryKeyMapsToItsOwnMemberAndDefaultsAreValid) {
  const Scene defaults{};
  validate_scene(defaults, "defaults");
  std::set<std::string> paths;
  for (const auto& k : scene_keys()) {
    EXPECT_TRUE(paths.insert(k.path).second) << "duplicate " << k.path;
    EXPECT_FALSE(k.doc.empty()) << k.path;
    if (k.type == KeyType::kFloat || k.type == KeyType::kInt) {
      EXPECT_TRUE(k.in_range(key_number(defaults, k))) << k.path << " default out of range";
    }
    if (k.type == KeyType::kEnum) {
      const std::string d = key_value_text(defaults, k);
      bool found = false;
      for (const auto& c : k.choices) found = found || d == "\"" + c + "\"";
      EXPECT_TRUE(found) << k.path;
    }
    // Changing this key changes this key only (each accessor points at a distinct member).
    Scene s = defaults;
    KeyValue v;
    switch (k.type) {
      case KeyType::kFloat: {
        const double x = key_number(defaults, k);
        double y = std::isfinite(k.hi) ? 0.5 * (x + k.hi) : x * 1.5 + 1.0;
        if (y == x || !k.in_range(y)) y = 0.5 * (x + (std::isfinite(k.lo) ? k.lo : x - 2.0));
        v = KeyValue::of_float(y);
        break;
      }
      case KeyType::kInt: v = KeyValue::of_int(static_cast<long long>(key_number(defaults, k)) + 1); break;
      case KeyType::kBool: v = KeyValue::of_bool(!*k.b(s)); break;
      case KeyType::kString: v = KeyValue::of_string("changed"); break;
      case KeyType::kEnum:
        v = KeyValue::of_string(k.choices.size() > 1 && "\"" + k.choices[0] + "\"" == key_value_text(defaults, k)
                                    ? k.choices[1]
                                    : k.choices[0]);
        break;
    }
    assign_key(s, k, v, "test");
    for (const auto& other : scene_keys()) {
      const bool changed = key_value_text(s, other) != key_value_text(defaults, other);
      if (other.path == k.path) {
        if (k.type != KeyType::kEnum || k.choices.size() > 1) {
          EXPECT_TRUE(changed) << k.path;
        }
      } else {
        EXPECT_FALSE(changed) << "setting " << k.path << " changed " << other.path;
      }
    }
  }
}

TEST(Schema, NearestKeySuggestions) {
  EXPECT_EQ(nearest_key("wall.specularty"), "wall.specularity");
  EXPECT_EQ(nearest_key("friction.k_lo"), "models.friction.k_lo");
  EXPECT_EQ(nearest_key("operaton.rpm"), "operation.rpm");
  EXPECT_EQ(nearest_key("drum.fill"), "drum.fill_fraction");
  EXPECT_EQ(nearest_key("specularity"), "wall.specularity");
  EXPECT_EQ(nearest_key("drum.rpm"), "operation.rpm");
  EXPECT_EQ(edit_distance("kitten", "sitting"), 3u);
  EXPECT_EQ(edit_distance("", "abc"), 3u);
}

TEST(Schema, RangesAreDocumented) {
  EXPECT_EQ(find_key("drum.fill_fraction")->range_text(), "(0, 1)");
  EXPECT_EQ(find_key("particles.restitution")->range_text(), "[0, 1]");
  EXPECT_EQ(find_key("wall.specularity")->range_text(), "[0, 1]");
  EXPECT_EQ(find_key("wall.friction_angle_deg")->range_text(), "[0, 90) deg");
  EXPECT_EQ(find_key("particles.diameter_m")->range_text(), "(0, inf) m");
  EXPECT_EQ(find_key("models.friction.k_lo")->range_text(), "[0, inf) s");
  EXPECT_EQ(format_double(2500.0), "2500.0");
  EXPECT_EQ(format_double(1e-6), "1e-6");
  EXPECT_EQ(format_double(0.35), "0.35");
}

// ---- malformed scenes -----------------------------------------------------------------------

struct Malformed {
  std::string file;
  std::vector<std::string> expect;  // substrings of the message
};

// Names the case in test listings instead of gtest's byte dump.
void PrintTo(const Malformed& m, std::ostream* os) { *os << m.file; }

class MalformedScene : public ::testing::TestWithParam<Malformed> {};

TEST_P(MalformedScene, FailsWithTheRightMessage) {
  const Malformed& c = GetParam();
  const std::string m = error_of([&] { load_scene(bad(c.file)); });
  EXPECT_NE(m, "<no InputError>") << c.file;
  for (const auto& e : c.expect) EXPECT_NE(m.find(e), std::string::npos) << "want '" << e << "' in: " << m;
}

INSTANTIATE_TEST_SUITE_P(
    DataScenes, MalformedScene,
    ::testing::Values(
        Malformed{"bad_syntax.toml", {"bad_syntax.toml:2:", "TOML syntax error"}},
        Malformed{"unknown_key.toml",
                  {"unknown_key.toml:3", "'wall.specularty'", "did you mean 'wall.specularity'"}},
        Malformed{"unknown_table.toml",
                  {"unknown_table.toml:3", "'operaton.rpm'", "did you mean 'operation.rpm'"}},
        Malformed{"wrong_type.toml",
                  {"wrong_type.toml:3", "'drum.diameter_m'", "expected a number", "string", "(0, inf) m"}},
        Malformed{"wrong_type_bool.toml", {"wrong_type_bool.toml:3", "'wall.frictional'", "true or false"}},
        Malformed{"fill_out_of_range.toml",
                  {"fill_out_of_range.toml:4", "'drum.fill_fraction'", "value 1.0", "(0, 1)"}},
        Malformed{"alpha_init_ge_max.toml",
                  {"alpha_init_ge_max.toml:4", "'particles.alpha_init'", "must be < particles.alpha_max = 0.63"}},
        Malformed{"restitution_gt_1.toml", {"restitution_gt_1.toml:2", "'particles.restitution'", "[0, 1]"}},
        Malformed{"specularity_gt_1.toml", {"specularity_gt_1.toml:3", "'wall.specularity'", "value 1.5", "[0, 1]"}},
        Malformed{"friction_angle_90.toml",
                  {"friction_angle_90.toml:2", "'wall.friction_angle_deg'", "[0, 90) deg"}},
        Malformed{"negative_diameter.toml",
                  {"negative_diameter.toml:2", "'particles.diameter_m'", "-0.003", "(0, inf) m"}},
        Malformed{"unknown_model.toml",
                  {"unknown_model.toml:2", "'models.friction.model'", "'kps'",
                   "(allowed: johnson_jackson, mu_i, none, proposed, schaeffer)"}},
        Malformed{"unknown_wall_model.toml",
                  {"unknown_wall_model.toml:2", "'wall.solids'", "(allowed: free_slip, johnson_jackson, no_slip)"}},
        Malformed{"missing_base.toml", {"missing_base.toml:1", "'base'", "'no_such_base.toml'", "not found"}},
        Malformed{"cycle_a.toml", {"cycle", "cycle_a.toml", "cycle_b.toml"}},
        Malformed{"rpm_not_listed.toml",
                  {"rpm_not_listed.toml:3", "'operation.rpm'", "30.0 rpm", "rpm_not_listed.toml:6",
                   "listed: 20.0, 42.0, 65.0"}},
        Malformed{"speed_length_mismatch.toml",
                  {"speed_length_mismatch.toml:3", "speed_dependent.wall.specularity", "2 values for 3 speeds"}},
        Malformed{"speed_unknown_key.toml",
                  {"speed_unknown_key.toml:3", "'wall.specular'", "did you mean 'wall.specularity'"}},
        Malformed{"speed_out_of_range.toml", {"speed_out_of_range.toml:4", "'wall.specularity'", "[0, 1]"}},
        Malformed{"cell_too_large.toml",
                  {"cell_too_large.toml:5", "'numerics.cell_size_m'", "drum radius / 2", "0.025"}},
        Malformed{"average_window_too_long.toml",
                  {"average_window_too_long.toml:3", "'numerics.average_revolutions'", "simulated revolutions"}},
        Malformed{"alpha_split_above_max.toml",
                  {"alpha_split_above_max.toml:2", "'models.friction.alpha_split'", "(0, alpha_max)"}},
        Malformed{"does_not_exist.toml", {"does_not_exist.toml", "not found"}}),
    [](const ::testing::TestParamInfo<Malformed>& p) {
      std::string n = p.param.file.substr(0, p.param.file.find('.'));
      return n;
    });

}  // namespace
}  // namespace drumcal
