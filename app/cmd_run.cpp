/// drumcal run SCENE [--set key=value]... [--out DIR]: one forward run of the two-fluid model.
#include <filesystem>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "core/run_output.hpp"
#include "core/simulation.hpp"
#include "common/output_folder.hpp"
#include "common/input_error.hpp"
#include "common/number_format.hpp"
#include "scene/scene_io.hpp"
#include "scene/schema.hpp"

namespace drumcal::app {

namespace {
/// The derivatives of the angle and the active layer, one line per key.
void print_derivatives(std::ostream& os, const CoupledSensitivities& d) {
  if (!d.ok) {
    os << "derivatives: not available (" << d.reason << ")\n";
    return;
  }
  os << "derivatives (" << format_significant(d.wall_time_s, 3) << " s; per unit of each key):\n";
  for (size_t j = 0; j < d.keys.size(); ++j)
    os << "  " << d.keys[j] << ": d angle " << format_significant(d.angle.d[j], 6) << " deg, d active layer "
       << format_significant(d.active_layer.d[j], 6) << " m" << (d.key_status[j] == "ok" ? "" : " (" + d.key_status[j] + ")")
       << "\n";
  if (d.kinks > 0) os << "  " << d.kinks << " output(s) at a kink: see result.json\n";
}
}  // namespace

void register_run(CLI::App& app) {
  struct Opts {
    std::string scene, out, from;
    std::vector<std::string> sets, derivatives;
    bool quiet = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* cmd = app.add_subcommand(
      "run",
      "Run the two-fluid KTGF drum model on a scene (transient, time-averaged over the last\n"
      "N revolutions) and write DIR/result.json, profile.csv, VTK fields and PNG pictures.");
  cmd->add_option("scene", o->scene, "scene file (TOML)")->required();  // load_scene reports a missing file
  cmd->add_option("--set", o->sets, "override a scene key: --set models.friction.k_lo=0.4 (repeatable)");
  cmd->add_option("--out", o->out, "output folder (default: out/<scene stem>)");
  cmd->add_flag("--quiet", o->quiet, "no progress line");
  cmd->add_option("--from", o->from,
                  "warm start from the last field of an earlier run (DIR/state.json, same grid)");
  cmd->add_option("--derivatives", o->derivatives,
                  "scene keys whose output derivatives to compute at the steady state (coupled steady mode:\n"
                  "numerics.mode=steady, numerics.step=coupled); repeatable or comma-separated; written to\n"
                  "result.json \"derivatives\"")
      ->delimiter(',');
  cmd->callback([o] {
    Scene scene = load_scene(o->scene, o->sets);  // InputError on bad input, before anything runs
    for (const std::string& k : o->derivatives) {
      const KeyInfo* ki = find_key(k);
      if (!ki) throw InputError("--derivatives: '" + k + "' is not a scene key (" + key_hint(k) + ")");
      if (ki->type != KeyType::kFloat)
        throw InputError("--derivatives: '" + k + "' is of type " + ki->type_name() + "; derivatives need a float key");
    }
    const std::string out =
        o->out.empty() ? "out/" + std::filesystem::path(o->scene).stem().string() : o->out;
    FlowField initial;
    if (!o->from.empty()) initial = read_state(o->from, scene);  // InputError before any output
    try {
      check_output_folder(out, run_output_files());  // before the run: outputs are staged beside it
    } catch (const std::runtime_error& e) {
      throw InputError(std::string("--out: ") + e.what());
    }
    RunOptions ro;
    ro.progress = !o->quiet;
    if (!o->from.empty()) ro.initial = &initial;
    ro.derivative_keys = o->derivatives;
    RunResult r = run_transient(scene, ro);
    if (!o->derivatives.empty() && !r.derivatives) {  // say in result.json why there are none
      auto none = std::make_shared<CoupledSensitivities>();
      none->keys = o->derivatives;
      none->reason = derivatives_missing_reason(r);
      r.derivatives = none;
    }
    write_run_outputs(out, scene, r);
    if (!r.ok) {
      std::cerr << "drumcal run: failed: " << r.reason << "\n";
      throw CLI::RuntimeError(3);
    }
    std::cout << "angle of repose: "
              << (r.diagnostics.surface.ok ? std::to_string(r.diagnostics.surface.angle_deg) + " deg"
                                           : "not found (" + r.diagnostics.reason + ")")
              << "\nactive layer: "
              << (r.diagnostics.active_layer.ok ? std::to_string(r.diagnostics.active_layer.thickness_m) + " m"
                                                : "not found")
              << "\nmass error (relative): " << r.mass_error_rel << "\nwall time: " << r.wall_time_s
              << " s, steps " << r.steps << ", cells " << r.cells << "\n";
    if (r.derivatives) print_derivatives(std::cout, *r.derivatives);
    std::cout << "results in " << out << "/\n";
  });
}

}  // namespace drumcal::app
