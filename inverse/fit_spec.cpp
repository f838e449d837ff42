#include "fit_spec.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "analytic_models.hpp"
#include "common/input_error.hpp"
#include "common/number_format.hpp"
#include "common/toml_input.hpp"
#include "common/input_file.hpp"

namespace drumcal::inverse {

namespace {

namespace fs = std::filesystem;

std::string num(double v) { return format_significant(v, 6); }

double number(const toml::node* n, const std::string& file, const std::string& key) {
  auto v = n ? n->value<double>() : std::nullopt;
  if (!v || !std::isfinite(*v)) throw_input_error(file, toml_line(n), key, "must be a finite number");
  return *v;
}

int integer(const toml::node* n, const std::string& file, const std::string& key, int lo, int hi) {
  return static_cast<int>(toml_integer(n, file, key, lo, hi));
}

std::string string(const toml::node* n, const std::string& file, const std::string& key) {
  auto v = n ? n->value<std::string>() : std::nullopt;
  if (!v) throw_input_error(file, toml_line(n), key, "must be a string");
  return *v;
}

/// As optional_toml_table, for a table that must be there (`what` says what it holds).
const toml::table* required_table(const toml::table& root, const std::string& key,
                                  const std::string& file, const std::string& what) {
  const toml::table* t = optional_toml_table(root, key, file);
  if (!t) throw_input_error(file, 0, key, "missing: a [" + key + "] table with " + what + " is required");
  return t;
}

std::vector<std::pair<std::string, std::string>> override_list(const toml::node* n,
                                                              const std::string& file,
                                                              const std::string& key) {
  std::vector<std::pair<std::string, std::string>> out;
  const toml::array* a = n->as_array();
  if (!a) throw_input_error(file, toml_line(n), key, "must be an array of \"key=value\" strings");
  for (const auto& el : *a) {
    auto s = el.value<std::string>();
    if (!s) throw_input_error(file, toml_line(&el), key, "entries must be \"key=value\" strings");
    out.push_back(split_override(*s, input_location(file, toml_line(&el), key)));
  }
  return out;
}

std::string resolve(const std::string& base_dir, const std::string& p) {
  fs::path fp(p);
  if (fp.is_relative()) fp = fs::path(base_dir) / fp;
  return fp.lexically_normal().string();
}

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

std::pair<std::string, std::string> split_override(const std::string& kv, const std::string& where) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == kv.size())
    throw InputError(where + ": '" + kv + "' must have the form key=value");
  return {kv.substr(0, eq), kv.substr(eq + 1)};
}

const std::vector<std::string>& optimizer_names() {
  static const std::vector<std::string> names = {
      "ceres_lm", "ceres_dogleg", "bobyqa", "cobyla", "sbplx",
      "direct_l", "crs2_lm",      "isres",  "mlsl_lds", "slsqp", "mma", "lbfgs"};
  return names;
}

bool is_ceres_optimizer(const std::string& canonical) {
  return canonical == "ceres_lm" || canonical == "ceres_dogleg";
}

std::string canonical_optimizer_name(const std::string& name) {
  const std::string n = lower(name);
  static const std::vector<std::pair<std::string, std::string>> aliases = {
      {"ceres_levenberg_marquardt", "ceres_lm"}, {"lm", "ceres_lm"},
      {"levenberg_marquardt", "ceres_lm"},       {"dogleg", "ceres_dogleg"},
      {"ln_bobyqa", "bobyqa"},                   {"ln_cobyla", "cobyla"},
      {"ln_sbplx", "sbplx"},                     {"gn_direct_l", "direct_l"},
      {"gn_crs2_lm", "crs2_lm"},                 {"gn_isres", "isres"},
      {"g_mlsl_lds", "mlsl_lds"},                {"ld_slsqp", "slsqp"},
      {"ld_mma", "mma"},                         {"ld_lbfgs", "lbfgs"}};
  for (const auto& c : optimizer_names())
    if (c == n) return c;
  for (const auto& [a, c] : aliases)
    if (a == n) return c;
  std::string list;
  for (const auto& c : optimizer_names()) list += (list.empty() ? "" : ", ") + c;
  throw std::invalid_argument("unknown optimizer '" + name + "' (allowed: " + list + ")");
}

// Over 120 lines: one reader per table of the fit spec, in the order of the file, each with its own error message.
FitSpec parse_fit_spec(const std::string& text, const std::string& file,
                       const std::string& base_dir) {
  const toml::table root = parse_toml_input(text, file);
  check_toml_keys(root,
             {"title", "threads", "model", "targets", "weights", "parameter", "optimizer",
              "fidelity", "adequacy"},
             file, "");
  FitSpec s;
  s.file = file;
  if (auto n = root.get("title")) s.title = string(n, file, "title");
  if (auto n = root.get("threads")) s.threads = integer(n, file, "threads", 1, 1024);

  // [model]
  const toml::table* m = required_table(root, "model", file, "name");
  check_toml_keys(*m, {"name", "base_scene", "overrides"}, file, "model.");
  s.model = string(m->get("name"), file, "model.name");
  {
    std::vector<std::string> valid = {"drum"};
    for (const auto& a : analytic_model_names()) valid.push_back(a);
    if (std::find(valid.begin(), valid.end(), s.model) == valid.end()) {
      std::string list;
      for (const auto& v : valid) list += (list.empty() ? "" : ", ") + v;
      throw_input_error(file, toml_line(m->get("name")), "model.name",
           "unknown model '" + s.model + "' (allowed: " + list + ")");
    }
  }
  if (auto n = m->get("base_scene")) {
    s.base_scene = resolve(base_dir, string(n, file, "model.base_scene"));
    s.base_scene_line = toml_line(n);
  }
  if (s.model == "drum" && s.base_scene.empty())
    throw_input_error(file, toml_line(m), "model.base_scene", "required when model.name = \"drum\"");
  if (auto n = m->get("overrides")) s.model_overrides = override_list(n, file, "model.overrides");

  // [targets]
  const toml::table* t = required_table(root, "targets", file, "file and speeds");
  check_toml_keys(*t, {"file", "speeds"}, file, "targets.");
  if (!t->get("file")) throw_input_error(file, toml_line(t), "targets.file", "missing (a targets file, relative to this file)");
  s.targets_file = resolve(base_dir, string(t->get("file"), file, "targets.file"));
  s.targets_file_line = toml_line(t->get("file"));
  const toml::array* sp = t->get("speeds") ? t->get("speeds")->as_array() : nullptr;
  if (!sp || sp->empty())
    throw_input_error(file, toml_line(t), "targets.speeds", "must be a non-empty array of speeds in rpm");
  for (const auto& el : *sp) {
    const double rpm = number(&el, file, "targets.speeds");
    if (!(rpm > 0)) throw_input_error(file, toml_line(&el), "targets.speeds", "speeds must be > 0 rpm");
    for (double o : s.speeds)
      if (std::fabs(o - rpm) < 1e-9)
        throw_input_error(file, toml_line(&el), "targets.speeds", "speed " + num(rpm) + " rpm is listed twice");
    s.speeds.push_back(rpm);
  }

  // [weights]
  if (const toml::table* w = optional_toml_table(root, "weights", file)) {
    check_toml_keys(*w, {"angle", "profile", "active_layer", "normalise_groups"}, file, "weights.");
    if (const toml::node* n = w->get("normalise_groups")) {
      const auto* b = n->as_boolean();
      if (!b) throw_input_error(file, toml_line(n), "weights.normalise_groups", "must be true or false");
      s.normalise_groups = b->get();
    }
    auto get = [&](const char* k, double& dst) {
      if (auto n = w->get(k)) {
        dst = number(n, file, std::string("weights.") + k);
        if (dst < 0)
          throw_input_error(file, toml_line(n), std::string("weights.") + k, "must be >= 0 (allowed: [0, inf))");
      }
    };
    get("angle", s.weight_angle);
    get("profile", s.weight_profile);
    get("active_layer", s.weight_active_layer);
    if (s.weight_angle + s.weight_profile + s.weight_active_layer <= 0)
      throw_input_error(file, toml_line(w), "weights", "at least one weight must be > 0");
  }

  // [adequacy]
  if (const toml::table* a = optional_toml_table(root, "adequacy", file)) {
    check_toml_keys(*a, {"reduced_chi2_threshold", "slope_sigmas"}, file, "adequacy.");
    if (auto n = a->get("reduced_chi2_threshold")) {
      s.reduced_chi2_threshold = number(n, file, "adequacy.reduced_chi2_threshold");
      if (!(s.reduced_chi2_threshold > 0))
        throw_input_error(file, toml_line(n), "adequacy.reduced_chi2_threshold", "must be > 0 (allowed: (0, inf))");
    }
    if (auto n = a->get("slope_sigmas")) {
      s.slope_sigmas = number(n, file, "adequacy.slope_sigmas");
      if (!(s.slope_sigmas > 0))
        throw_input_error(file, toml_line(n), "adequacy.slope_sigmas", "must be > 0 (allowed: (0, inf))");
    }
  }

  // [[parameter]]
  const toml::node* pn = root.get("parameter");
  const toml::array* ps = pn ? pn->as_array() : nullptr;
  if (pn && !ps) throw_input_error(file, toml_line(pn), "parameter", "must be [[parameter]] tables");
  if (!ps || ps->empty())
    throw_input_error(file, 0, "parameter", "missing: at least one [[parameter]] table is required");
  for (size_t i = 0; i < ps->size(); ++i) {
    const toml::table* pt = (*ps)[i].as_table();
    const std::string pre = "parameter[" + std::to_string(i) + "].";
    if (!pt) throw_input_error(file, toml_line(&(*ps)[i]), "parameter", "must be [[parameter]] tables");
    check_toml_keys(*pt, {"key", "bounds", "scale", "start", "shared", "per_speed"}, file, pre);
    ParameterSpec p;
    p.line = toml_line(pt);
    p.key = string(pt->get("key"), file, pre + "key");
    for (const auto& o : s.parameters)
      if (o.key == p.key) throw_input_error(file, p.line, pre + "key", "parameter '" + p.key + "' appears twice");
    const toml::node* bn = pt->get("bounds");
    const toml::array* b = bn ? bn->as_array() : nullptr;
    if (!b || b->size() != 2) throw_input_error(file, toml_line(bn ? bn : pt), pre + "bounds", "must be [lo, hi]");
    p.lo = number(&(*b)[0], file, pre + "bounds");
    p.hi = number(&(*b)[1], file, pre + "bounds");
    if (!(p.lo < p.hi))
      throw_input_error(file, toml_line(bn), pre + "bounds",
           "inverted or empty bounds [" + num(p.lo) + ", " + num(p.hi) + "] for '" + p.key +
               "' (need lo < hi)");
    if (auto n = pt->get("scale")) {
      const std::string sc = string(n, file, pre + "scale");
      if (sc == "linear") p.scale = Scale::kLinear;
      else if (sc == "log") p.scale = Scale::kLog;
      else throw_input_error(file, toml_line(n), pre + "scale", "'" + sc + "' is not allowed (allowed: linear, log)");
      if (p.scale == Scale::kLog && !(p.lo > 0))
        throw_input_error(file, toml_line(n), pre + "scale", "log scale needs bounds > 0, got lo = " + num(p.lo));
    }
    const toml::node* sh = pt->get("shared");
    const toml::node* pps = pt->get("per_speed");
    bool shared = true;
    if (sh) {
      auto v = sh->value<bool>();
      if (!v) throw_input_error(file, toml_line(sh), pre + "shared", "must be true or false");
      shared = *v;
    }
    if (pps) {
      auto v = pps->value<bool>();
      if (!v) throw_input_error(file, toml_line(pps), pre + "per_speed", "must be true or false");
      if (sh && *v == shared)
        throw_input_error(file, toml_line(pps), pre + "per_speed", "contradicts shared; give only one of them");
      shared = !*v;
    }
    p.per_speed = !shared;
    const toml::node* st = pt->get("start");
    if (!st) throw_input_error(file, p.line, pre + "start", "missing (a start value inside the bounds)");
    if (const toml::array* sa = st->as_array()) {
      for (const auto& el : *sa) p.start.push_back(number(&el, file, pre + "start"));
      if (!p.per_speed)
        throw_input_error(file, toml_line(st), pre + "start", "a list of starts needs per_speed = true");
      if (p.start.size() != s.speeds.size())
        throw_input_error(file, toml_line(st), pre + "start",
             "has " + std::to_string(p.start.size()) + " values for " +
                 std::to_string(s.speeds.size()) + " speeds");
    } else {
      p.start.push_back(number(st, file, pre + "start"));
    }
    for (double v : p.start)
      if (!(v >= p.lo && v <= p.hi))
        throw_input_error(file, toml_line(st), pre + "start",
             "start " + num(v) + " is outside the bounds [" + num(p.lo) + ", " + num(p.hi) + "]");
    s.parameters.push_back(std::move(p));
  }

  // [optimizer]
  if (const toml::table* o = optional_toml_table(root, "optimizer", file)) {
    auto& op = s.optimizer;
    check_toml_keys(*o,
               {"name", "max_evaluations", "max_iterations", "function_tolerance",
                "parameter_tolerance", "gradient_tolerance", "fd_step", "covariance_fd_step",
                "initial_step", "multistart", "multistart_design", "seed", "local_optimizer",
                "failure_penalty_factor", "svd_flag_ratio", "bounds_line_search", "max_wall_time_s",
                "derivatives", "initial_trust_region_radius"},
               file, "optimizer.");
    if (auto n = o->get("name")) {
      try {
        op.name = canonical_optimizer_name(string(n, file, "optimizer.name"));
      } catch (const std::invalid_argument& e) {
        throw_input_error(file, toml_line(n), "optimizer.name", e.what());
      }
    }
    if (auto n = o->get("max_evaluations"))
      op.max_evaluations = integer(n, file, "optimizer.max_evaluations", 1, 100000000);
    if (auto n = o->get("max_iterations"))
      op.max_iterations = integer(n, file, "optimizer.max_iterations", 1, 100000000);
    if (auto n = o->get("multistart")) op.multistart = integer(n, file, "optimizer.multistart", 1, 10000);
    if (auto n = o->get("seed"))
      op.seed = static_cast<unsigned>(integer(n, file, "optimizer.seed", 0, 2147483647));
    auto positive = [&](const char* k, double& dst, double hi) {
      if (auto n = o->get(k)) {
        dst = number(n, file, std::string("optimizer.") + k);
        if (!(dst > 0 && dst <= hi))
          throw_input_error(file, toml_line(n), std::string("optimizer.") + k,
               "= " + num(dst) + " is outside (0, " + num(hi) + "]");
      }
    };
    positive("function_tolerance", op.function_tolerance, 1.0);
    positive("parameter_tolerance", op.parameter_tolerance, 1.0);
    positive("gradient_tolerance", op.gradient_tolerance, 1.0);
    positive("fd_step", op.fd_step, 0.25);
    positive("covariance_fd_step", op.covariance_fd_step, 0.25);
    positive("initial_step", op.initial_step, 1.0);
    positive("failure_penalty_factor", op.failure_penalty_factor, 1e12);
    positive("svd_flag_ratio", op.svd_flag_ratio, 1.0);
    positive("max_wall_time_s", op.max_wall_time_s, 1e9);
    positive("initial_trust_region_radius", op.initial_trust_region_radius, 1e16);
    if (auto n = o->get("bounds_line_search")) {
      auto v = n->value_exact<bool>();
      if (!v) throw_input_error(file, toml_line(n), "optimizer.bounds_line_search", "must be true or false");
      op.bounds_line_search = *v;
    }
    if (auto n = o->get("derivatives")) {
      op.derivatives = string(n, file, "optimizer.derivatives");
      if (op.derivatives != "central" && op.derivatives != "exact")
        throw_input_error(file, toml_line(n), "optimizer.derivatives",
             "'" + op.derivatives + "' is not allowed (allowed: central, exact)");
    }
    if (auto n = o->get("multistart_design")) {
      op.multistart_design = string(n, file, "optimizer.multistart_design");
      if (op.multistart_design != "lhs" && op.multistart_design != "random")
        throw_input_error(file, toml_line(n), "optimizer.multistart_design",
             "'" + op.multistart_design + "' is not allowed (allowed: lhs, random)");
    }
    if (auto n = o->get("local_optimizer")) {
      std::string lo;
      try {
        lo = canonical_optimizer_name(string(n, file, "optimizer.local_optimizer"));
      } catch (const std::invalid_argument& e) {
        throw_input_error(file, toml_line(n), "optimizer.local_optimizer", e.what());
      }
      if (lo != "bobyqa" && lo != "cobyla" && lo != "sbplx")
        throw_input_error(file, toml_line(n), "optimizer.local_optimizer",
             "'" + lo + "' is not a local NLopt optimizer (allowed: bobyqa, cobyla, sbplx)");
      op.local_optimizer = lo;
    }
  }

  // [fidelity]
  if (const toml::table* f = optional_toml_table(root, "fidelity", file)) {
    check_toml_keys(*f, {"name", "overrides", "cold_overrides", "warm_starts", "coupled_fallback"}, file, "fidelity.");
    if (auto n = f->get("name")) s.fidelity.name = string(n, file, "fidelity.name");
    if (auto n = f->get("overrides")) s.fidelity.overrides = override_list(n, file, "fidelity.overrides");
    if (auto n = f->get("cold_overrides"))
      s.fidelity.cold_overrides = override_list(n, file, "fidelity.cold_overrides");
    if (auto n = f->get("warm_starts")) {
      auto v = n->value_exact<bool>();  // value<bool>() would read 0 and 1 as false and true
      if (!v) throw_input_error(file, toml_line(n), "fidelity.warm_starts", "must be true or false");
      s.warm_starts = *v;
    }
    if (auto n = f->get("coupled_fallback")) {
      auto v = n->value_exact<bool>();
      if (!v) throw_input_error(file, toml_line(n), "fidelity.coupled_fallback", "must be true or false");
      s.fidelity.coupled_fallback = *v;
    }
  }
  return s;
}

FitSpec load_fit_spec(const std::string& path) {
  const std::string text = read_input_file(path, input_location(path, 0, "") + ": cannot open fit specification");
  FitSpec s = parse_fit_spec(text, path, input_base_dir(path));
  // The files it names exist (checked here, not in parse_fit_spec, which reads text only).
  if (std::string why; !s.base_scene.empty() && !(why = input_file_problem(s.base_scene)).empty())
    throw_input_error(path, s.base_scene_line, "model.base_scene",
                      "base scene '" + s.base_scene + "' " + why + " (the path is relative to the fit specification)");
  if (const std::string why = input_file_problem(s.targets_file); !why.empty())
    throw_input_error(path, s.targets_file_line, "targets.file",
                      "targets file '" + s.targets_file + "' " + why + " (the path is relative to the fit specification)");
  return s;
}

}  // namespace drumcal::inverse
