/// \file cmd_predict.cpp
/// `drumcal predict FITDIR --rpm R [R...] [--members N] [--seed S] [--set KEY=VALUE]...
///  [--threads N] [--out DIR] [--quiet]`
///
/// Runs the fitted model of a `drumcal fit` output folder at any speeds and propagates the fit's
/// covariance (FITDIR/fit.json) into the angle of repose, the active layer and the profile with
/// an ensemble of parameter draws (uq/prediction.hpp). The drum model runs FITDIR/fitted.toml
/// (or, for a folder written before fits wrote it, the same scene rebuilt from fit.json); an
/// analytic test model runs with the fit's [model] overrides. A parameter fitted per speed
/// reaches a speed only through its [speed_dependent] table: listed speeds, or between them when
/// the table says interpolate = "linear"; any other speed is refused before anything runs.
/// Writes DIR/predict.json, DIR/predict.csv and DIR/predict_angle.png (angle against rpm with
/// the targets, the fitted points and the 5-95 % band), into a temporary folder renamed when
/// complete.
#include <CLI/CLI.hpp>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "analytic_models.hpp"
#include "commands.hpp"
#include "common/provenance.hpp"
#include "fit_output.hpp"
#include "fit_spec.hpp"
#include "forward/drum_model.hpp"
#include "forward/fitted_scene.hpp"
#include "common/atomic_file.hpp"
#include "common/gnuplot.hpp"
#include "prediction.hpp"
#include "common/input_error.hpp"
#include "common/number_format.hpp"
#include "scene/scene_io.hpp"

namespace drumcal::app {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct PredictCli {
  std::string fit_dir, out;
  std::vector<double> rpms;
  long members = 32;
  unsigned long seed = 1;
  std::vector<std::string> sets;
  int threads = 2;
  bool quiet = false;
};

std::string g(double v, int prec = 6) {
  if (!std::isfinite(v)) return "nan";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", prec, v);
  return buf;
}

struct FitParam {
  std::string key;
  std::optional<double> rpm;
  double value = 0;
};

struct FitReport {
  std::string path;
  json j;
  std::string kind;  ///< "drum" or an analytic model name
  std::vector<FitParam> params;
  std::vector<double> speeds;
};

FitReport read_fit_report(const std::string& dir) {
  FitReport f;
  f.path = (fs::path(dir) / "fit.json").string();
  std::ifstream in(f.path);
  if (!in) throw InputError(f.path + ": cannot read (FITDIR must be an output folder of 'drumcal fit')");
  try {
    in >> f.j;
  } catch (const std::exception& e) {
    throw InputError(f.path + ": not valid JSON: " + e.what());
  }
  if (f.j.contains("model_kind") && f.j["model_kind"].is_string()) f.kind = f.j["model_kind"];
  else if (f.j.value("model", std::string()) == "drum") f.kind = "drum";
  else
    throw InputError(f.path + ": key 'model_kind': missing, and key 'model' is not \"drum\" (a fit "
                     "of an analytic model written before fit.json named its kind)");
  if (!f.j.contains("parameters") || !f.j["parameters"].is_array() || f.j["parameters"].empty())
    throw InputError(f.path + ": key 'parameters': missing or empty");
  for (const auto& p : f.j["parameters"]) {
    FitParam q;
    q.key = p.value("name", std::string());
    if (p.contains("rpm") && p["rpm"].is_number()) q.rpm = p["rpm"].get<double>();
    if (!p.contains("value") || !p["value"].is_number())
      throw InputError(f.path + ": key 'parameters': '" + q.key + "' has no fitted value");
    q.value = p["value"].get<double>();
    f.params.push_back(q);
  }
  if (!f.j.contains("targets") || !f.j["targets"].contains("speeds"))
    throw InputError(f.path + ": key 'targets.speeds': missing");
  f.speeds = f.j["targets"]["speeds"].get<std::vector<double>>();
  return f;
}

std::vector<std::pair<std::string, std::string>> pairs(const json& a, const std::string& where) {
  std::vector<std::pair<std::string, std::string>> out;
  if (!a.is_array()) return out;
  for (const auto& e : a) out.push_back(inverse::split_override(e.get<std::string>(), where));
  return out;
}

/// The fitted scene text: FITDIR/fitted.toml, or rebuilt from fit.json for an older folder.
std::string fitted_scene_text(const FitReport& f, const std::string& fit_dir, bool* rebuilt) {
  const fs::path p = fs::path(fit_dir) / "fitted.toml";
  *rebuilt = false;
  if (fs::is_regular_file(p)) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  const std::string base = f.j.value("base_scene", std::string());
  if (base.empty()) throw InputError(f.path + ": key 'base_scene': missing (and no fitted.toml in " + fit_dir + ")");
  if (!fs::is_regular_file(base))
    throw InputError(f.path + ": key 'base_scene': '" + base + "' not found (a path relative to the "
                     "folder 'drumcal fit' ran in; run predict from there), and no fitted.toml in " + fit_dir);
  Fidelity fid;
  const json& jf = f.j.value("fidelity", json::object());
  fid.name = jf.value("name", std::string("default"));
  fid.overrides = pairs(jf.value("overrides", json::array()), f.path + ": fidelity.overrides");
  fid.cold_overrides = pairs(jf.value("cold_overrides", json::array()), f.path + ": fidelity.cold_overrides");
  std::vector<FittedValue> values;
  for (const auto& q : f.params) values.push_back({q.key, q.rpm, q.value});
  *rebuilt = true;
  return fitted_scene_toml(base, pairs(f.j.value("model_overrides", json::array()), f.path + ": model_overrides"),
                           fid, f.speeds, values, "fitted: " + f.j.value("title", std::string()),
                           "Rebuilt by drumcal predict from " + f.path);
}

void write_plot(const std::string& png, const FitReport& f,
                const std::vector<uq::SpeedPrediction>& pred, long members,
                std::vector<std::string>* warnings) {
  std::ostringstream band, tg, fitted;
  std::vector<const uq::SpeedPrediction*> sorted;
  for (const auto& p : pred) sorted.push_back(&p);
  std::sort(sorted.begin(), sorted.end(), [](auto a, auto b) { return a->rpm < b->rpm; });
  for (const auto* p : sorted)
    band << p->rpm << " " << (p->angle.n ? g(p->angle.q05, 8) : "NaN") << " "
         << (p->angle.n ? g(p->angle.q95, 8) : "NaN") << " " << g(p->angle_nominal, 8) << "\n";
  for (const auto& r : f.j.value("residuals", json::array())) {
    if (r.value("kind", std::string()) != "angle") continue;
    tg << r["rpm"].get<double>() << " " << r["target"].get<double>() << " " << r["sigma"].get<double>() << "\n";
    if (r["simulated"].is_number()) fitted << r["rpm"].get<double>() << " " << r["simulated"].get<double>() << "\n";
  }
  const std::string title = f.j.value("title", std::string());
  std::string script = "$b << EOD\n" + band.str() + "EOD\n$t << EOD\n" + tg.str() + "NaN NaN NaN\nEOD\n$f << EOD\n" +
                       fitted.str() + "NaN NaN\nEOD\n"
                       "set terminal @TERMINAL@\nset output @OUTPUT@\nset grid\nset key top left\n"
                       "set title \"prediction: " + title + "\" noenhanced font ',10'\n"
                       "set xlabel 'drum speed [rpm]'\nset ylabel 'dynamic angle of repose [deg]'\n"
                       "set offsets 2,2,1,1\nplot ";
  if (members > 0)
    script += "$b using 1:2:3 with filledcurves fc rgb '#b0c4ff' fs solid 0.6 title '5-95 % of " +
              std::to_string(members) + " draws', ";
  script += "$b using 1:4 with linespoints pt 6 lw 2 lc rgb 'blue' title 'predicted (fitted values)', "
            "$t using 1:2:3 with yerrorbars pt 7 lc rgb 'black' title 'target +- sigma', "
            "$f using 1:2 with points pt 5 ps 1.3 lc rgb 'red' title 'fitted'\n";
  std::string w;
  if (!render_png(script, png, &w)) warnings->push_back(w);
}

json summary_json(const uq::Summary& s) {
  return {{"n", s.n}, {"mean", json_number(s.mean)}, {"std", json_number(s.n > 1 ? s.std : NAN)},
          {"q05", json_number(s.q05)}, {"q50", json_number(s.q50)}, {"q95", json_number(s.q95)}};
}

void run(const PredictCli& cli) {
  const auto t0 = std::chrono::steady_clock::now();
  if (cli.rpms.empty()) throw InputError("--rpm: give at least one speed");
  const FitReport f = read_fit_report(cli.fit_dir);
  const std::string out = cli.out.empty() ? (fs::path(cli.fit_dir) / "predict").string() : cli.out;

  // Which speeds each per-speed parameter can reach: the fitted speeds, or between them when the
  // fitted scene's table interpolates (analytic models: the fitted speeds only).
  bool linear = false;
  std::unique_ptr<ForwardModel> model;
  std::string scene_text, scene_path;
  bool rebuilt = false;
  const fs::path tmp = fs::path(out).string() + ".tmp-" + std::to_string(::getpid());
  std::error_code ec;
  fs::remove_all(tmp, ec);
  if (f.kind == "drum") {
    scene_text = fitted_scene_text(f, cli.fit_dir, &rebuilt);
    // FITDIR/fitted.toml runs where it is; a rebuilt scene from the output folder's copy. Either
    // way the output folder keeps a copy of what ran.
    scene_path = (fs::path(cli.fit_dir) / "fitted.toml").string();
    try {
      if (rebuilt) {
        fs::create_directories(tmp);
        scene_path = (tmp / "fitted.toml").string();
        write_text_atomically(scene_path, scene_text);
      }
      const Scene scene = load_scene(scene_path, cli.sets);
      linear = scene.speed_dependent.linear;
      for (double rpm : cli.rpms) {  // every speed against the table and the scene's rules
        Scene at = scene;
        apply_parameter(at, "operation.rpm", rpm, "--rpm");
        validate_scene(at, "--rpm");
      }
      std::vector<std::pair<std::string, std::string>> ov;
      for (const auto& kv : cli.sets) ov.push_back(inverse::split_override(kv, "--set"));
      model = make_drum_model(scene_path, ov);
    } catch (...) {
      fs::remove_all(tmp, ec);
      throw;
    }
  } else {
    auto ov = pairs(f.j.value("model_overrides", json::array()), f.path + ": model_overrides");
    for (const auto& kv : cli.sets) ov.push_back(inverse::split_override(kv, "--set"));
    try {
      model = inverse::make_analytic_model(f.kind, ov);
    } catch (const std::invalid_argument& e) {
      throw InputError(f.path + ": key 'model_kind' or --set: " + e.what());
    }
  }
  for (const auto& q : f.params) {
    if (!q.rpm) continue;
    for (double rpm : cli.rpms)
      if (!speed_table_value(f.speeds, f.speeds, rpm, linear)) {
        fs::remove_all(tmp, ec);
        std::string list;
        for (double s : f.speeds) list += (list.empty() ? "" : ", ") + format_double(s);
        throw InputError(f.path + ": parameter '" + q.key + "' was fitted per speed (at " + list +
                         " rpm), so --rpm " + format_double(rpm) + " has no value of it" +
                         (f.kind == "drum" ? std::string(linear ? " (outside the fitted speeds, never extrapolated)"
                                                                : " (add interpolate = \"linear\" to the [speed_dependent] "
                                                                  "table of fitted.toml to interpolate between the fitted speeds)")
                                           : std::string(" (an analytic model has no [speed_dependent] table)")) +
                         "; allowed: shared parameters, or the fitted speeds");
      }
  }

  // Draws (InputError when fit.json has no covariance), then the parameter point of a speed.
  std::vector<std::vector<double>> draws;
  try {
    draws = uq::fit_report_draws(f.path, f.speeds, cli.members, cli.seed);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  uq::PredictionInput in;
  for (const auto& q : f.params) in.nominal.push_back(q.value);
  in.members = draws;
  in.rpms = cli.rpms;
  in.point = [&f, linear](const std::vector<double>& x, double rpm) {
    ParameterPoint pt;
    std::map<std::string, std::vector<double>> per_speed;
    for (size_t i = 0; i < f.params.size(); ++i) {
      const auto& q = f.params[i];
      if (!q.rpm) {
        pt[q.key] = x[i];
        continue;
      }
      auto& v = per_speed[q.key];
      v.resize(f.speeds.size(), NAN);
      for (size_t s = 0; s < f.speeds.size(); ++s)
        if (f.speeds[s] == *q.rpm) v[s] = x[i];
    }
    for (const auto& [key, v] : per_speed) pt[key] = *speed_table_value(f.speeds, v, rpm, linear);
    return pt;
  };
  if (!cli.quiet)
    std::cerr << "drumcal predict: " << cli.rpms.size() << " speed(s) x " << (cli.members + 1)
              << " members (the fitted values and " << cli.members << " draws) on " << cli.threads
              << " thread(s)" << std::endl;
  const auto pred = uq::run_prediction(*model, in, cli.threads);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  json j;
  j["fit_dir"] = cli.fit_dir;
  j["fit_report"] = f.path;
  j["model_kind"] = f.kind;
  if (f.kind == "drum") j["scene"] = rebuilt ? "fitted.toml (rebuilt from fit.json)" : "fitted.toml (copied from FITDIR)";
  j["sets"] = cli.sets;
  j["members"] = cli.members;
  j["seed"] = cli.seed;
  j["draws"] = "multivariate normal N(fitted values, fit.json covariance) on a seeded Latin "
               "hypercube, clipped at the fit's bounds";
  j["per_speed_parameters"] = linear ? "linear in rpm between the fitted speeds" : "fitted speeds only";
  json params = json::array();
  for (const auto& q : f.params)
    params.push_back({{"name", q.key}, {"rpm", q.rpm ? json(*q.rpm) : json(nullptr)}, {"value", q.value}});
  j["parameters"] = params;
  json sp = json::array();
  for (const auto& p : pred) {
    json e;
    e["rpm"] = p.rpm;
    e["nominal_ok"] = p.nominal_ok;
    if (!p.nominal_ok) e["nominal_reason"] = p.nominal_reason;
    e["members_ok"] = p.members_ok;
    e["members_failed"] = p.members_failed;
    json fr = json::object();
    for (const auto& [k, v] : p.failure_reasons) fr[k] = v;
    e["failure_reasons"] = fr;
    e["angle_of_repose_deg"] = summary_json(p.angle);
    e["angle_of_repose_deg"]["nominal"] = json_number(p.angle_nominal);
    e["active_layer_m"] = summary_json(p.active_layer);
    e["active_layer_m"]["nominal"] = json_number(p.active_layer_nominal);
    json prof = json::array();
    for (size_t i = 0; i < p.r_over_R.size(); ++i) {
      json q = summary_json(p.profile[i]);
      q["r_over_R"] = p.r_over_R[i];
      q["nominal"] = json_number(p.profile_nominal[i]);
      prof.push_back(q);
    }
    e["profile_u_t_m_s"] = prof;
    sp.push_back(e);
  }
  j["speeds"] = sp;
  j["wall_time_s"] = wall;
  j["provenance"] = provenance_json(file_hashes({{"fit_json", (fs::path(cli.fit_dir) / "fit.json").string()}}));

  fs::create_directories(tmp);
  std::vector<std::string> warnings;
  write_text_atomically((tmp / "predict.json").string(), j.dump(2) + "\n");
  if (f.kind == "drum" && !rebuilt) write_text_atomically((tmp / "fitted.toml").string(), scene_text);
  write_text_atomically((tmp / "predict.csv").string(), uq::prediction_csv(pred));
  write_plot((tmp / "predict_angle.png").string(), f, pred, cli.members, &warnings);
  // The folder appears complete or not at all: the previous one is moved aside, then removed.
  const fs::path old = fs::path(out).string() + ".old-" + std::to_string(::getpid());
  if (fs::exists(out)) fs::rename(out, old);
  fs::rename(tmp, out);
  fs::remove_all(old, ec);

  std::cout << "drumcal predict " << cli.fit_dir << ": " << cli.members << " draws + the fitted values, "
            << g(wall, 4) << " s\n";
  char line[256];
  std::snprintf(line, sizeof line, "  %7s %10s %10s %10s %10s %10s %12s %8s\n", "rpm", "nominal", "mean",
                "q05", "q50", "q95", "layer [mm]", "failed");
  std::cout << "  angle of repose [deg]:\n" << line;
  for (const auto& p : pred) {
    std::snprintf(line, sizeof line, "  %7s %10s %10s %10s %10s %10s %12s %8ld\n", g(p.rpm).c_str(),
                  g(p.angle_nominal, 5).c_str(), g(p.angle.mean, 5).c_str(), g(p.angle.q05, 5).c_str(),
                  g(p.angle.q50, 5).c_str(), g(p.angle.q95, 5).c_str(),
                  g(1e3 * p.active_layer_nominal, 4).c_str(), p.members_failed);
    std::cout << line;
    if (!p.nominal_ok) std::cout << "    fitted values failed at " << g(p.rpm) << " rpm: " << p.nominal_reason << "\n";
  }
  for (const auto& w : warnings) std::cerr << "drumcal: warning: " << w << "\n";
  std::cout << "  wrote " << out << "/predict.json, predict.csv, predict_angle.png"
            << (f.kind == "drum" ? ", fitted.toml" : "") << std::endl;
}

}  // namespace

void register_predict(CLI::App& app) {
  auto cli = std::make_shared<PredictCli>();
  CLI::App* cmd = app.add_subcommand(
      "predict",
      "Run a fit's fitted model at any speeds and propagate the fit's covariance into the angle "
      "of repose, active layer and profile (ensemble of draws): predict.json, predict.csv, "
      "predict_angle.png.");
  cmd->add_option("FITDIR", cli->fit_dir, "output folder of 'drumcal fit' (fit.json, fitted.toml)")->required();
  cmd->add_option("--rpm", cli->rpms, "speeds to predict [rpm]")->required()->expected(1, 1000)
      ->check(CLI::PositiveNumber);
  cmd->add_option("--members", cli->members, "parameter draws from the fit's covariance (0: the fitted values only)")
      ->capture_default_str()->check(CLI::Range(0L, 100000L));
  cmd->add_option("--seed", cli->seed, "seed of the draws")->capture_default_str();
  cmd->add_option("--set", cli->sets, "override a key of the fitted scene (or of an analytic model), e.g. "
                  "--set numerics.cell_size_m=0.01; repeatable")
      ->expected(1)->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--threads", cli->threads, "cases run at once")->capture_default_str()->check(CLI::Range(1, 1024));
  cmd->add_option("--out", cli->out, "output folder (default FITDIR/predict)");
  cmd->add_flag("--quiet", cli->quiet, "no progress message");
  cmd->callback([cli] { run(*cli); });
}

}  // namespace drumcal::app
