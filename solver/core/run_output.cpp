#include "core/run_output.hpp"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>

#include "output/atomic_file.hpp"
#include "output/plots.hpp"
#include "output/vtk_writer.hpp"
#include "scene/scene_io.hpp"

namespace drumcal {

namespace {
double finite_or_zero(double v) { return std::isfinite(v) ? v : 0.0; }
}  // namespace

std::string result_json(const Scene& scene, const RunResult& r) {
  nlohmann::json j;
  j["status"] = r.ok ? "ok" : "failed";
  if (!r.ok) j["reason"] = r.reason;
  else if (!r.diagnostics.ok) j["diagnostics_reason"] = r.diagnostics.reason;
  j["mode"] = r.mode;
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
                        {"factorisation", t.factorisation}, {"solve", t.solve}, {"theta", t.theta}};
  return j.dump(1);
}

void write_run_outputs(const std::string& dir, const Scene& scene, const RunResult& r) {
  ensure_writable_directory(dir);
  write_text_atomically(dir + "/result.json", result_json(scene, r) + "\n");
  write_text_atomically(dir + "/scene.resolved.toml", scene_to_toml(scene));
  if (!r.ok || r.last.size() == 0) return;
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

}  // namespace drumcal
