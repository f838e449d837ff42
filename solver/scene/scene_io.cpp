/// Overrides by number, the speed-dependent table, cross-field validation and the TOML writer.
/// (The TOML reader and text overrides are in scene_toml.cpp, the only file that sees toml++.)
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "scene/scene_io.hpp"
#include "closures/frictional_viscosity.hpp"

namespace drumcal {
namespace {

void pin_key(Scene& scene, const std::string& key, const std::string& source) {
  for (auto& v : scene.speed_dependent.values)
    if (v.key == key) v.overridden = true;
  scene.key_origin[key] = source;
}

const KeyInfo& require_key(const std::string& key, const std::string& source) {
  const KeyInfo* k = find_key(key);
  if (!k)
    throw InputError(input_location(source, 0, key) + ": unknown key (" + key_hint(key) + ")");
  return *k;
}

std::string speeds_text(const std::vector<double>& rpm) {
  std::string s;
  for (double r : rpm) s += (s.empty() ? "" : ", ") + format_double(r);
  return s;
}

// Index of `rpm` in `speeds`, or -1. Speeds match to 1e-9 relative (they come from text).
int speed_index(const std::vector<double>& speeds, double rpm) {
  for (size_t i = 0; i < speeds.size(); ++i)
    if (std::fabs(speeds[i] - rpm) <= 1e-9 * std::max(1.0, std::fabs(rpm)))
      return static_cast<int>(i);
  return -1;
}

bool covers(const SpeedDependentTable& t, double rpm) {
  if (t.rpm.empty()) return true;
  return speed_table_value(t.rpm, t.rpm, rpm, t.linear).has_value();
}

// Why `rpm` is not covered by the table (the message after "KEY: ").
std::string not_covered_text(const SpeedDependentTable& t, double rpm) {
  if (!t.linear)
    return format_double(rpm) + " rpm is not one of the speeds of the [speed_dependent] table at " +
           t.origin + " (listed: " + speeds_text(t.rpm) +
           "; add interpolate = \"linear\" to the table to interpolate between them)";
  const auto mm = std::minmax_element(t.rpm.begin(), t.rpm.end());
  return format_double(rpm) + " rpm is outside the speeds of the [speed_dependent] table at " +
         t.origin + ", which interpolates linearly between its speeds and never extrapolates " +
         "(allowed: [" + format_double(*mm.first) + ", " + format_double(*mm.second) +
         "] rpm; listed: " + speeds_text(t.rpm) + ")";
}

}  // namespace

// Declared in scene_io.hpp; defined in scene_toml.cpp (it parses the text as a TOML value).
void apply_override_impl(Scene& scene, const KeyInfo& key, const std::string& value,
                         const std::string& source);

std::optional<double> speed_table_value(const std::vector<double>& speeds,
                                        const std::vector<double>& values, double rpm, bool linear) {
  if (speeds.size() != values.size() || speeds.empty()) return std::nullopt;
  const int i = speed_index(speeds, rpm);
  if (i >= 0) return values[static_cast<size_t>(i)];
  if (!linear) return std::nullopt;
  // The nearest listed speed below and above rpm; none on one side: outside the table.
  int lo = -1, hi = -1;
  for (size_t k = 0; k < speeds.size(); ++k) {
    if (speeds[k] < rpm && (lo < 0 || speeds[k] > speeds[static_cast<size_t>(lo)])) lo = static_cast<int>(k);
    if (speeds[k] > rpm && (hi < 0 || speeds[k] < speeds[static_cast<size_t>(hi)])) hi = static_cast<int>(k);
  }
  if (lo < 0 || hi < 0) return std::nullopt;
  const double r0 = speeds[static_cast<size_t>(lo)], r1 = speeds[static_cast<size_t>(hi)];
  const double w = (rpm - r0) / (r1 - r0);
  return (1.0 - w) * values[static_cast<size_t>(lo)] + w * values[static_cast<size_t>(hi)];
}

void apply_speed_dependent(Scene& scene) {
  const SpeedDependentTable& t = scene.speed_dependent;
  if (t.empty()) return;
  if (!covers(t, scene.operation.rpm)) {
    const auto it = scene.key_origin.find("operation.rpm");
    const std::string where = it == scene.key_origin.end() ? scene.source_file : it->second;
    throw InputError(input_location(where, 0, "operation.rpm") + ": " +
                     not_covered_text(t, scene.operation.rpm));
  }
  for (const auto& v : t.values) {
    if (v.overridden) continue;
    const KeyInfo* k = find_key(v.key);
    if (!k || k->type != KeyType::kFloat)
      throw InputError(input_location(v.origin, 0, "speed_dependent." + v.key) +
                       ": not a float scene key");
    if (v.values.size() != t.rpm.size())
      throw InputError(input_location(v.origin, 0, "speed_dependent." + v.key) + ": " +
                       std::to_string(v.values.size()) + " values for " +
                       std::to_string(t.rpm.size()) + " speeds (" + speeds_text(t.rpm) + ")");
    const double x = *speed_table_value(t.rpm, v.values, scene.operation.rpm, t.linear);
    assign_key(scene, *k, KeyValue::of_float(x), v.origin);
    scene.key_origin[v.key] = v.origin;
  }
}

void apply_override(Scene& scene, const std::string& key, const std::string& value,
                    const std::string& source) {
  const KeyInfo& k = require_key(key, source);
  apply_override_impl(scene, k, value, source);
  pin_key(scene, key, source);
  if (key == "operation.rpm") apply_speed_dependent(scene);
}

void apply_parameter(Scene& scene, const std::string& key, double value,
                     const std::string& source) {
  const KeyInfo& k = require_key(key, source);
  if (k.type != KeyType::kFloat && k.type != KeyType::kInt)
    throw InputError(input_location(source, 0, key) + ": a " + k.type_name() +
                     " key cannot take the number " + format_double(value) +
                     " (allowed: " + k.range_text() + ")");
  assign_key(scene, k, KeyValue::of_float(value), source);
  pin_key(scene, key, source);
  if (key == "operation.rpm") apply_speed_dependent(scene);
}

void apply_set(Scene& scene, const std::string& kv) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError("--set '" + kv + "': expected KEY=VALUE, e.g. --set models.friction.k_lo=0.4");
  auto trim = [](std::string s) {
    const auto a = s.find_first_not_of(" \t");
    const auto b = s.find_last_not_of(" \t");
    return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
  };
  const std::string key = trim(kv.substr(0, eq));
  const std::string value = trim(kv.substr(eq + 1));
  apply_override(scene, key, value, "--set " + key + "=" + value);
}

void validate_scene(const Scene& s, const std::string& source) {
  auto where = [&](const std::string& key) {
    const auto it = s.key_origin.find(key);
    std::string w = it != s.key_origin.end() ? it->second
                    : !source.empty()         ? source
                                              : s.source_file;
    return input_location(w, 0, key) + ": ";
  };
  const auto& p = s.particles;
  const auto& f = s.models.friction;
  const auto& n = s.numerics;
  const std::string amax = "particles.alpha_max = " + format_double(p.alpha_max);
  if (!(p.alpha_init < p.alpha_max))
    throw InputError(where("particles.alpha_init") + "alpha_init = " + format_double(p.alpha_init) +
                     " must be < " + amax + " (allowed: (0, alpha_max))");
  if (!(f.alpha_min < p.alpha_max))
    throw InputError(where("models.friction.alpha_min") + "alpha_min = " +
                     format_double(f.alpha_min) + " must be < " + amax +
                     " (allowed: (0, alpha_max))");
  if (!(f.alpha_split > 0.0 && f.alpha_split < p.alpha_max))
    throw InputError(where("models.friction.alpha_split") + "alpha_split = " +
                     format_double(f.alpha_split) + " must be in (0, alpha_max) with " + amax);
  if (!(n.regularisation.theta_max_m2s2 > n.regularisation.theta_min_m2s2))
    throw InputError(where("numerics.regularisation.theta_max_m2s2") + "theta_max_m2s2 = " +
                     format_double(n.regularisation.theta_max_m2s2) +
                     " must be > numerics.regularisation.theta_min_m2s2 = " +
                     format_double(n.regularisation.theta_min_m2s2));
  if (!(n.regularisation.plastic_onset < p.alpha_max))
    throw InputError(where("numerics.regularisation.plastic_onset") + "plastic_onset = " +
                     format_double(n.regularisation.plastic_onset) + " must be < " + amax +
                     " (allowed: (0, alpha_max))");
  if (f.model == "johnson_jackson" && !(n.regularisation.g0_alpha_ratio * p.alpha_max > f.alpha_min))
    throw InputError(where("numerics.regularisation.g0_alpha_ratio") +
                     "g0_alpha_ratio * alpha_max = " +
                     format_double(n.regularisation.g0_alpha_ratio * p.alpha_max) +
                     " must be > models.friction.alpha_min = " + format_double(f.alpha_min) +
                     " (the Eq. 23 regularisation starts there)");
  if (f.model == "mu_i") {
    if (!(f.mu_s < f.mu_2))
      throw InputError(where("models.friction.mu_2") + "mu_2 = " + format_double(f.mu_2) +
                       " must be > models.friction.mu_s = " + format_double(f.mu_s) +
                       " (allowed: (mu_s, inf))");
    if (n.regularisation.mu_i_barker_gray) {
      try {
        barker_gray_junction(f.mu_s, f.mu_2, f.I_0, n.regularisation.mu_i_barker_gray_alpha);
      } catch (const std::invalid_argument& e) {
        throw InputError(where("models.friction.mu_2") + e.what() +
                         " (allowed: a larger mu_2 - mu_s, or numerics.regularisation.mu_i_barker_gray = false)");
      }
    }
  }
  // A continuum of particles: many particle diameters across the drum.
  if (!(p.diameter_m <= 0.1 * s.drum.diameter_m * (1.0 + 1e-12)))
    throw InputError(where("particles.diameter_m") + "diameter_m = " + format_double(p.diameter_m) +
                     " m must be <= drum.diameter_m / 10 = " + format_double(0.1 * s.drum.diameter_m) +
                     " m (allowed: (0, drum.diameter_m / 10])");
  const double half_r = 0.5 * s.drum.radius();
  if (!(n.cell_size_m <= half_r && n.cell_size_m >= s.drum.radius() / 500.0))
    throw InputError(where("numerics.cell_size_m") + "cell_size_m = " +
                     format_double(n.cell_size_m) + " m must be in [drum radius / 500, drum radius / 2] = [" +
                     format_double(s.drum.radius() / 500.0) + ", " + format_double(half_r) + "] m");
  if (!(n.dt_s >= 1e-7))
    throw InputError(where("numerics.dt_s") + "dt_s = " + format_double(n.dt_s) + " s must be >= 1e-7 s");
  const double t_end = n.end_time_s > 0 ? n.end_time_s
                                        : n.revolutions * (std::abs(s.operation.rpm) > 0 ? 60.0 / std::abs(s.operation.rpm) : 1.0);
  if (!(t_end <= 1e5))
    throw InputError(where(n.end_time_s > 0 ? "numerics.end_time_s" : "numerics.revolutions") +
                     "the simulated time " + format_double(t_end) + " s must be <= 1e5 s");
  // A transient run takes at least one time step of dt_s, and its averaging window holds at
  // least one: a shorter run would report the initial state as its result.
  if (n.mode == "transient") {
    if (!(t_end >= n.dt_s))
      throw InputError(where(n.end_time_s > 0 ? "numerics.end_time_s" : "numerics.revolutions") +
                       "the simulated time " + format_double(t_end) + " s is shorter than one time step "
                       "numerics.dt_s = " + format_double(n.dt_s) + " s (allowed: at least one step)");
    const double period = std::abs(s.operation.rpm) > 0 ? 60.0 / std::abs(s.operation.rpm) : 0.0;
    if (period > 0 && !(n.average_revolutions * period >= n.dt_s))
      throw InputError(where("numerics.average_revolutions") + "the averaging window of " +
                       format_double(n.average_revolutions) + " revolutions = " +
                       format_double(n.average_revolutions * period) + " s holds no time step of numerics.dt_s = " +
                       format_double(n.dt_s) + " s (allowed: at least one step)");
  }
  // The coupled step (solver/coupled/) solves the steady problem of the solids phase with the
  // algebraic Theta; the transient driver and the transported Theta of Eq. 13 are not in it.
  if (n.step == "coupled") {
    if (n.mode != "steady")
      throw InputError(where("numerics.step") + "numerics.step = \"coupled\" needs numerics.mode = \"steady\" "
                       "(the transient driver has the segregated step only; allowed with mode \"" + n.mode +
                       "\": segregated)");
    if (s.models.granular_temperature.model != "algebraic")
      throw InputError(where("models.granular_temperature.model") + "numerics.step = \"coupled\" needs the "
                       "algebraic granular temperature, not \"" + s.models.granular_temperature.model +
                       "\" (allowed with numerics.step = \"coupled\": algebraic)");
  }
  if (n.adaptive_dt && !(n.dt_s <= n.dt_max_s))
    throw InputError(where("numerics.dt_s") + "dt_s = " + format_double(n.dt_s) +
                     " s must be <= numerics.dt_max_s = " + format_double(n.dt_max_s) +
                     " s when numerics.adaptive_dt = true");
  const double rpm = std::fabs(s.operation.rpm);
  if (rpm == 0.0 && n.end_time_s <= 0.0)
    throw InputError(where("numerics.end_time_s") +
                     "a drum at rest (operation.rpm = 0) needs numerics.end_time_s > 0 "
                     "(revolutions cannot set the end time)");
  if (rpm > 0.0) {
    const double simulated = n.end_time_s > 0.0 ? n.end_time_s * rpm / 60.0 : n.revolutions;
    if (!(n.average_revolutions <= simulated * (1.0 + 1e-12)))
      throw InputError(where("numerics.average_revolutions") + "average_revolutions = " +
                       format_double(n.average_revolutions) +
                       " must be <= the simulated revolutions = " + format_double(simulated) +
                       (n.end_time_s > 0.0 ? " (numerics.end_time_s * rpm / 60)"
                                           : " (numerics.revolutions)"));
  }
  const auto& t = s.speed_dependent;
  for (const auto& v : t.values)
    if (v.values.size() != t.rpm.size())
      throw InputError(input_location(v.origin, 0, "speed_dependent." + v.key) + ": " +
                       std::to_string(v.values.size()) + " values for " +
                       std::to_string(t.rpm.size()) + " speeds (" + speeds_text(t.rpm) + ")");
  if (!t.empty() && !covers(t, s.operation.rpm))
    throw InputError(where("operation.rpm") + not_covered_text(t, s.operation.rpm));
}

std::string scene_to_toml(const Scene& scene) {
  std::ostringstream o;
  o << "# Resolved drumcal scene";
  if (!scene.source_file.empty()) o << " of " << scene.source_file;
  o << ": every key, defaults included (drumcal keys documents them).\n";
  std::string table;
  for (const auto& k : scene_keys()) {
    const auto dot = k.path.rfind('.');
    const std::string prefix = dot == std::string::npos ? "" : k.path.substr(0, dot);
    const std::string leaf = dot == std::string::npos ? k.path : k.path.substr(dot + 1);
    if (prefix != table) {
      o << "\n[" << prefix << "]\n";
      table = prefix;
    }
    o << leaf << " = " << key_value_text(scene, k);
    if (k.type == KeyType::kFloat || k.type == KeyType::kInt || k.type == KeyType::kEnum)
      o << "  # " << k.range_text();
    o << "\n";
  }
  const auto& t = scene.speed_dependent;
  bool any = false;
  for (const auto& v : t.values) any = any || !v.overridden;
  if (!t.empty() && any) {
    o << "\n# From " << t.origin << "; already applied above for operation.rpm = "
      << format_double(scene.operation.rpm) << ".\n[speed_dependent]\nrpm = [";
    for (size_t i = 0; i < t.rpm.size(); ++i) o << (i ? ", " : "") << format_double(t.rpm[i]);
    o << "]\n";
    if (t.linear) o << "interpolate = \"linear\"  # linear in rpm between the listed speeds\n";
    for (const auto& v : t.values) {
      if (v.overridden) continue;
      o << "\"" << v.key << "\" = [";
      for (size_t i = 0; i < v.values.size(); ++i)
        o << (i ? ", " : "") << format_double(v.values[i]);
      o << "]\n";
    }
  }
  return o.str();
}

}  // namespace drumcal
