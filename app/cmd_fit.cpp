/// \file cmd_fit.cpp
/// `drumcal fit FITSPEC [--out DIR] [--optimizer NAME] [--set key=value]...
///  [--compare [--optimizers a,b,c]] [--threads N] [--max-evaluations N] [--quiet]`
///
/// Fits the parameters named in FITSPEC (scene keys, shared or per speed) to the targets file it
/// names, with Ceres or NLopt, and writes DIR/fit.json, DIR/history.csv and PNGs; with --compare,
/// runs each optimiser in turn (DIR/<optimizer>/...) and writes DIR/compare.{csv,json,png}.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "analytic_models.hpp"
#include "commands.hpp"
#include "fit_model.hpp"
#include "parameter_key.hpp"
#include "cross_validation.hpp"
#include "engine.hpp"
#include "fit.hpp"
#include "fit_output.hpp"
#include "fit_spec.hpp"
#include "forward/drum_model.hpp"
#include "forward/fitted_scene.hpp"
#include "parameter_space.hpp"
#include "common/atomic_file.hpp"
#include "common/output_folder.hpp"
#include "common/input_error.hpp"
#include "scene/scene_io.hpp"
#include "scene/schema.hpp"
#include "targets.hpp"

namespace drumcal::app {

namespace {

/// SIGINT / SIGTERM during a fit: the first one asks the fit to stop at its best point so far
/// (inverse::FitRunOptions::interrupt) and puts the default action back, so a second one ends
/// the process at once. std::atomic<int> is lock-free here, so storing to it is signal-safe.
std::atomic<int> g_fit_signal{0};
extern "C" void on_fit_signal(int sig) {
  g_fit_signal.store(sig);
  std::signal(sig, SIG_DFL);
}
static_assert(std::atomic<int>::is_always_lock_free, "the signal flag must be lock-free");

/// Installs on_fit_signal for SIGINT and SIGTERM for its lifetime.
class FitSignalGuard {
 public:
  FitSignalGuard() {
    g_fit_signal.store(0);
    old_int_ = std::signal(SIGINT, on_fit_signal);
    old_term_ = std::signal(SIGTERM, on_fit_signal);
  }
  ~FitSignalGuard() {
    std::signal(SIGINT, old_int_);
    std::signal(SIGTERM, old_term_);
  }
  FitSignalGuard(const FitSignalGuard&) = delete;
  FitSignalGuard& operator=(const FitSignalGuard&) = delete;

 private:
  void (*old_int_)(int) = SIG_DFL;
  void (*old_term_)(int) = SIG_DFL;
};

namespace fs = std::filesystem;
namespace inv = drumcal::inverse;

struct FitCli {
  std::string spec;
  std::string out;
  std::string optimizer;
  std::string derivatives;
  std::vector<std::string> sets;
  bool compare = false;
  std::string optimizers = "ceres_lm,ceres_dogleg,bobyqa,cobyla,sbplx,crs2_lm";
  int threads = 0;
  int max_evaluations = 0;
  double max_wall_time_s = 0;
  bool quiet = false;
  bool cross_validate = false;
};

/// Checks the fitted parameters against the model before anything is created or run: each must
/// be one of the model's parameters; for the drum, a float scene key whose allowed range holds
/// the whole box [lo, hi] (the optimiser may evaluate the bounds themselves).
void validate_parameters(const inv::FitSpec& spec, const ForwardModel& model) {
  const auto keys = model.parameter_keys();
  for (size_t i = 0; i < spec.parameters.size(); ++i) {
    const inv::ParameterSpec& p = spec.parameters[i];
    const std::string where = input_location(spec.file, p.line, "parameter[" + std::to_string(i) + "].key");
    if (spec.model == "drum") {
      if (p.key == "operation.rpm")
        throw InputError(where + ": 'operation.rpm' is the speed of each case (targets.speeds); it cannot "
                         "be fitted");
      const KeyInfo& k = float_parameter_key(p.key, where, "be fitted");
      if (!k.in_range(p.lo) || !k.in_range(p.hi))
        throw InputError(input_location(spec.file, p.line, "parameter[" + std::to_string(i) + "].bounds") +
                         ": [" + format_double(p.lo) + ", " + format_double(p.hi) + "] leaves the allowed range of '" +
                         p.key + "' " + k.range_text());
      continue;
    }
    if (!keys.empty() && std::find(keys.begin(), keys.end(), p.key) == keys.end()) {
      std::string list;
      for (const auto& k : keys) list += (list.empty() ? "" : ", ") + k;
      throw InputError(where + ": '" + p.key + "' is not a parameter of model " + model.name() +
                       " (allowed: " + list + ")");
    }
  }
}

/// DIR/fitted.toml (forward/fitted_scene.hpp) for a drum fit with a best point; false (with a
/// warning when it could not be built) otherwise.
bool write_fitted_scene(const std::string& dir, const inv::FitResult& r, const inv::FitSpec& spec,
                        std::vector<std::string>* warnings) {
  if (spec.model != "drum" || !r.best) return false;
  std::vector<FittedValue> values;
  for (size_t i = 0; i < r.parameters.size(); ++i)
    values.push_back({r.parameters[i].key, r.parameters[i].rpm, r.x[i]});
  const std::string title = "fitted: " + (spec.title.empty() ? spec.file : spec.title);
  const std::string description =
      "Written by drumcal fit " + spec.file + " (status " + r.status + ", misfit " +
      format_double(r.misfit) + "): the base scene " + spec.base_scene +
      " with the fit's overrides, its fidelity '" + spec.fidelity.name +
      "' (cold-start overrides included) and the fitted values; standard deviations in fit.json";
  try {
    write_text_atomically((fs::path(dir) / "fitted.toml").string(),
                          fitted_scene_toml(spec.base_scene, spec.model_overrides, spec.fidelity,
                                            spec.speeds, values, title, description));
  } catch (const std::exception& e) {
    warnings->push_back("fitted.toml not written: " + std::string(e.what()));
    return false;
  }
  return true;
}

/// Drum fits: an override the cases would replace is an error, not a silent no-op. Each case
/// sets operation.rpm to its speed and every fitted key to the optimiser's value, after the
/// [model] overrides (and --set) and the [fidelity] overrides; the cold overrides apply last.
void validate_overrides(const inv::FitSpec& spec) {
  if (spec.model != "drum") return;
  auto check = [&](const std::vector<std::pair<std::string, std::string>>& list, const std::string& where,
                   bool fitted_wins) {
    for (const auto& [k, v] : list) {
      if (k == "operation.rpm")
        throw InputError(input_location(spec.file, 0, where) + ": 'operation.rpm=" + v + "' would be ignored: "
                         "each case runs at its speed of targets.speeds");
      for (const auto& p : spec.parameters)
        if (p.key == k)
          throw InputError(input_location(spec.file, 0, where) + ": '" + k + "=" + v + "' conflicts with the fit: '" +
                           k + "' is fitted (line " + std::to_string(p.line) + "), and " +
                           (fitted_wins ? "the fitted value replaces this override"
                                        : "this override would replace the fitted value on every cold start"));
    }
  };
  // The initial bed is replaced by the earlier solution on a warm start: a key that only sets
  // the initial state would be ignored by every warm-started case.
  if (spec.warm_starts)
    for (size_t i = 0; i < spec.parameters.size(); ++i) {
      const std::string& k = spec.parameters[i].key;
      if (k == "drum.fill_fraction" || k == "particles.alpha_init")
        throw InputError(input_location(spec.file, spec.parameters[i].line, "parameter[" + std::to_string(i) + "].key") +
                         ": '" + k + "' sets the initial bed, which a warm start replaces by an earlier solution, so "
                         "warm-started cases would ignore it (allowed: [fidelity] warm_starts = false to fit it)");
    }
  check(spec.model_overrides, "model.overrides (or --set)", true);
  check(spec.fidelity.overrides, "fidelity.overrides", true);
  check(spec.fidelity.cold_overrides, "fidelity.cold_overrides", false);
}

/// The fit's staging folder beside `out` (common/output_folder.hpp), with the option named in
/// the message of an error (an InputError: exit 2).
std::unique_ptr<StagedFolder> stage_out_dir(const std::string& out) {
  try {
    return std::make_unique<StagedFolder>(
        out, "fit",
        std::vector<std::string>{"fit.json", "history.csv", "compare.json", "cross_validation.json", "failure.json"});
  } catch (const std::runtime_error& e) {
    throw InputError(std::string("--out: ") + e.what());
  }
}

/// Commits a failure record (failure.json, with every file written so far, e.g. the live
/// history) in place of the earlier folder, then lets the error go on.
void commit_failure(StagedFolder& stage, const std::string& reason) {
  if (stage.committed()) return;  // the outputs of a failed fit are already in place
  try {
    nlohmann::json j{{"status", "failed"}, {"command", "fit"}, {"reason", reason}};
    write_text_atomically((fs::path(stage.path()) / "failure.json").string(), j.dump(1) + "\n");
    stage.commit("failed", reason);
  } catch (const std::exception& e) {
    std::cerr << "drumcal: warning: cannot write the failure record: " << e.what() << "\n";
  }
}

void print_header(const inv::FitSpec& spec, const inv::Targets& targets, const ForwardModel& model) {
  std::cout << "drumcal fit " << spec.file << "\n"
            << "  model     " << model.name()
            << (spec.base_scene.empty() ? "" : "  (base scene " + spec.base_scene + ")") << "\n"
            << "  targets   " << targets.file
            << (targets.provenance.label.empty() ? "" : "  [" + targets.provenance.label + "]")
            << "  (" << targets.checksums_verified << " file checksum(s) verified)"
            << "\n  speeds   ";
  for (double s : spec.speeds) std::cout << " " << s;
  std::cout << " rpm;  parameters:";
  for (const auto& p : spec.parameters)
    std::cout << " " << p.key << (p.per_speed ? "(per speed)" : "(shared)");
  std::cout << "\n  fidelity  " << spec.fidelity.name;
  for (const auto& [k, v] : spec.fidelity.overrides) std::cout << " " << k << "=" << v;
  if (!spec.fidelity.cold_overrides.empty()) {
    std::cout << "; cold starts:";
    for (const auto& [k, v] : spec.fidelity.cold_overrides) std::cout << " " << k << "=" << v;
  }
  std::cout << "\n  threads   " << spec.threads << ";  max evaluations "
            << spec.optimizer.max_evaluations
            << (spec.optimizer.max_wall_time_s > 0
                    ? ";  wall-time budget " + format_double(spec.optimizer.max_wall_time_s) + " s"
                    : std::string())
            << "  (Ctrl-C stops at the best point so far)" << std::endl;
}

/// --cross-validate: the leave-one-speed-out folds, each fit's outputs in DIR/loso_<rpm>rpm/,
/// the table in DIR/cross_validation.{csv,json}; `out` is where they are written (the staging
/// folder), `shown` the folder named in the messages.
void run_cross_validation_folds(const inv::FitSpec& spec, const inv::Targets& targets,
                                const ForwardModel& model, const inv::FitRunOptions& ro,
                                const std::string& out, const std::string& shown,
                                std::vector<std::string>* warnings) {
  const auto cv = inv::run_cross_validation(spec, targets, model, ro, [&](const inv::FoldResult& f) {
    inv::FitSpec sub = spec;
    sub.speeds = f.fitted_on;
    const std::string dir = (fs::path(out) / ("loso_" + format_double(f.rpm_left_out) + "rpm")).string();
    inv::write_fit_outputs(dir, f.fit, sub, targets, warnings);
    std::cout << "  left out " << format_double(f.rpm_left_out) << " rpm: fit " << f.fit.status
              << ", misfit " << format_double(f.fit.misfit) << "; predicted angle "
              << (f.predicted ? format_double(f.angle_predicted_deg) + " deg (error " +
                                    format_double(f.angle_error_deg) + ")"
                              : "failed: " + f.reason)
              << std::endl;
  });
  write_text_atomically((fs::path(out) / "cross_validation.csv").string(), inv::cross_validation_csv(cv));
  write_text_atomically((fs::path(out) / "cross_validation.json").string(), inv::cross_validation_json(cv, spec));
  std::cout << inv::cross_validation_table(cv);
  for (const auto& w : *warnings) std::cerr << "drumcal: warning: " << w << "\n";
  std::cout << "\n  wrote " << shown << "/cross_validation.csv, cross_validation.json and one folder per "
            << "speed left out (loso_<rpm>rpm)" << std::endl;
}

/// The fit; `stage` is set once the staging folder exists, so that the caller can leave a
/// failure record in it when an error ends the fit.
void run(const FitCli& cli, std::unique_ptr<StagedFolder>& stage) {
  inv::FitSpec spec = inv::load_fit_spec(cli.spec);
  for (const auto& kv : cli.sets) spec.model_overrides.push_back(inv::split_override(kv, "--set"));
  if (cli.threads > 0) spec.threads = cli.threads;
  if (cli.max_evaluations > 0) spec.optimizer.max_evaluations = cli.max_evaluations;
  if (cli.max_wall_time_s > 0) spec.optimizer.max_wall_time_s = cli.max_wall_time_s;
  if (!cli.derivatives.empty()) spec.optimizer.derivatives = cli.derivatives;
  if (!cli.optimizer.empty()) {
    try {
      spec.optimizer.name = inv::canonical_optimizer_name(cli.optimizer);
    } catch (const std::invalid_argument& e) {
      throw InputError(std::string("--optimizer: ") + e.what());
    }
  }
  const inv::Targets targets = inv::load_targets(spec.targets_file);
  for (const auto& w : targets.warnings) std::cerr << "drumcal: warning: " << w << "\n";
  for (double rpm : spec.speeds)
    targets.at(rpm, input_location(spec.file, 0, "targets.speeds"));  // validate before work
  if (spec.model == "drum")
    for (double rpm : spec.speeds)
      if (const KeyInfo* k = find_key("operation.rpm"); !k->in_range(rpm))
        throw InputError(input_location(spec.file, 0, "targets.speeds") + ": " + format_double(rpm) +
                         " rpm is outside the allowed range of 'operation.rpm' " + k->range_text());
  auto model = build_model(spec);
  validate_parameters(spec, *model);
  validate_overrides(spec);
  if (spec.model == "drum")
    validate_drum_fidelity(spec.base_scene, spec.model_overrides, spec.fidelity, spec.file);
  if (cli.cross_validate) {
    if (cli.compare) throw InputError("--cross-validate: cannot be combined with --compare");
    inv::check_cross_validation(spec);
  }
  {
    // The residuals are built from the targets and the weights (inverse/engine.hpp); their
    // errors are input errors too, found before the output folder is made.
    const inv::ParameterSpace space(spec);
    const inv::Engine residual_check(*model, spec.fidelity, targets, spec, space, 1);
  }
  const std::string out =
      cli.out.empty() ? (fs::path("out") / "fit" / fs::path(cli.spec).stem()).string() : cli.out;
  std::vector<std::string> names;  // --compare: checked before anything is created
  if (cli.compare) {
    std::stringstream ss(cli.optimizers);
    std::string n;
    while (std::getline(ss, n, ',')) {
      if (n.empty()) continue;
      try {
        names.push_back(inv::canonical_optimizer_name(n));
      } catch (const std::invalid_argument& e) {
        throw InputError(std::string("--optimizers: ") + e.what());
      }
    }
    if (names.empty()) throw InputError("--optimizers: give at least one optimizer");
  }
  // After every input check: a bad input creates no folder. The outputs go to a staging folder
  // that replaces `out` as a whole at the end (the live history lives there meanwhile).
  stage = stage_out_dir(out);
  const std::string work = stage->path();
  print_header(spec, targets, *model);
  if (!cli.cross_validate)
    std::cout << "  live      " << (fs::path(work) / (cli.compare ? "<optimizer>" : "") / "history.live.csv").string()
              << "  (" << out << "/ is replaced as a whole when the fit ends)" << std::endl;

  inv::FitRunOptions ro;
  ro.progress = !cli.quiet;
  FitSignalGuard signals;
  ro.interrupt = &g_fit_signal;
  std::vector<std::string> warnings;
  if (cli.cross_validate) {
    run_cross_validation_folds(spec, targets, *model, ro, work, out, &warnings);
    stage->commit("ok", "cross_validation");
    return;
  }
  if (!cli.compare) {
    inv::LiveHistory live((fs::path(work) / "history.live.csv").string(), spec);
    ro.on_point = live.observer();
    const inv::FitResult r = inv::run_fit(spec, targets, *model, ro);
    inv::write_fit_outputs(work, r, spec, targets, &warnings);
    const bool scene_written = write_fitted_scene(work, r, spec, &warnings);
    live.remove();  // history.csv now holds the same rows
    stage->commit(r.status == "failed" ? "failed" : "ok", r.status == "failed" ? r.message : r.status);
    if (!r.observer_error.empty()) warnings.push_back("live history stopped: " + r.observer_error);
    std::cout << inv::brief_report(r, spec);
    for (const auto& w : warnings) std::cerr << "drumcal: warning: " << w << "\n";
    std::cout << "\n  wrote " << out << "/fit.json, history.csv"
              << (scene_written ? ", fitted.toml" : "") << " and PNGs" << std::endl;
    if (r.status == "failed")
      throw std::runtime_error("fit failed: " + r.message + " (see " + out + "/history.csv)");
    return;
  }

  std::vector<inv::CompareEntry> entries;
  for (const auto& n : names) {
    ro.optimizer = n;
    std::cout << "\n== " << n << " ==" << std::endl;
    const std::string dir = (fs::path(work) / n).string();
    ensure_writable_directory(dir);
    inv::LiveHistory live((fs::path(dir) / "history.live.csv").string(), spec);
    ro.on_point = live.observer();
    inv::CompareEntry e{n, inv::run_fit(spec, targets, *model, ro)};
    inv::FitSpec s = spec;
    s.optimizer.name = n;
    inv::write_fit_outputs(dir, e.result, s, targets, &warnings);
    write_fitted_scene(dir, e.result, s, &warnings);
    live.remove();
    if (!e.result.observer_error.empty())
      warnings.push_back(n + ": live history stopped: " + e.result.observer_error);
    const bool interrupted = g_fit_signal.load() != 0;
    std::cout << inv::brief_report(e.result, s);
    entries.push_back(std::move(e));
    if (interrupted) {
      std::cout << "  (interrupted: the optimizers after " << n << " are not run)\n";
      break;
    }
  }
  inv::write_compare_outputs(work, entries, spec, &warnings);
  stage->commit("ok", "compare");
  std::cout << "\noptimizer comparison (" << spec.file << "):\n" << inv::compare_table(entries);
  for (const auto& w : warnings) std::cerr << "drumcal: warning: " << w << "\n";
  std::cout << "\n  wrote " << out << "/compare.csv, compare.json, compare_curves.csv, compare.png, compare_points.png"
            << " and one folder per optimizer" << std::endl;
}

}  // namespace

void register_fit(CLI::App& app) {
  auto cli = std::make_shared<FitCli>();
  CLI::App* cmd = app.add_subcommand(
      "fit",
      "Fit parameters (scene keys, shared or per speed) to calibration targets with Ceres or "
      "NLopt; report values, standard deviations, correlations and poorly determined "
      "combinations.");
  cmd->add_option("FITSPEC", cli->spec, "fit specification (TOML), e.g. experiments/fits/case06.toml")
      ->required();
  cmd->add_option("--out", cli->out, "output folder (default out/fit/<FITSPEC stem>)");
  cmd->add_option("--optimizer", cli->optimizer,
                  "override [optimizer].name: ceres_lm, ceres_dogleg, bobyqa, cobyla, sbplx, "
                  "direct_l, crs2_lm, isres, mlsl_lds, slsqp, mma, lbfgs (gradient-based)");
  cmd->add_option("--derivatives", cli->derivatives,
                  "override [optimizer].derivatives: central (2n+1 points per Jacobian) or exact (the model's "
                  "derivatives: a coupled steady state's sensitivities)")
      ->check(CLI::IsMember({"central", "exact"}));
  cmd->add_option("--set", cli->sets,
                  "key=value override of the base scene (drum) or of an analytic test model's "
                  "fixed settings; repeatable")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_flag("--compare", cli->compare,
                "run the fit with each optimizer of --optimizers and compare them");
  cmd->add_option("--optimizers", cli->optimizers, "comma-separated list for --compare")
      ->capture_default_str();
  cmd->add_option("--threads", cli->threads, "override the spec's threads")->check(CLI::Range(1, 1024));
  cmd->add_option("--max-evaluations", cli->max_evaluations,
                  "override [optimizer].max_evaluations (parameter points)")
      ->check(CLI::Range(1, 100000000));
  cmd->add_option("--max-wall-time", cli->max_wall_time_s,
                  "override [optimizer].max_wall_time_s: end the optimiser runs after this many "
                  "seconds (the running evaluations finish first)")
      ->check(finite_number_above_zero());
  cmd->add_flag("--quiet", cli->quiet, "no progress line");
  cmd->add_flag("--cross-validate", cli->cross_validate,
                "leave-one-speed-out: fit on all speeds but one, predict the one left out, for "
                "each speed; writes DIR/cross_validation.{csv,json} (every parameter shared)");
  cmd->callback([cli] {
    std::unique_ptr<StagedFolder> stage;
    try {
      run(*cli, stage);
    } catch (const std::exception& e) {
      if (stage) commit_failure(*stage, e.what());
      throw;
    }
  });
}

}  // namespace drumcal::app
