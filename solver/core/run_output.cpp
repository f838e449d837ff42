#include "core/run_output.hpp"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <fstream>
#include <sstream>

#include "common/provenance.hpp"
#include "common/sha256.hpp"
#include "common/input_error.hpp"

#include "common/atomic_file.hpp"
#include "common/output_folder.hpp"
#include "output/plots.hpp"
#include "output/vtk_writer.hpp"
#include "scene/scene_io.hpp"

namespace drumcal {

namespace {
double finite_or_zero(double v) { return std::isfinite(v) ? v : 0.0; }
nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

/// The steady sensitivities: per output, d output / d key (file units of the key), null where
/// there is none.
nlohmann::json derivatives_json(const CoupledSensitivities& d) {
  nlohmann::json j;
  j["ok"] = d.ok;
  if (!d.ok) j["reason"] = d.reason;
  j["method"] = "steady sensitivities: dx/dp = -J^-1 dF/dp (dF/dp and J by central differences of the coupled "
                "residual), outputs by directional differences of the diagnostics along dx/dp";
  j["keys"] = d.keys;
  j["linearisation"] = d.linearisation;
  j["key_status"] = d.key_status;
  j["key_step"] = d.key_step;
  auto row = [](const OutputDerivative& o) {
    nlohmann::json e = {{"name", o.name}, {"d_by_key", nlohmann::json::array()}, {"kink", o.kink}};
    for (double v : o.d) e["d_by_key"].push_back(number_or_null(v));
    if (!o.note.empty()) e["note"] = o.note;
    return e;
  };
  if (d.ok) {
    j["angle_of_repose_deg"] = row(d.angle);
    j["active_layer_thickness_m"] = row(d.active_layer);
    nlohmann::json prof = nlohmann::json::array();
    for (size_t i = 0; i < d.profile.size(); ++i) {
      nlohmann::json e = row(d.profile[i]);
      e["r_over_R"] = d.profile_r_over_R[i];
      prof.push_back(e);
    }
    j["profile_u_t"] = prof;
    j["outputs_with_a_kink"] = d.kinks;
  }
  j["time_s"] = {{"total", d.wall_time_s}, {"dF_dp", d.dF_dp_s}, {"jacobian", d.jacobian_s},
                 {"factorisation", d.factorisation_s}, {"solves", d.solve_s}, {"diagnostics", d.diagnostics_s},
                 {"setup", d.setup_s}, {"lattice_resampler_once_per_grid_and_process", d.resampler_s}};
  return j;
}
}  // namespace

std::string result_json(const Scene& scene, const RunResult& r) {
  nlohmann::json j;
  j["status"] = r.ok ? "ok" : "failed";
  if (!r.ok) j["reason"] = r.reason;
  else if (!r.diagnostics.ok) j["diagnostics_reason"] = r.diagnostics.reason;
  j["mode"] = r.mode;
  if (!r.mode_reason.empty()) j["mode_reason"] = r.mode_reason;
  if (r.steady_map_evaluations > 0) {
    j["steady_map_evaluations"] = r.steady_map_evaluations;
    j["steady_residual"] = r.steady_residual;
    // how the steady solve went: a stall (flat history), a floor, or a divergence reads off it
    j["steady_method"] = r.steady_method;
    j["steady_spinup_steps"] = r.steady_spinup_steps;
    j["steady_residual_history"] = r.steady_residual_history;
  }
  if (r.coupled.attempted) {
    const CoupledStepReport& c = r.coupled;
    j["coupled_step"] = {{"converged", c.converged}, {"route", c.route}, {"newton_iterations", c.newton_iterations},
                         {"jacobian_evaluations", c.jacobian_evaluations},
                         {"continuation_steps", c.continuation_steps}, {"march_steps", c.march_steps},
                         {"scaled_residual", std::isfinite(c.scaled_residual) ? nlohmann::json(c.scaled_residual) : nlohmann::json()}, {"jacobian_s", c.jacobian_s},
                         {"factorisation_s", c.factorisation_s}, {"wall_time_s", c.wall_time_s},
                         {"gas_phase", "left out by the coupled step"}};
    if (!c.reason.empty()) j["coupled_step"]["reason"] = c.reason;
  }
  if (!r.steady_note.empty()) j["steadiness"] = r.steady_note;
  if (r.derivatives) j["derivatives"] = derivatives_json(*r.derivatives);
  j["scene"] = scene.source_file;
  j["rpm"] = scene.operation.rpm;
  const bool have = r.ok && r.diagnostics.surface.ok;
  j["angle_of_repose_deg"] = have ? nlohmann::json(r.diagnostics.surface.angle_deg) : nlohmann::json();
  j["active_layer_thickness_m"] = (r.ok && r.diagnostics.active_layer.ok)
                                      ? nlohmann::json(r.diagnostics.active_layer.thickness_m)
                                      : nlohmann::json();
  nlohmann::json prof = nlohmann::json::array();
  if (r.ok)
    for (const auto& p : r.diagnostics.profile)
      prof.push_back({{"r_over_R", p.r_over_R}, {"u_t", finite_or_zero(p.u_t)}, {"valid", p.valid},
                      {"alpha_s", finite_or_zero(p.alpha)}});
  j["profile"] = prof;
  j["angle_history_deg"] = r.angle_history_deg;
  j["mass_error_rel"] = r.mass_error_rel;
  j["wall_time_s"] = r.wall_time_s;
  j["cells"] = r.cells;
  j["steps"] = r.steps;
  j["rejected_steps"] = r.rejected_steps;
  j["picard_iterations"] = r.picard_iterations;
  j["simulated_time_s"] = r.simulated_time_s;
  j["averaged_time_s"] = r.averaged_time_s;
  j["alpha_min"] = r.alpha_min;
  j["alpha_max"] = r.alpha_max;
  j["speed_max_m_s"] = r.speed_max;
  const auto& t = r.phase_times;
  j["phase_times_s"] = {{"closures", t.closures}, {"assembly", t.assembly},
                        {"factorisation", t.factorisation}, {"solve", t.solve}, {"theta", t.theta},
                        {"momentum", t.momentum}, {"pressure", t.pressure}, {"alpha", t.alpha}};
  // the resolved scene (every key, --set and base files applied) identifies the run's input
  j["provenance"] = provenance_json({{"scene_sha256", sha256_hex(scene_to_toml(scene))}});
  return j.dump(1);
}

std::string state_json(const Scene& scene, const RunResult& r) {
  nlohmann::json j;
  j["format"] = "drumcal-state-1";
  j["radius_m"] = scene.drum.radius();
  j["cell_size_m"] = scene.numerics.cell_size_m;
  j["cells"] = r.last.size();
  j["time_s"] = r.simulated_time_s;
  const FlowField& f = r.last;
  auto vec = [](const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); };
  j["fields"] = {{"alpha_s", vec(f.alpha_s)}, {"us_x", vec(f.us_x)}, {"us_y", vec(f.us_y)}, {"ug_x", vec(f.ug_x)},
                 {"ug_y", vec(f.ug_y)}, {"p", vec(f.p)}, {"theta", vec(f.theta)}};
  return j.dump();
}

FlowField read_state(const std::string& dir, const Scene& scene) {
  const std::string path = dir + "/state.json";
  // Only a complete, successful `drumcal run` folder holds a state to start from.
  Manifest m;
  try {
    m = read_manifest(dir);
  } catch (const std::exception& e) {
    throw InputError(std::string("--from: ") + e.what());
  }
  if (!m.present)
    throw InputError("--from " + dir + ": no " + kManifestName +
                     ": not a complete `drumcal run` output folder (a run killed while writing, or written by an "
                     "older drumcal); rerun it, or start cold without --from");
  if (m.command != "run")
    throw InputError("--from " + dir + ": this folder holds a `drumcal " + m.command +
                     "` output, not a `drumcal run` output");
  if (m.status != "ok")
    throw InputError("--from " + dir + ": the run in this folder has status '" + m.status + "'" +
                     (m.reason.empty() ? "" : " (" + m.reason + ")") +
                     " and left no state to start from; start cold without --from");
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot read the warm-start state (written by `drumcal run` into its --out folder)");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw InputError(path + ": not a drumcal state file (" + e.what() + ")");
  }
  if (j.value("format", "") != "drumcal-state-1")
    throw InputError(path + ": key format: expected \"drumcal-state-1\"");
  const double cs = j.value("cell_size_m", 0.0), rad = j.value("radius_m", 0.0);
  if (std::abs(cs - scene.numerics.cell_size_m) > 1e-12 || std::abs(rad - scene.drum.radius()) > 1e-12)
    throw InputError(path + ": the state is on another grid (cell_size_m " + std::to_string(cs) + ", radius_m " +
                     std::to_string(rad) + "; the scene has numerics.cell_size_m " +
                     std::to_string(scene.numerics.cell_size_m) + ", radius " + std::to_string(scene.drum.radius()) + ")");
  const int n = j.value("cells", 0);
  FlowField f;
  f.resize(n);
  auto get = [&](const char* key, Eigen::VectorXd& v) {
    const auto& a = j["fields"][key];
    if (!a.is_array() || static_cast<int>(a.size()) != n)
      throw InputError(path + ": key fields." + key + ": expected " + std::to_string(n) + " values");
    for (int c = 0; c < n; ++c) v[c] = a[c].get<double>();
  };
  get("alpha_s", f.alpha_s);
  get("us_x", f.us_x);
  get("us_y", f.us_y);
  get("ug_x", f.ug_x);
  get("ug_y", f.ug_y);
  get("p", f.p);
  get("theta", f.theta);
  return f;
}

const std::vector<std::string>& run_output_files() {
  static const std::vector<std::string> files{"result.json", "state.json", "scene.resolved.toml"};
  return files;
}

namespace {

void write_run_files(const std::string& dir, const Scene& scene, const RunResult& r) {
  write_text_atomically(dir + "/result.json", result_json(scene, r) + "\n");
  write_text_atomically(dir + "/scene.resolved.toml", scene_to_toml(scene));
  if (!r.ok || r.last.size() == 0) return;
  write_text_atomically(dir + "/state.json", state_json(scene, r) + "\n");
  if (scene.outputs.csv) {
    std::ostringstream o;
    o << "r_over_R,r_m,u_t_m_s,alpha_s,valid\n";
    for (const auto& p : r.diagnostics.profile) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "%.6f,%.6f,%.6g,%.6g,%d\n", p.r_over_R, p.r_m, finite_or_zero(p.u_t),
                    finite_or_zero(p.alpha), p.valid ? 1 : 0);
      o << buf;
    }
    write_text_atomically(dir + "/profile.csv", o.str());
  }
  const DrumMesh mesh = DrumMesh::build(scene.drum.radius(), scene.numerics.cell_size_m);
  if (scene.outputs.vtk) {
    write_vtu(dir + "/field_last.vtu", mesh, r.last, r.simulated_time_s);
    write_vtu(dir + "/field_average.vtu", mesh, r.average, r.simulated_time_s);
  }
  if (scene.outputs.png) {
    FlowPlotOptions fo;
    char title[200];
    std::snprintf(title, sizeof title, "%s, %.0f rpm, time average", scene.title.empty() ? "drum" : scene.title.c_str(),
                  scene.operation.rpm);
    fo.title = title;
    fo.colour_max = scene.particles.alpha_max;
    plot_flow_pattern(dir, "flow_pattern", mesh, r.average.alpha_s, r.average.us_x, r.average.us_y,
                      r.diagnostics, fo);
    plot_profiles(dir, "profile", profile_series(r.diagnostics, "drumcal"), scene.operation.omega(),
                  scene.drum.radius(), title);
  }
}

}  // namespace

void write_run_outputs(const std::string& dir, const Scene& scene, const RunResult& r) {
  StagedFolder stage(dir, "run", run_output_files());
  write_run_files(stage.path(), scene, r);
  stage.commit(r.ok ? "ok" : "failed", r.ok ? "" : r.reason);
}

}  // namespace drumcal
