#include "forward/drum_model.hpp"

#include <chrono>
#include <stdexcept>

#include "core/run_output.hpp"
#include "core/simulation.hpp"
#include "scene/scene_io.hpp"
#include "scene/schema.hpp"

namespace drumcal {

/// What a drum evaluation hands back for warm starts: the final field on its grid.
struct SolverState {
  double cell_size_m = 0;
  double radius_m = 0;
  FlowField field;
};

namespace {

/// The run's steady sensitivities in the CaseResult's layout.
OutputDerivatives derivatives_of(const RunResult& r, const CaseResult& out, const std::vector<std::string>& keys) {
  OutputDerivatives d;
  d.keys = keys;
  d.method = "steady sensitivities: dx/dp = -J^-1 dF/dp at the coupled steady state, outputs by the chain rule";
  if (!out.ok) {
    d.reason = "the evaluation failed";
    return d;
  }
  d.reason = derivatives_missing_reason(r);
  if (r.derivatives) {
    d.wall_time_s = r.derivatives->wall_time_s;
    d.key_status = r.derivatives->key_status;
  }
  if (!d.reason.empty()) return d;
  const CoupledSensitivities& cs = *r.derivatives;
  if (cs.profile.size() != out.profile.size()) {
    d.reason = "the sensitivities found " + std::to_string(cs.profile.size()) + " valid profile samples, the run " +
               std::to_string(out.profile.size());
    return d;
  }
  d.angle_of_repose_deg = cs.angle.d;
  d.active_layer_thickness_m = cs.active_layer.d;
  for (const OutputDerivative& p : cs.profile) d.profile.push_back(p.d);
  for (const OutputDerivative* o : {&cs.angle, &cs.active_layer})
    if (o->kink) d.kinks.push_back(o->name + ": " + o->note);
  for (const OutputDerivative& p : cs.profile)
    if (p.kink) d.kinks.push_back(p.name + ": " + p.note);
  d.ok = true;
  return d;
}

class DrumModel final : public ForwardModel {
 public:
  explicit DrumModel(Scene base) : base_(std::move(base)) {}

  CaseResult evaluate_case(const Case& c, const Fidelity& f) const override {
    const auto t0 = std::chrono::steady_clock::now();
    CaseResult out;
    out.rpm = c.rpm;
    Scene s = base_;
    for (const auto& [k, v] : f.overrides) apply_override(s, k, v, "fidelity '" + f.name + "'");
    apply_parameter(s, "operation.rpm", c.rpm, "case");
    for (const auto& [k, v] : c.parameters) apply_parameter(s, k, v, "parameter point");
    RunOptions ro;
    ro.derivative_keys = c.derivative_keys;
    ro.coupled_fallback = f.coupled_fallback;
    if (c.warm_start && c.warm_start->cell_size_m == s.numerics.cell_size_m &&
        c.warm_start->radius_m == s.drum.radius())
      ro.initial = &c.warm_start->field;
    else
      for (const auto& [k, v] : f.cold_overrides)
        apply_override(s, k, v, "fidelity '" + f.name + "' (cold start)");
    validate_scene(s, "forward model");
    const RunResult r = run_transient(s, ro);
    out.ok = r.ok && r.diagnostics.surface.ok;
    out.mode = r.mode;
    out.mode_reason = r.mode_reason;
    out.steadiness = r.steady_note;
    out.reason = !r.ok ? r.reason : (r.diagnostics.surface.ok ? "" : r.diagnostics.reason);
    out.steps = r.steps;
    out.cells = r.cells;
    if (out.ok) {
      out.angle_of_repose_deg = r.diagnostics.surface.angle_deg;
      out.active_layer_thickness_m = r.diagnostics.active_layer.ok ? r.diagnostics.active_layer.thickness_m : 0.0;
      for (const auto& p : r.diagnostics.profile)
        if (p.valid) out.profile.push_back({p.r_over_R, p.u_t});
      out.extra["mass_error_rel"] = r.mass_error_rel;
      auto st = std::make_shared<SolverState>();
      st->cell_size_m = s.numerics.cell_size_m;
      st->radius_m = s.drum.radius();
      st->field = r.last;
      out.state = st;
    }
    if (!c.derivative_keys.empty()) out.derivatives = derivatives_of(r, out, c.derivative_keys);
    out.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!c.output_dir.empty()) write_run_outputs(c.output_dir, s, r);
    return out;
  }

  std::vector<std::string> parameter_keys() const override {
    std::vector<std::string> keys;
    for (const auto& k : scene_keys()) keys.push_back(k.path);
    return keys;
  }
  std::string name() const override { return "drum"; }

 private:
  Scene base_;
};

}  // namespace

std::unique_ptr<ForwardModel> make_drum_model(
    const std::string& scene_file, const std::vector<std::pair<std::string, std::string>>& overrides) {
  std::vector<std::string> sets;
  for (const auto& [k, v] : overrides) sets.push_back(k + "=" + v);
  return std::make_unique<DrumModel>(load_scene(scene_file, sets));
}

void validate_drum_fidelity(const std::string& scene_file,
                            const std::vector<std::pair<std::string, std::string>>& overrides,
                            const Fidelity& fidelity, const std::string& spec_file) {
  if (fidelity.overrides.empty() && fidelity.cold_overrides.empty()) return;
  std::vector<std::string> sets;
  for (const auto& [k, v] : overrides) sets.push_back(k + "=" + v);
  Scene scene = load_scene(scene_file, sets);
  const std::string source = spec_file + ": [fidelity] overrides";
  for (const auto& [k, v] : fidelity.overrides) apply_override(scene, k, v, source);
  validate_scene(scene, source);
  if (fidelity.cold_overrides.empty()) return;
  const std::string cold_source = spec_file + ": [fidelity] cold_overrides";
  for (const auto& [k, v] : fidelity.cold_overrides) apply_override(scene, k, v, cold_source);
  validate_scene(scene, cold_source);
}

}  // namespace drumcal
