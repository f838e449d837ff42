/// \file cmd_fidelity.cpp
/// `drumcal fidelity SCENE [--set key=value]... [--rpm R] [--reference DIR]
///  [--rung "NAME: key=value, key=value"]... [--out DIR] [--jobs N] [--resume] [--noise KEY[=REL]] [--quiet]`
///
/// The fidelity ladder (fidelity/ladder.hpp): runs the reference (the scene as it is, or
/// an existing `drumcal run` folder) and each rung (the scene plus the rung's overrides) as
/// `drumcal run` does, up to N at a time, and writes DIR/ladder.csv, ladder.json and ladder.png:
/// angle error, profile RMS and active layer error against wall time, with the Pareto front.
#include <CLI/CLI.hpp>

#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "fidelity/ladder.hpp"
#include "common/input_error.hpp"

namespace drumcal::app {

void register_fidelity(CLI::App& app) {
  struct Opts {
    std::string scene, reference, out = "out/fidelity", noise;
    std::vector<std::string> sets, rungs;
    double rpm = 0.0;
    int jobs = 1;
    bool quiet = false, resume = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* cmd = app.add_subcommand(
      "fidelity",
      "Fidelity ladder: error of cheaper and dearer configurations of a scene (angle of repose,\n"
      "velocity profile, active layer) against a reference run, against wall time, with the\n"
      "Pareto front; writes DIR/ladder.csv, ladder.json, ladder.png and each run in DIR/runs/.");
  cmd->add_option("scene", o->scene, "scene file (TOML)")->required();
  cmd->add_option("--set", o->sets, "override a scene key in every run (repeatable)");
  CLI::Option* rpm = cmd->add_option("--rpm", o->rpm, "drum speed of every run (= --set operation.rpm=R)");
  cmd->add_option("--reference", o->reference,
                  "an existing `drumcal run` folder (its result.json) as the reference; default: run the "
                  "scene as it is (its grid, revolutions and averaging window)");
  cmd->add_option("--rung", o->rungs,
                  "a rung \"NAME: key=value, key=value\" (repeatable); given, the rungs replace the "
                  "default ladder (10/7.5/5/2.5 mm, auto-steady or fixed revolutions, Theta "
                  "transport, steady mode)");
  cmd->add_option("--out", o->out, "output folder (default: out/fidelity)");
  cmd->add_option("--jobs", o->jobs, "runs at a time (threads)")->check(finite_number_above_zero());
  cmd->add_option("--noise", o->noise,
                  "noise probe KEY[=REL]: repeat every run with the float scene key KEY multiplied by "
                  "(1 + REL) (default REL 1e-9) and report how far the outputs move (noise_angle_deg, "
                  "noise_profile_rms_m_s)");
  cmd->add_flag("--quiet", o->quiet, "no progress line");
  cmd->add_flag("--resume", o->resume,
                "reuse the finished runs of an earlier ladder in DIR/runs/ whose resolved scene is the "
                "same (their wall time is kept)");
  cmd->callback([o, rpm] {
    LadderSpec spec;
    spec.scene_file = o->scene;
    spec.sets = o->sets;
    if (*rpm) {
      std::ostringstream v;
      v.precision(17);
      v << o->rpm;
      spec.sets.push_back("operation.rpm=" + v.str());
    }
    if (o->rungs.empty()) {
      spec.rungs = default_ladder();
    } else {
      for (const auto& text : o->rungs) spec.rungs.push_back(parse_rung(text));  // InputError
    }
    spec.reference_dir = o->reference;
    spec.out_dir = o->out;
    spec.jobs = o->jobs;
    spec.progress = !o->quiet;
    spec.resume = o->resume;
    if (!o->noise.empty()) {
      const auto eq = o->noise.find('=');
      spec.noise_key = o->noise.substr(0, eq);
      if (eq != std::string::npos) {
        const std::string v = o->noise.substr(eq + 1);
        try {
          size_t used = 0;
          spec.noise_rel = std::stod(v, &used);
          if (used != v.size()) throw std::invalid_argument(v);
        } catch (const std::exception&) {
          throw InputError("--noise " + o->noise + ": REL must be a number in [0, 0.5]");
        }
      }
    }
    const Ladder lad = run_fidelity_ladder(spec);  // InputError before anything runs
    write_ladder_outputs(spec.out_dir, lad);
    std::cout << "reference: " << lad.reference_source;
    if (lad.reference.angle_deg()) std::cout << ", angle of repose " << *lad.reference.angle_deg() << " deg";
    std::cout << ", wall time " << lad.reference.run.wall_time_s << " s\n\n"
              << ladder_markdown(lad) << "\nladder wall time " << lad.wall_time_s << " s; results in "
              << spec.out_dir << "/ladder.{csv,json,png}\n";
    if (lad.reference.status != "ok" || !lad.reference.angle_deg()) {
      std::cerr << "drumcal fidelity: the reference run failed or found no angle of repose ("
                << lad.reference.reason << "): no errors in the table\n";
      throw CLI::RuntimeError(3);
    }
  });
}

}  // namespace drumcal::app
