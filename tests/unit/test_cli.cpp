/// The built drumcal executable: `closures` and `check` output, exit status on bad input, --help.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>

namespace {

const std::string kBinary = DRUMCAL_BINARY;
const std::string kRoot = DRUMCAL_SOURCE_ROOT;

struct CliRun {
  int status = -1;
  std::string out;  ///< stdout (stderr too when merged)
};

// Runs `args` with drumcal, capturing stdout; stderr goes to stdout when merge_stderr.
CliRun drumcal(const std::string& args, bool merge_stderr = false) {
  const std::string cmd = "'" + kBinary + "' " + args + (merge_stderr ? " 2>&1" : " 2>/dev/null");
  CliRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

std::string scene(const std::string& f) { return "'" + kRoot + "/experiments/study/" + f + "'"; }

TEST(Cli, ClosuresPrintsEveryClosureAsJson) {
  const CliRun r = drumcal("closures " + scene("case06.toml") +
                       " --alpha 0.55 --theta 1e-4 --i2d 1 --wall-slip 0.05 --slip 0.01");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* k : {"g0", "p_s", "mu_s_col", "mu_s_kin", "lambda_s", "k_theta", "gamma_theta",
                        "K_sg", "mu_fr", "p_fr", "tau_wall_collisional", "tau_wall_frictional",
                        "phi_gs", "wall_theta_flux"})
    EXPECT_TRUE(j.contains(k) && j[k].is_number()) << k;
  for (const char* k : {"d_s", "rho_s", "rho_g", "mu_g", "e_s", "alpha_max", "k_lo", "k_hi",
                        "alpha_split", "specularity", "friction_angle_deg", "g0_alpha_ratio",
                        "i2d_floor_s2", "mu_fr_max_pas", "theta_min_m2s2", "slip_smoothing_ms"})
    EXPECT_TRUE(j["parameters"].contains(k)) << k;
  EXPECT_EQ(j["models"]["friction"], "proposed");
  EXPECT_EQ(j["models"]["wall_solids"], "johnson_jackson");
  EXPECT_EQ(j["parameters"]["friction_angle_deg"].get<double>(), 30.0);
  EXPECT_EQ(j["parameters"]["k_lo"].get<double>(), 0.35);  // case06 at 20 rpm
  // Independent values: g0 = 1/(1 - (0.55/0.63)^(1/3)) = 1/(1 - 0.9557382) = 22.5929 (below the
  // regularisation point 0.995*0.63), p_s = alpha rho theta (1 + 2 alpha g0 (1+e)).
  const double g0 = 1.0 / (1.0 - std::cbrt(0.55 / 0.63));
  EXPECT_NEAR(j["g0"].get<double>(), g0, 1e-9 * g0);
  EXPECT_NEAR(g0, 22.5948, 1e-3);
  const double ps = 0.55 * 2500 * 1e-4 * (1 + 2 * 0.55 * g0 * 1.9);
  EXPECT_NEAR(j["p_s"].get<double>(), ps, 1e-9 * ps);
  // Proposed model: mu_fr = k_lo p_s (alpha 0.55 < split 0.6).
  EXPECT_NEAR(j["mu_fr"].get<double>(), 0.35 * ps, 1e-9 * ps);
  // Wall: N_f = p_s (proposed), delta 30 deg: tau_f = -p_s tan(30) 0.05/sqrt(0.05^2 + 1e-6).
  EXPECT_NEAR(j["tau_wall_frictional"].get<double>(),
              -ps * std::tan(M_PI / 6) * 0.05 / std::sqrt(0.0025 + 1e-6), 1e-9 * ps);
}

// Above the plastic onset the solids pressure is Eq. 17 plus the plastic packing pressure, as in
// the two-fluid step, and the frictional model and the wall normal stress see the sum.
TEST(Cli, ClosuresAddThePlasticPressureAboveItsOnset) {
  const CliRun r = drumcal("closures " + scene("case06.toml") + " --alpha 0.605 --theta 1e-4 --i2d 1 --wall-slip 0.05");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  const auto& pr = j["parameters"];
  const double P = pr["plastic_pressure_pa"].get<double>(), a_pl = pr["plastic_onset"].get<double>();
  const double n = pr["plastic_exponent"].get<double>(), a_max = pr["alpha_max"].get<double>();
  ASSERT_LT(a_pl, 0.605);
  ASSERT_GT(P, 0.0);
  const double x = (0.605 - a_pl) / (a_max - a_pl);
  const double p_pl = P * std::pow(x / (1.0 - x), n);  // ktgf.hpp: P_pl (x / (1 - x))^n
  EXPECT_NEAR(j["p_plastic"].get<double>(), p_pl, 1e-9 * p_pl);
  const double p_kc = j["p_s_kinetic_collisional"].get<double>();
  EXPECT_GT(p_kc, 0.0);
  EXPECT_NEAR(j["p_s"].get<double>(), p_kc + p_pl, 1e-12 * (p_kc + p_pl));
  // The proposed model above alpha_split: mu_fr = k_hi p_s with the whole p_s.
  const double mu_fr = std::min(pr["k_hi"].get<double>() * (p_kc + p_pl), pr["mu_fr_max_pas"].get<double>());
  EXPECT_NEAR(j["mu_fr"].get<double>(), mu_fr, 1e-9 * mu_fr);
  EXPECT_NEAR(j["wall_normal_stress"].get<double>(), p_kc + p_pl, 1e-9 * (p_kc + p_pl));
}

TEST(Cli, ClosuresPrintsTheMuIValues) {
  const CliRun r = drumcal("closures " + scene("mu_i.toml") + " --alpha 0.55 --theta 1e-4 --i2d 1");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["models"]["friction"], "mu_i");
  EXPECT_EQ(j["models"]["wall_normal_stress"], "p_s");
  // Independent values: p_s as in the test above; |gamma_dot| = 2 sqrt(1 + 1e-6) (the smooth
  // floor); I = |gamma_dot| d / sqrt(p_s / rho); above I_1^N = 0.0191, so Jop's curve:
  // mu = 0.38 + 0.26 I / (0.279 + I); mu_fr = mu p_s / (alpha |gamma_dot|).
  const double g0 = 1.0 / (1.0 - std::cbrt(0.55 / 0.63));
  const double ps = 0.55 * 2500 * 1e-4 * (1 + 2 * 0.55 * g0 * 1.9);
  const double gd = 2.0 * std::sqrt(1.0 + 1e-6);
  const double I = gd * 0.003 / std::sqrt(ps / 2500.0);
  EXPECT_NEAR(I, 0.1165, 1e-3);
  const double mu = 0.38 + 0.26 * I / (0.279 + I);
  const auto& m = j["mu_i"];
  EXPECT_NEAR(m["shear_rate"].get<double>(), gd, 1e-12);
  EXPECT_NEAR(m["I"].get<double>(), I, 1e-9 * I);
  EXPECT_NEAR(m["mu_I"].get<double>(), mu, 1e-9);
  EXPECT_NEAR(m["mu_fr"].get<double>(), mu * ps / (0.55 * gd), 1e-9);
  EXPECT_NEAR(j["mu_fr"].get<double>(), mu * ps / (0.55 * gd), 1e-9);
  EXPECT_NEAR(m["I_1N"].get<double>(), 0.019129, 1e-5);
  EXPECT_EQ(j["parameters"]["mu_s"].get<double>(), 0.38);
  EXPECT_EQ(j["parameters"]["mu_2"].get<double>(), 0.64);
  EXPECT_EQ(j["parameters"]["I_0"].get<double>(), 0.279);
  // Nearly at rest (I2D = 0, only the floor): I far below I_1^N, Barker-Gray branch below mu_s.
  const CliRun slow = drumcal("closures " + scene("mu_i.toml") + " --alpha 0.55 --theta 1e-4 --i2d 0");
  ASSERT_EQ(slow.status, 0) << slow.out;
  const auto js = nlohmann::json::parse(slow.out)["mu_i"];
  EXPECT_LT(js["I"].get<double>(), 1e-3);
  EXPECT_LT(js["mu_I"].get<double>(), 0.38);
  EXPECT_GT(js["mu_jop"].get<double>(), 0.38);
}

TEST(Cli, ClosuresHonoursSetAndTheJohnsonJacksonNormalStress) {
  const CliRun r = drumcal("closures " + scene("case03.toml") +
                       " --alpha 0.6 --theta 1e-4 --i2d 1e6 --wall-slip 0.05 --set wall.frictional=true"
                       " --set operation.rpm=65");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["models"]["friction"], "johnson_jackson");
  EXPECT_EQ(j["state"]["rpm"].get<double>(), 65.0);
  // Eq. 23: 0.05 * 0.1^2 / 0.03^5 = 20576.13 Pa; N_f = p_fr for this model.
  EXPECT_NEAR(j["p_fr"].get<double>(), 20576.131687242803, 1e-6);
  EXPECT_NEAR(j["wall_normal_stress"].get<double>(), 20576.131687242803, 1e-6);
  EXPECT_EQ(j["models"]["wall_normal_stress"], "p_fr");
}

TEST(Cli, CheckPrintsTheResolvedSceneAsToml) {
  const CliRun r = drumcal("check " + scene("case05.toml") + " --set operation.rpm=42");
  ASSERT_EQ(r.status, 0) << r.out;
  const toml::table t = toml::parse(r.out);
  EXPECT_EQ(t["operation"]["rpm"].value<double>(), 42.0);
  EXPECT_EQ(t["wall"]["specularity"].value<double>(), 0.25);
  EXPECT_EQ(t["models"]["friction"]["k_lo"].value<double>(), 0.40);
  EXPECT_EQ(t["numerics"]["regularisation"]["g0_alpha_ratio"].value<double>(), 0.995);
  EXPECT_EQ(t["drum"]["diameter_m"].value<double>(), 0.1);
}

TEST(Cli, BadSceneExitsNonZeroWithTheMessage) {
  const CliRun r = drumcal("check '" + kRoot + "/tests/data/scenes/fill_out_of_range.toml'", true);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("drumcal: error: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("fill_out_of_range.toml:4"), std::string::npos) << r.out;
  const CliRun c = drumcal("closures " + scene("case06.toml") + " --alpha 0.5 --theta 1e-4 --set wall.specularity=7", true);
  EXPECT_EQ(c.status, 2);
  EXPECT_NE(c.out.find("wall.specularity"), std::string::npos) << c.out;
  const CliRun a = drumcal("closures " + scene("case06.toml") + " --alpha 1.5 --theta 1e-4", true);
  EXPECT_EQ(a.status, 2);
  EXPECT_NE(a.out.find("--alpha"), std::string::npos) << a.out;
  const CliRun k = drumcal("keys --markdown");
  EXPECT_EQ(k.status, 0);
  EXPECT_NE(k.out.find("| `models.friction.k_lo` | float | `0.35` | [0, inf) s |"), std::string::npos);
}

TEST(Cli, HelpSaysWhatEachCommandDoes) {
  const CliRun top = drumcal("--help");
  EXPECT_EQ(top.status, 0);
  EXPECT_NE(top.out.find("calibrate"), std::string::npos) << top.out;
  for (const auto& [cmd, words] : std::vector<std::pair<std::string, std::string>>{
           {"closures", "every closure value"}, {"check", "validate"}, {"keys", "every scene key"}}) {
    const CliRun h = drumcal(cmd + " --help");
    EXPECT_EQ(h.status, 0) << cmd;
    EXPECT_NE(h.out.find(words), std::string::npos) << cmd << ": " << h.out;
  }
}

}  // namespace
