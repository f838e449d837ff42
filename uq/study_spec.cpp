// The only translation unit of uq/ that sees toml++ (compile time on 2 cores).
#include "study_spec.hpp"

#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "common/input_error.hpp"
#include "common/toml_input.hpp"
#include "common/input_file.hpp"

namespace drumcal::uq {

namespace fs = std::filesystem;

namespace {

std::string fmt_g(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", x);
  return buf;
}

size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> d(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) d[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t prev = d[0];
    d[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t cur = d[j];
      d[j] = std::min({d[j] + 1, d[j - 1] + 1, prev + (a[i - 1] == b[j - 1] ? 0 : 1)});
      prev = cur;
    }
  }
  return d[b.size()];
}

std::string join(const std::vector<std::string>& v, const std::string& sep = ", ") {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + v[i];
  return s;
}

/// Reads one table with strict keys: every key must be in the allowed list.
class Reader {
 public:
  Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const toml::node* n, const std::string& key, const std::string& what) const {
    throw_input_error(file_, toml_line(n), key, what);
  }

  void check_keys(const toml::table& t, const std::string& prefix,
                  const std::vector<std::string>& allowed) const {
    for (auto&& [k, v] : t) {
      const std::string key(k.str());
      if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
      std::string best;
      size_t bd = 1000;
      for (const auto& a : allowed) {
        const size_t d = edit_distance(key, a);
        if (d < bd) bd = d, best = a;
      }
      std::string msg = "unknown key";
      if (!best.empty() && bd <= 3) msg += " (did you mean '" + prefix + best + "'?)";
      msg += "; allowed keys here: " + join(allowed);
      fail(&v, prefix + key, msg);
    }
  }

  const toml::node* node(const toml::table& t, const std::string& key) const {
    return t.get(key);
  }

  std::optional<double> number(const toml::table& t, const std::string& key,
                               const std::string& path) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (auto v = n->value<double>(); v && (n->is_floating_point() || n->is_integer())) {
      if (!std::isfinite(*v)) fail(n, path, "must be a finite number");
      return *v;
    }
    fail(n, path, "must be a number");
  }
  double number_or(const toml::table& t, const std::string& key, const std::string& path,
                   double def) const {
    auto v = number(t, key, path);
    return v ? *v : def;
  }
  double require_number(const toml::table& t, const std::string& key, const std::string& path,
                        const toml::node* parent) const {
    auto v = number(t, key, path);
    if (!v) fail(parent, path, "is required");
    return *v;
  }
  std::optional<long long> integer(const toml::table& t, const std::string& key,
                                   const std::string& path) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (!n->is_integer()) fail(n, path, "must be an integer");
    return *n->value<long long>();
  }
  std::optional<std::string> string(const toml::table& t, const std::string& key,
                                    const std::string& path) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (!n->is_string()) fail(n, path, "must be a string");
    return *n->value<std::string>();
  }
  std::optional<bool> boolean(const toml::table& t, const std::string& key,
                              const std::string& path) const {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (!n->is_boolean()) fail(n, path, "must be true or false");
    return *n->value<bool>();
  }
  std::vector<double> numbers(const toml::table& t, const std::string& key,
                              const std::string& path) const {
    const toml::node* n = t.get(key);
    std::vector<double> out;
    if (!n) return out;
    const toml::array* a = n->as_array();
    if (!a) fail(n, path, "must be an array of numbers");
    for (size_t i = 0; i < a->size(); ++i) {
      const toml::node& e = *a->get(i);
      auto v = e.value<double>();
      if (!v || !(e.is_integer() || e.is_floating_point()) || !std::isfinite(*v))
        fail(&e, path + "[" + std::to_string(i) + "]", "must be a finite number");
      out.push_back(*v);
    }
    return out;
  }
  std::vector<std::string> strings(const toml::table& t, const std::string& key,
                                   const std::string& path) const {
    const toml::node* n = t.get(key);
    std::vector<std::string> out;
    if (!n) return out;
    const toml::array* a = n->as_array();
    if (!a) fail(n, path, "must be an array of strings");
    for (size_t i = 0; i < a->size(); ++i) {
      const toml::node& e = *a->get(i);
      if (!e.is_string()) fail(&e, path + "[" + std::to_string(i) + "]", "must be a string");
      out.push_back(*e.value<std::string>());
    }
    return out;
  }
  const toml::table* table(const toml::table& t, const std::string& key,
                           const std::string& path) const {
    const toml::node* n = t.get(key);
    if (!n) return nullptr;
    if (!n->is_table()) fail(n, path, "must be a table ([" + path + "])");
    return n->as_table();
  }
  template <typename E>
  E choice(const toml::node* n, const std::string& path, const std::string& value,
           const std::vector<std::pair<std::string, E>>& options) const {
    std::vector<std::string> names;
    for (const auto& [name, e] : options) {
      if (name == value) return e;
      names.push_back("\"" + name + "\"");
    }
    fail(n, path, "unknown value \"" + value + "\"; allowed: " + join(names));
  }
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

std::string resolve_path(const std::string& dir, const std::string& p) {
  if (p.empty()) return p;
  fs::path q(p);
  if (q.is_absolute() || dir.empty()) return q.lexically_normal().string();
  return (fs::path(dir) / q).lexically_normal().string();
}

void parse_model(const Reader& r, const toml::table& root, StudySpec& s) {
  const toml::table* m = r.table(root, "model", "model");
  if (!m) r.fail(nullptr, "model", "the [model] table is required (name = \"drum\", \"ishigami\" or \"sobol_g\")");
  r.check_keys(*m, "model.", {"name", "a", "b", "base_scene", "overrides", "cost_ms", "fail_region"});
  auto name = r.string(*m, "name", "model.name");
  if (!name) r.fail(root.get("model"), "model.name", "is required: \"drum\", \"ishigami\" or \"sobol_g\"");
  s.model = r.choice<ModelKind>(m->get("name"), "model.name", *name,
                                {{"drum", ModelKind::kDrum},
                                 {"ishigami", ModelKind::kIshigami},
                                 {"sobol_g", ModelKind::kSobolG}});
  const bool analytic = s.model != ModelKind::kDrum;
  auto only = [&](const char* key, bool ok, const char* models) {
    if (m->get(key) && !ok)
      r.fail(m->get(key), std::string("model.") + key,
             std::string("applies only to model ") + models + ", not \"" + *name + "\"");
  };
  only("a", analytic, "\"ishigami\" or \"sobol_g\"");
  only("b", s.model == ModelKind::kIshigami, "\"ishigami\"");
  only("base_scene", !analytic, "\"drum\"");
  only("overrides", !analytic, "\"drum\"");
  only("cost_ms", analytic, "\"ishigami\" or \"sobol_g\"");
  only("fail_region", analytic, "\"ishigami\" or \"sobol_g\"");

  if (s.model == ModelKind::kIshigami) {
    s.ishigami_a = r.number_or(*m, "a", "model.a", 7.0);
    s.ishigami_b = r.number_or(*m, "b", "model.b", 0.1);
  } else if (s.model == ModelKind::kSobolG) {
    const toml::node* an = m->get("a");
    if (!an) r.fail(root.get("model"), "model.a",
                    "is required for sobol_g: the coefficients a_i >= 0, one per input");
    s.sobol_g_a = r.numbers(*m, "a", "model.a");
    if (s.sobol_g_a.empty()) r.fail(an, "model.a", "must hold at least one coefficient");
    for (size_t i = 0; i < s.sobol_g_a.size(); ++i)
      if (s.sobol_g_a[i] < 0)
        r.fail(an, "model.a[" + std::to_string(i) + "]",
               "is " + fmt_g(s.sobol_g_a[i]) + "; allowed range [0, inf)");
  } else {
    auto scene = r.string(*m, "base_scene", "model.base_scene");
    if (!scene || scene->empty())
      r.fail(root.get("model"), "model.base_scene", "is required for model \"drum\" (a scene file, relative to the study file)");
    s.base_scene = resolve_path(s.dir, *scene);
    s.base_scene_line = static_cast<int>(m->get("base_scene")->source().begin.line);
    for (const auto& kv : r.strings(*m, "overrides", "model.overrides")) {
      const auto eq = kv.find('=');
      if (eq == std::string::npos || eq == 0)
        r.fail(m->get("overrides"), "model.overrides", "entry \"" + kv + "\" must be key=value");
      s.overrides.emplace_back(kv.substr(0, eq), kv.substr(eq + 1));
    }
  }
  if (analytic) {
    s.cost_ms = r.number_or(*m, "cost_ms", "model.cost_ms", 0.0);
    if (s.cost_ms < 0 || s.cost_ms > 60000)
      r.fail(m->get("cost_ms"), "model.cost_ms", "is " + fmt_g(s.cost_ms) + "; allowed range [0, 60000] ms");
    if (const toml::node* fr = m->get("fail_region")) {
      const toml::array* a = fr->as_array();
      if (!a) r.fail(fr, "model.fail_region", "must be an array of tables ([[model.fail_region]])");
      for (size_t i = 0; i < a->size(); ++i) {
        const std::string p = "model.fail_region[" + std::to_string(i) + "]";
        const toml::table* t = a->get(i)->as_table();
        if (!t) r.fail(a->get(i), p, "must be a table with key, lo, hi");
        r.check_keys(*t, p + ".", {"key", "lo", "hi"});
        FailRegion f;
        auto key = r.string(*t, "key", p + ".key");
        if (!key) r.fail(t, p + ".key", "is required");
        f.key = *key;
        f.lo = r.require_number(*t, "lo", p + ".lo", t);
        f.hi = r.require_number(*t, "hi", p + ".hi", t);
        if (!(f.lo < f.hi)) r.fail(t->get("lo"), p + ".lo", "lo (" + fmt_g(f.lo) + ") must be < hi (" + fmt_g(f.hi) + ")");
        s.fail_regions.push_back(f);
      }
    }
  }
}

Distribution parse_distribution(const Reader& r, const toml::table& t, const std::string& p) {
  auto dist = r.string(t, "distribution", p + ".distribution");
  if (!dist) r.fail(&t, p + ".distribution", "is required: \"uniform\", \"normal\", \"lognormal\" or \"truncated_normal\"");
  const toml::node* dn = t.get("distribution");
  const auto kind = r.choice<DistributionKind>(dn, p + ".distribution", *dist,
                                               {{"uniform", DistributionKind::kUniform},
                                                {"normal", DistributionKind::kNormal},
                                                {"lognormal", DistributionKind::kLognormal},
                                                {"truncated_normal", DistributionKind::kTruncatedNormal}});
  auto need = [&](const char* key) { return r.require_number(t, key, p + "." + key, &t); };
  auto reject = [&](std::initializer_list<const char*> keys) {
    for (const char* key : keys)
      if (t.get(key))
        r.fail(t.get(key), p + "." + key, "is not a parameter of distribution \"" + *dist + "\"");
  };
  auto positive = [&](const char* key, double v) {
    if (!(v > 0)) r.fail(t.get(key), p + "." + key, "is " + fmt_g(v) + "; must be > 0");
  };
  auto ordered = [&](double lo, double hi) {
    if (!(lo < hi))
      r.fail(t.get("lo"), p + ".lo", "lo (" + fmt_g(lo) + ") must be < hi (" + fmt_g(hi) + ")");
  };
  switch (kind) {
    case DistributionKind::kUniform: {
      reject({"mu", "sigma", "mu_log", "sigma_log"});
      const double lo = need("lo"), hi = need("hi");
      ordered(lo, hi);
      return Distribution::uniform(lo, hi);
    }
    case DistributionKind::kNormal: {
      reject({"lo", "hi", "mu_log", "sigma_log"});
      const double mu = need("mu"), sigma = need("sigma");
      positive("sigma", sigma);
      return Distribution::normal(mu, sigma);
    }
    case DistributionKind::kLognormal: {
      reject({"lo", "hi", "mu", "sigma"});
      const double mu = need("mu_log"), sigma = need("sigma_log");
      positive("sigma_log", sigma);
      return Distribution::lognormal(mu, sigma);
    }
    case DistributionKind::kTruncatedNormal: {
      reject({"mu_log", "sigma_log"});
      const double mu = need("mu"), sigma = need("sigma"), lo = need("lo"), hi = need("hi");
      positive("sigma", sigma);
      ordered(lo, hi);
      const Distribution d = Distribution::truncated_normal(mu, sigma, lo, hi);
      const double mass = standard_normal_cdf((hi - mu) / sigma) - standard_normal_cdf((lo - mu) / sigma);
      if (!(mass > 1e-12))
        r.fail(t.get("lo"), p + ".lo",
               "the interval [lo, hi] holds no probability of normal(mu, sigma) (mass " + fmt_g(mass) + ")");
      return d;
    }
  }
  r.fail(dn, p + ".distribution", "unknown");
}

void parse_parameters(const Reader& r, const toml::table& root, StudySpec& s) {
  const toml::node* pn = root.get("parameter");
  if (!pn) return;
  const toml::array* a = pn->as_array();
  if (!a) r.fail(pn, "parameter", "must be an array of tables ([[parameter]])");
  for (size_t i = 0; i < a->size(); ++i) {
    const std::string p = "parameter[" + std::to_string(i) + "]";
    const toml::table* t = a->get(i)->as_table();
    if (!t) r.fail(a->get(i), p, "must be a table");
    r.check_keys(*t, p + ".", {"key", "distribution", "lo", "hi", "mu", "sigma", "mu_log",
                               "sigma_log", "rpm"});
    ParameterSpec ps;
    auto key = r.string(*t, "key", p + ".key");
    if (!key || key->empty()) r.fail(t, p + ".key", "is required (a scene key, e.g. \"wall.specularity\", or x1..xk for analytic models)");
    ps.key = *key;
    ps.line = static_cast<int>(t->source().begin.line);
    ps.rpm = r.number(*t, "rpm", p + ".rpm");
    if (ps.rpm && !(*ps.rpm > 0)) r.fail(t->get("rpm"), p + ".rpm", "must be > 0");
    ps.distribution = parse_distribution(r, *t, p);
    {
      // Every value the sampler can draw is a finite number (and > 0 for a lognormal): a
      // quantile that overflows (lognormal mu_log = 800) would reach the model as inf.
      const double q_lo = ps.distribution.quantile(1e-16), q_hi = ps.distribution.quantile(1.0 - 1e-16);
      const bool positive = ps.distribution.kind != DistributionKind::kLognormal || q_lo > 0;
      if (!(std::isfinite(q_lo) && std::isfinite(q_hi) && positive))
        r.fail(t, p + ".distribution",
               ps.distribution.describe() + " draws values outside the finite numbers (its 1e-16 and 1 - 1e-16 "
               "quantiles are " + fmt_g(q_lo) + " and " + fmt_g(q_hi) + "); allowed: parameters whose "
               "quantiles are finite" + (ps.distribution.kind == DistributionKind::kLognormal ? " and > 0" : ""));
    }
    s.parameters.push_back(ps);
  }
}

void parse_fit_report(const Reader& r, const toml::table& root, StudySpec& s) {
  const toml::table* f = r.table(root, "fit_report", "fit_report");
  if (!f) return;
  r.check_keys(*f, "fit_report.", {"path", "covariance", "parameters", "outside_bounds"});
  auto path = r.string(*f, "path", "fit_report.path");
  if (!path || path->empty()) r.fail(root.get("fit_report"), "fit_report.path", "is required (a fit.json written by 'drumcal fit')");
  s.fit_report = resolve_path(s.dir, *path);
  if (auto c = r.string(*f, "covariance", "fit_report.covariance"))
    s.fit_full_covariance = r.choice<bool>(f->get("covariance"), "fit_report.covariance", *c,
                                           {{"full", true}, {"diagonal", false}});
  s.fit_select = r.strings(*f, "parameters", "fit_report.parameters");
  if (auto c = r.string(*f, "outside_bounds", "fit_report.outside_bounds"))
    s.fit_clip = r.choice<bool>(f->get("outside_bounds"), "fit_report.outside_bounds", *c,
                                {{"clip", true}, {"keep", false}});
}

void parse_outputs(const Reader& r, const toml::table& root, StudySpec& s) {
  const toml::table* o = r.table(root, "outputs", "outputs");
  if (!o) r.fail(nullptr, "outputs", "the [outputs] table is required (speeds_rpm and the outputs of interest)");
  r.check_keys(*o, "outputs.", {"speeds_rpm", "angle_of_repose", "active_layer", "profile_r_over_R"});
  s.speeds_rpm = r.numbers(*o, "speeds_rpm", "outputs.speeds_rpm");
  if (const toml::node* n = o->get("speeds_rpm")) s.speeds_rpm_line = static_cast<int>(n->source().begin.line);
  if (s.speeds_rpm.empty())
    r.fail(root.get("outputs"), "outputs.speeds_rpm", "is required: at least one speed (analytic models ignore it)");
  std::set<double> seen;
  for (size_t i = 0; i < s.speeds_rpm.size(); ++i) {
    const double v = s.speeds_rpm[i];
    if (!(v > 0) || v > 1000)
      r.fail(o->get("speeds_rpm"), "outputs.speeds_rpm[" + std::to_string(i) + "]",
             "is " + fmt_g(v) + "; allowed range (0, 1000] rpm");
    if (!seen.insert(v).second)
      r.fail(o->get("speeds_rpm"), "outputs.speeds_rpm", "speed " + fmt_g(v) + " is listed twice");
  }
  const bool angle = r.boolean(*o, "angle_of_repose", "outputs.angle_of_repose").value_or(true);
  const bool layer = r.boolean(*o, "active_layer", "outputs.active_layer").value_or(false);
  const std::vector<double> prof = r.numbers(*o, "profile_r_over_R", "outputs.profile_r_over_R");
  for (size_t i = 0; i < prof.size(); ++i)
    if (prof[i] < 0 || prof[i] > 1)
      r.fail(o->get("profile_r_over_R"), "outputs.profile_r_over_R[" + std::to_string(i) + "]",
             "is " + fmt_g(prof[i]) + "; allowed range [0, 1]");
  if (s.model != ModelKind::kDrum && (layer || !prof.empty()))
    r.fail(o->get(layer ? "active_layer" : "profile_r_over_R"), layer ? "outputs.active_layer" : "outputs.profile_r_over_R",
           "analytic models have only the angle-of-repose output (their function value)");
  for (double rpm : s.speeds_rpm) {
    if (angle) s.outputs.push_back({OutputKind::kAngleOfRepose, rpm, 0});
    if (layer) s.outputs.push_back({OutputKind::kActiveLayer, rpm, 0});
    for (double x : prof) s.outputs.push_back({OutputKind::kProfile, rpm, x});
  }
  if (s.outputs.empty())
    r.fail(root.get("outputs"), "outputs", "no output of interest selected (angle_of_repose, active_layer or profile_r_over_R)");
}

void parse_method(const Reader& r, const toml::table& root, StudySpec& s) {
  const toml::table* m = r.table(root, "method", "method");
  if (!m) r.fail(nullptr, "method", "the [method] table is required (name, samples, seed)");
  r.check_keys(*m, "method.", {"name", "samples", "seed", "sequence", "scramble", "bootstrap",
                               "levels", "threads_per_member"});
  auto name = r.string(*m, "name", "method.name");
  if (!name) r.fail(root.get("method"), "method.name", "is required: \"sobol\", \"morris\" or \"propagation\"");
  s.method = r.choice<Method>(m->get("name"), "method.name", *name,
                              {{"sobol", Method::kSobol},
                               {"morris", Method::kMorris},
                               {"propagation", Method::kPropagation}});
  auto n = r.integer(*m, "samples", "method.samples");
  if (!n) r.fail(root.get("method"), "method.samples", "is required (N >= 2)");
  if (*n < 2 || *n > (1LL << 30))
    r.fail(m->get("samples"), "method.samples", "is " + std::to_string(*n) + "; allowed range [2, 2^30]");
  s.samples = static_cast<long>(*n);
  s.samples_line = static_cast<int>(m->get("samples")->source().begin.line);
  auto seed = r.integer(*m, "seed", "method.seed");
  if (!seed) r.fail(root.get("method"), "method.seed", "is required (an integer >= 0)");
  if (*seed < 0) r.fail(m->get("seed"), "method.seed", "is " + std::to_string(*seed) + "; must be >= 0");
  s.seed = static_cast<std::uint64_t>(*seed);
  if (auto q = r.string(*m, "sequence", "method.sequence"))
    s.sequence = r.choice<Sequence>(m->get("sequence"), "method.sequence", *q,
                                    {{"sobol", Sequence::kSobol},
                                     {"lhs", Sequence::kLatinHypercube},
                                     {"mc", Sequence::kMonteCarlo}});
  if (auto q = r.string(*m, "scramble", "method.scramble"))
    s.scramble = r.choice<Scramble>(m->get("scramble"), "method.scramble", *q,
                                    {{"none", Scramble::kNone},
                                     {"digital_shift", Scramble::kDigitalShift},
                                     {"owen", Scramble::kOwen}});
  if (s.scramble != Scramble::kNone && s.sequence != Sequence::kSobol)
    r.fail(m->get("scramble"), "method.scramble", "applies only to sequence = \"sobol\"");
  if (auto b = r.integer(*m, "bootstrap", "method.bootstrap")) {
    if (*b < 0 || *b > 100000)
      r.fail(m->get("bootstrap"), "method.bootstrap", "is " + std::to_string(*b) + "; allowed range [0, 100000]");
    s.bootstrap = static_cast<int>(*b);
  }
  if (auto l = r.integer(*m, "levels", "method.levels")) {
    if (s.method != Method::kMorris)
      r.fail(m->get("levels"), "method.levels", "applies only to method \"morris\"");
    if (*l < 2 || *l > 64 || *l % 2)
      r.fail(m->get("levels"), "method.levels", "is " + std::to_string(*l) + "; allowed: an even number in [2, 64]");
    s.morris_levels = static_cast<int>(*l);
  }
  if (auto t = r.integer(*m, "threads_per_member", "method.threads_per_member")) {
    if (*t < 1 || *t > 256)
      r.fail(m->get("threads_per_member"), "method.threads_per_member", "is " + std::to_string(*t) + "; allowed range [1, 256]");
    s.threads_per_member = static_cast<int>(*t);
  }
  if (s.method == Method::kMorris && s.sequence != Sequence::kSobol && m->get("sequence"))
    r.fail(m->get("sequence"), "method.sequence", "does not apply to method \"morris\" (it builds its own trajectories)");
}

void parse_targets(const Reader& r, const toml::table& root, StudySpec& s) {
  const toml::table* t = r.table(root, "targets", "targets");
  if (!t) return;
  r.check_keys(*t, "targets.", {"file", "points"});
  if (auto f = r.string(*t, "file", "targets.file")) s.targets_file = resolve_path(s.dir, *f);
  if (const toml::node* pn = t->get("points")) {
    const toml::array* a = pn->as_array();
    if (!a) r.fail(pn, "targets.points", "must be an array of tables {rpm, angle_deg, sigma_deg}");
    for (size_t i = 0; i < a->size(); ++i) {
      const std::string p = "targets.points[" + std::to_string(i) + "]";
      const toml::table* e = a->get(i)->as_table();
      if (!e) r.fail(a->get(i), p, "must be a table {rpm, angle_deg, sigma_deg}");
      r.check_keys(*e, p + ".", {"rpm", "angle_deg", "sigma_deg"});
      TargetPoint tp;
      tp.rpm = r.require_number(*e, "rpm", p + ".rpm", pn);
      tp.angle_deg = r.require_number(*e, "angle_deg", p + ".angle_deg", pn);
      tp.sigma_deg = r.number_or(*e, "sigma_deg", p + ".sigma_deg", 0.0);
      if (tp.sigma_deg < 0) r.fail(pn, p + ".sigma_deg", "must be >= 0");
      s.targets.push_back(tp);
    }
  }
}

std::uint64_t fnv1a(const std::string& s, std::uint64_t h = 1469598103934665603ULL) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  return h;
}

}  // namespace

std::string OutputSpec::name() const {
  const std::string at = "@" + fmt_g(rpm) + "rpm";
  switch (kind) {
    case OutputKind::kAngleOfRepose: return "angle_of_repose_deg" + at;
    case OutputKind::kActiveLayer: return "active_layer_thickness_m" + at;
    case OutputKind::kProfile: {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.3f", r_over_R);
      return "u_t_m_s" + at + "@r/R=" + buf;
    }
  }
  return "?";
}

std::string StudySpec::method_name() const {
  switch (method) {
    case Method::kSobol: return "sobol";
    case Method::kMorris: return "morris";
    case Method::kPropagation: return "propagation";
  }
  return "?";
}

std::string StudySpec::model_name() const {
  switch (model) {
    case ModelKind::kDrum: return "drum";
    case ModelKind::kIshigami: return "ishigami";
    case ModelKind::kSobolG: return "sobol_g";
  }
  return "?";
}

long StudySpec::members(int k) const {
  switch (method) {
    case Method::kSobol: return samples * (k + 2);
    case Method::kMorris: return samples * (k + 1);
    case Method::kPropagation: return samples;
  }
  return 0;
}

StudySpec parse_study(const std::string& text, const std::string& file, const std::string& dir) {
  const toml::table root = parse_toml_input(text, file);
  Reader r(file);
  r.check_keys(root, "", {"title", "model", "fidelity", "parameter", "fit_report", "outputs",
                          "method", "output", "targets"});
  StudySpec s;
  s.file = file;
  s.dir = dir;
  s.title = r.string(root, "title", "title").value_or("");
  parse_model(r, root, s);
  if (const toml::table* f = r.table(root, "fidelity", "fidelity")) {
    r.check_keys(*f, "fidelity.", {"name", "overrides"});
    s.fidelity.name = r.string(*f, "name", "fidelity.name").value_or("default");
    for (const auto& kv : r.strings(*f, "overrides", "fidelity.overrides")) {
      const auto eq = kv.find('=');
      if (eq == std::string::npos || eq == 0)
        r.fail(f->get("overrides"), "fidelity.overrides", "entry \"" + kv + "\" must be key=value");
      s.fidelity.overrides.emplace_back(kv.substr(0, eq), kv.substr(eq + 1));
    }
  }
  parse_parameters(r, root, s);
  parse_fit_report(r, root, s);
  if (s.parameters.empty() && s.fit_report.empty())
    r.fail(nullptr, "parameter", "no uncertain parameter: add [[parameter]] tables or a [fit_report]");
  {
    std::set<std::string> names;
    for (const auto& p : s.parameters) {
      const std::string n = p.rpm ? p.key + "@" + fmt_g(*p.rpm) + "rpm" : p.key;
      if (!names.insert(n).second)
        throw InputError(input_location(file, p.line, "parameter.key") + ": parameter '" + n +
                         "' is listed twice");
    }
  }
  parse_outputs(r, root, s);
  for (const auto& p : s.parameters)
    if (p.rpm && std::find(s.speeds_rpm.begin(), s.speeds_rpm.end(), *p.rpm) == s.speeds_rpm.end())
      throw InputError(input_location(file, p.line, "parameter.rpm") + ": speed " + fmt_g(*p.rpm) +
                       " rpm is not in outputs.speeds_rpm");
  parse_method(r, root, s);
  if (const toml::table* o = r.table(root, "output", "output")) {
    r.check_keys(*o, "output.", {"dir"});
    s.out_dir = r.string(*o, "dir", "output.dir").value_or("");
  }
  parse_targets(r, root, s);
  return s;
}

StudySpec load_study(const std::string& path) {
  const std::string text = read_input_file(path, path + ": cannot read the study file");
  StudySpec s = parse_study(text, path, fs::path(path).parent_path().string());
  // The files it names exist (checked here; parse_study reads text only).
  if (std::string why; s.model == ModelKind::kDrum && !(why = input_file_problem(s.base_scene)).empty())
    throw_input_error(path, s.base_scene_line, "model.base_scene",
                      "base scene '" + s.base_scene + "' " + why + " (the path is relative to the study file)");
  if (std::string why; !s.targets_file.empty() && !(why = input_file_problem(s.targets_file)).empty())
    throw_input_error(path, 0, "targets.file",
                      "targets file '" + s.targets_file + "' " + why + " (the path is relative to the study file)");
  return s;
}

bool StudyInputs::independent() const {
  for (const auto& g : groups) {
    const int m = g.size();
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j)
        if (i != j && g.covariance[i * m + j] != 0.0) return false;
  }
  return true;
}

std::vector<double> StudyInputs::transform(const double* u) const {
  const int kk = k();
  std::vector<double> x(kk);
  std::vector<std::vector<double>> z(groups.size());
  for (size_t g = 0; g < groups.size(); ++g) z[g].assign(groups[g].size(), 0.0);
  for (int i = 0; i < kk; ++i) {
    const auto& p = params[i];
    if (p.group < 0) x[i] = p.marginal.quantile(u[i]);
    else z[p.group][p.group_slot] = standard_normal_quantile(u[i]);
  }
  for (int i = 0; i < kk; ++i) {
    const auto& p = params[i];
    if (p.group < 0) continue;
    const auto& g = groups[p.group];
    const int m = g.size(), r = p.group_slot;
    double v = g.mean[r];
    for (int c = 0; c <= r; ++c) v += g.cholesky[r * m + c] * z[p.group][c];
    if (p.clip) v = std::min(std::max(v, p.clip->first), p.clip->second);
    x[i] = v;
  }
  return x;
}

// Over 120 lines: the checks of every parameter key and of the fit report the study reads, each with its own error message.
StudyInputs resolve_inputs(const StudySpec& spec, const std::vector<std::string>& model_keys) {
  StudyInputs in;
  auto check_key = [&](const std::string& key, const std::string& where) {
    if (spec.model == ModelKind::kDrum && key == "operation.rpm")
      throw InputError(where + ": 'operation.rpm' is the speed of each case, set by outputs.speeds_rpm; it "
                       "cannot be an uncertain parameter (a study has no other configuration variable: "
                       "list the speeds in outputs.speeds_rpm)");
    if (model_keys.empty()) return;
    if (std::find(model_keys.begin(), model_keys.end(), key) != model_keys.end()) return;
    if (model_keys.size() <= 12)
      throw InputError(where + ": '" + key + "' is not a parameter of model \"" + spec.model_name() +
                       "\"; its parameters are: " + join(model_keys));
    // The drum takes every scene key: name the nearest instead of listing them all.
    std::string best;
    size_t bd = std::string::npos;
    for (const auto& k : model_keys) {
      const size_t d = edit_distance(key, k);
      if (d < bd) bd = d, best = k;
    }
    // Suggest only a near key (a typo): an unrelated word gets the list command alone.
    const bool near = bd <= std::max<size_t>(2, key.size() / 4);
    throw InputError(where + ": '" + key + "' is not a parameter of model \"" + spec.model_name() +
                     "\" (" + (near ? "did you mean '" + best + "'? " : std::string()) +
                     "'drumcal keys' lists all " + std::to_string(model_keys.size()) + ")");
  };
  for (const auto& p : spec.parameters) {
    InputParameter ip;
    ip.key = p.key;
    ip.rpm = p.rpm;
    ip.name = p.rpm ? p.key + "@" + fmt_g(*p.rpm) + "rpm" : p.key;
    ip.marginal = p.distribution;
    check_key(p.key, input_location(spec.file, p.line, "parameter.key"));
    in.params.push_back(ip);
  }
  if (!spec.fit_report.empty()) {
    const std::string& fr = spec.fit_report;
    std::ifstream f(fr);
    if (!f)
      throw InputError(input_location(spec.file, 0, "fit_report.path") + ": cannot read '" + fr +
                       "' (run the fit first, e.g. 'drumcal fit experiments/fits/case06.toml --out out/fit-case06')");
    nlohmann::json j;
    try {
      f >> j;
    } catch (const std::exception& e) {
      throw InputError(fr + ": not valid JSON: " + e.what());
    }
    if (!j.contains("parameters") || !j["parameters"].is_array() || j["parameters"].empty())
      throw InputError(fr + ": key 'parameters': missing or empty (expected [{name, rpm, value, std, bounds}, ...])");
    if (!j.contains("covariance") || !j["covariance"].is_array())
      throw InputError(fr + ": key 'covariance': missing (the fit must report its covariance)");
    const auto& jp = j["parameters"];
    const auto& jc = j["covariance"];
    const size_t m = jp.size();
    if (jc.size() != m)
      throw InputError(fr + ": key 'covariance': " + std::to_string(jc.size()) + " rows for " +
                       std::to_string(m) + " parameters");
    struct P { std::string name, key; std::optional<double> rpm; double value; std::optional<std::pair<double, double>> bounds; };
    std::vector<P> all;
    for (size_t i = 0; i < m; ++i) {
      const auto& e = jp[i];
      const std::string where = fr + ": key 'parameters[" + std::to_string(i) + "]'";
      if (!e.contains("name") || !e["name"].is_string()) throw InputError(where + ": 'name' (scene key) missing");
      if (!e.contains("value") || !e["value"].is_number()) throw InputError(where + ": 'value' missing or not a number");
      P p;
      p.key = e["name"].get<std::string>();
      if (e.contains("rpm") && !e["rpm"].is_null()) {
        if (!e["rpm"].is_number()) throw InputError(where + ": 'rpm' must be null or a speed");
        p.rpm = e["rpm"].get<double>();
      }
      p.name = p.rpm ? p.key + "@" + fmt_g(*p.rpm) + "rpm" : p.key;
      p.value = e["value"].get<double>();
      if (e.contains("bounds") && e["bounds"].is_array() && e["bounds"].size() == 2 &&
          e["bounds"][0].is_number() && e["bounds"][1].is_number())
        p.bounds = std::make_pair(e["bounds"][0].get<double>(), e["bounds"][1].get<double>());
      all.push_back(p);
    }
    std::vector<size_t> pick;
    if (spec.fit_select.empty()) {
      for (size_t i = 0; i < m; ++i) pick.push_back(i);
    } else {
      for (const auto& name : spec.fit_select) {
        size_t found = m;
        for (size_t i = 0; i < m; ++i)
          if (all[i].name == name || (all[i].key == name && !all[i].rpm)) found = i;
        if (found == m) {
          std::vector<std::string> names;
          for (const auto& p : all) names.push_back(p.name);
          throw InputError(input_location(spec.file, 0, "fit_report.parameters") + ": '" + name +
                           "' is not in " + fr + "; it has: " + join(names));
        }
        pick.push_back(found);
      }
    }
    std::vector<double> mean, cov;
    for (size_t a : pick) {
      mean.push_back(all[a].value);
      for (size_t b : pick) {
        const auto& row = jc[a];
        if (!row.is_array() || row.size() != m || !row[b].is_number())
          throw InputError(fr + ": key 'covariance[" + std::to_string(a) + "][" + std::to_string(b) +
                           "]': missing or not a number (was the covariance computed?)");
        const double c = row[b].get<double>();
        cov.push_back(spec.fit_full_covariance || a == b ? c : 0.0);
      }
    }
    try {
      in.groups.push_back(MultivariateNormal::from_covariance(mean, cov));
    } catch (const std::invalid_argument& e) {
      throw InputError(fr + ": key 'covariance': " + e.what());
    }
    for (size_t s = 0; s < pick.size(); ++s) {
      const P& p = all[pick[s]];
      for (const auto& q : in.params)
        if (q.name == p.name)
          throw InputError(input_location(spec.file, 0, "fit_report") + ": parameter '" + p.name +
                           "' is both a [[parameter]] and in the fit report");
      if (p.rpm && std::find(spec.speeds_rpm.begin(), spec.speeds_rpm.end(), *p.rpm) == spec.speeds_rpm.end())
        throw InputError(fr + ": parameter '" + p.name + "' is bound to a speed not in outputs.speeds_rpm of " + spec.file);
      check_key(p.key, fr + ": parameter '" + p.name + "'");
      InputParameter ip;
      ip.name = p.name;
      ip.key = p.key;
      ip.rpm = p.rpm;
      ip.group = 0;
      ip.group_slot = static_cast<int>(s);
      if (spec.fit_clip && p.bounds) ip.clip = p.bounds;
      in.params.push_back(ip);
    }
  }
  if (spec.method != Method::kPropagation && !in.independent())
    throw InputError(input_location(spec.file, 0, "method.name") + ": method \"" + spec.method_name() +
                     "\" needs independent inputs, but the fit report's covariance has off-diagonal "
                     "terms; use method = \"propagation\", or fit_report.covariance = \"diagonal\"");
  if (spec.model == ModelKind::kIshigami || spec.model == ModelKind::kSobolG) {
    const size_t need = spec.model == ModelKind::kIshigami ? 3 : spec.sobol_g_a.size();
    for (size_t i = 1; i <= need; ++i) {
      const std::string key = "x" + std::to_string(i);
      bool found = false;
      for (const auto& p : in.params) found = found || (p.key == key && !p.rpm);
      if (!found)
        throw InputError(input_location(spec.file, 0, "parameter") + ": model \"" + spec.model_name() +
                         "\" needs every input x1..x" + std::to_string(need) + " as an uncertain parameter; '" +
                         key + "' is missing");
    }
  }
  for (const auto& fr : spec.fail_regions)
    check_key(fr.key, input_location(spec.file, 0, "model.fail_region.key"));
  const long members = spec.members(in.k());
  if (members > kMaxStudyMembers) {
    // The design points (k doubles) and the outputs of every member, with the journal's record.
    const double bytes = static_cast<double>(members) *
                         (8.0 * in.k() + 8.0 * static_cast<double>(spec.outputs.size()) + 256.0);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3g GB", bytes / 1e9);
    throw InputError(input_location(spec.file, spec.samples_line, "method.samples") + ": " +
                     std::to_string(spec.samples) + " samples make " + std::to_string(members) + " members of method \"" +
                     spec.method_name() + "\" with " + std::to_string(in.k()) + " parameters, which would need about " +
                     buf + " of memory (allowed: at most " + std::to_string(kMaxStudyMembers) + " members)");
  }
  return in;
}

std::vector<TargetPoint> load_target_points(const StudySpec& spec) {
  std::vector<TargetPoint> out = spec.targets;
  if (spec.targets_file.empty()) return out;
  // Read only what the plot needs from the inverse/ targets format: [[speed]] tables with rpm,
  // angle_of_repose_deg and angle_sigma_deg. Everything else in the file is left to inverse/.
  const std::string text = read_input_file(spec.targets_file, spec.targets_file + ": cannot read the targets file");
  const toml::table root = parse_toml_input(text, spec.targets_file);
  const toml::array* a = root["speed"].as_array();
  if (!a)
    throw InputError(spec.targets_file + ": key 'speed': no [[speed]] tables (rpm, angle_of_repose_deg, angle_sigma_deg)");
  Reader r(spec.targets_file);
  for (size_t i = 0; i < a->size(); ++i) {
    const toml::table* t = a->get(i)->as_table();
    if (!t) continue;
    const std::string p = "speed[" + std::to_string(i) + "]";
    TargetPoint tp;
    tp.rpm = r.require_number(*t, "rpm", p + ".rpm", t);
    tp.angle_deg = r.require_number(*t, "angle_of_repose_deg", p + ".angle_of_repose_deg", t);
    tp.sigma_deg = r.number_or(*t, "angle_sigma_deg", p + ".angle_sigma_deg", 0.0);
    out.push_back(tp);
  }
  return out;
}

std::string study_fingerprint(const StudySpec& s, const StudyInputs& in) {
  nlohmann::json j;
  j["model"] = s.model_name();
  j["ishigami"] = {s.ishigami_a, s.ishigami_b};
  j["sobol_g_a"] = s.sobol_g_a;
  j["cost_ms"] = s.cost_ms;
  for (const auto& f : s.fail_regions) j["fail_regions"].push_back({f.key, f.lo, f.hi});
  if (s.model == ModelKind::kDrum) {
    j["base_scene"] = s.base_scene;
    std::ifstream f(s.base_scene, std::ios::binary);
    std::ostringstream ss;
    if (f) ss << f.rdbuf();
    j["base_scene_hash"] = fnv1a(ss.str());
  }
  for (const auto& [k, v] : s.overrides) j["overrides"].push_back({k, v});
  j["fidelity"] = s.fidelity.name;
  for (const auto& [k, v] : s.fidelity.overrides) j["fidelity_overrides"].push_back({k, v});
  for (const auto& p : in.params) {
    nlohmann::json q = {{"name", p.name}, {"key", p.key}, {"group", p.group}, {"slot", p.group_slot}};
    if (p.group < 0)
      q["dist"] = {p.marginal.kind_name(), p.marginal.p1, p.marginal.p2, p.marginal.p3, p.marginal.p4};
    if (p.clip) q["clip"] = {p.clip->first, p.clip->second};
    j["params"].push_back(q);
  }
  for (const auto& g : in.groups) j["groups"].push_back({g.mean, g.covariance});
  for (const auto& o : s.outputs) j["outputs"].push_back(o.name());
  j["method"] = s.method_name();
  j["samples"] = s.samples;
  j["seed"] = s.seed;
  j["sequence"] = static_cast<int>(s.sequence);
  j["scramble"] = static_cast<int>(s.scramble);
  j["levels"] = s.morris_levels;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(fnv1a(j.dump())));
  return buf;
}

}  // namespace drumcal::uq
