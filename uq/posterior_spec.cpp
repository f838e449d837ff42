#include "posterior_spec.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>

#include "common/input_error.hpp"
#include "common/toml_input.hpp"

namespace drumcal::uq {

namespace {

long integer(const toml::node* n, const std::string& file, const std::string& key, long lo, long hi) {
  return static_cast<long>(toml_integer(n, file, key, lo, hi));
}

double number(const toml::node* n, const std::string& file, const std::string& key, double lo, double hi,
              const std::string& range) {
  auto v = n->value<double>();
  if (!v || !std::isfinite(*v) || *v < lo || *v > hi)
    throw_input_error(file, toml_line(n), key, "must be a number (allowed: " + range + ")");
  return *v;
}

std::string choice(const toml::node* n, const std::string& file, const std::string& key,
                   const std::vector<std::string>& allowed) {
  auto v = n->value<std::string>();
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
  if (!v || std::find(allowed.begin(), allowed.end(), *v) == allowed.end())
    throw_input_error(file, toml_line(n), key, "must be one of the strings (allowed: " + list + ")");
  return *v;
}

}  // namespace

std::string blank_posterior_table(const std::string& text) {
  std::istringstream in(text);
  std::ostringstream out;
  std::string line;
  bool inside = false;
  while (std::getline(in, line)) {
    const auto first = line.find_first_not_of(" \t");
    if (first != std::string::npos && line[first] == '[' && first + 1 < line.size()) {
      const char c = line[first + 1];
      if (std::isalpha(static_cast<unsigned char>(c)) || c == '_' || c == '"' || c == '[') {
        std::size_t a = first;
        while (a < line.size() && (line[a] == '[' || line[a] == ' ')) ++a;
        const std::size_t b = line.find(']', a);
        std::string name = line.substr(a, b == std::string::npos ? std::string::npos : b - a);
        while (!name.empty() && name.back() == ' ') name.pop_back();
        inside = name == "posterior" || name.rfind("posterior.", 0) == 0;
      }
    }
    out << (inside ? "" : line) << "\n";
  }
  return out.str();
}

PosteriorSpec parse_posterior_spec(const std::string& text, const std::string& file,
                                   const std::vector<std::string>& parameter_keys) {
  PosteriorSpec s;
  const toml::table root = parse_toml_input(text, file);
  const toml::node* pn = root.get("posterior");
  if (!pn) return s;
  const toml::table* p = pn->as_table();
  if (!p) throw_input_error(file, toml_line(pn), "posterior", "must be a table ([posterior])");
  check_toml_keys(*p,
             {"design_points", "validation_points", "seed", "kernel", "nugget", "chains", "burn_in",
              "draws", "discrepancy", "discrepancy_max", "check_draws", "prior"},
             file, "posterior.");
  const std::string pre = "posterior.";
  if (auto n = p->get("design_points")) s.design_points = static_cast<int>(integer(n, file, pre + "design_points", 8, 5000));
  if (auto n = p->get("validation_points"))
    s.validation_points = static_cast<int>(integer(n, file, pre + "validation_points", 0, 5000));
  if (auto n = p->get("seed")) s.seed = static_cast<std::uint64_t>(integer(n, file, pre + "seed", 0, 2147483647));
  if (auto n = p->get("kernel"))
    s.kernel = choice(n, file, pre + "kernel", {"matern52", "squared_exponential"}) == "matern52"
                   ? Kernel::kMatern52
                   : Kernel::kSquaredExponential;
  if (auto n = p->get("nugget")) s.fit_nugget = choice(n, file, pre + "nugget", {"fixed", "fit"}) == "fit";
  if (auto n = p->get("chains")) s.chains = static_cast<int>(integer(n, file, pre + "chains", 2, 64));
  if (auto n = p->get("burn_in")) s.burn_in = integer(n, file, pre + "burn_in", 100, 10000000);
  if (auto n = p->get("draws")) s.draws = integer(n, file, pre + "draws", 100, 10000000);
  if (auto n = p->get("discrepancy")) s.discrepancy = choice(n, file, pre + "discrepancy", {"scale", "none"}) == "scale";
  if (auto n = p->get("discrepancy_max"))
    s.discrepancy_max = number(n, file, pre + "discrepancy_max", 1e-6, 1e6, "1e-6 to 1e6");
  if (auto n = p->get("check_draws")) s.check_draws = static_cast<int>(integer(n, file, pre + "check_draws", 0, 1000));

  if (const toml::node* an = p->get("prior")) {
    const toml::array* arr = an->as_array();
    if (!arr) throw_input_error(file, toml_line(an), pre + "prior", "must be [[posterior.prior]] tables");
    for (std::size_t i = 0; i < arr->size(); ++i) {
      const toml::table* t = (*arr)[i].as_table();
      const std::string tp = pre + "prior[" + std::to_string(i) + "].";
      if (!t) throw_input_error(file, toml_line(&(*arr)[i]), pre + "prior", "must be [[posterior.prior]] tables");
      check_toml_keys(*t, {"key", "kind", "mu", "sigma"}, file, tp);
      NamedPrior np;
      np.line = toml_line(t);
      const toml::node* kn = t->get("key");
      if (!kn || !kn->value<std::string>()) throw_input_error(file, np.line, tp + "key", "missing: a parameter key is required");
      np.key = *kn->value<std::string>();
      if (std::find(parameter_keys.begin(), parameter_keys.end(), np.key) == parameter_keys.end()) {
        std::string list;
        for (const auto& k : parameter_keys) list += (list.empty() ? "" : ", ") + k;
        throw_input_error(file, toml_line(kn), tp + "key", "'" + np.key + "' is not a fitted parameter (allowed: " + list + ")");
      }
      for (const auto& o : s.priors)
        if (o.key == np.key) throw_input_error(file, toml_line(kn), tp + "key", "a second prior for '" + np.key + "'");
      np.kind = "uniform";
      if (auto n = t->get("kind")) np.kind = choice(n, file, tp + "kind", {"uniform", "normal", "lognormal"});
      if (np.kind != "uniform") {
        const toml::node* mn = t->get("mu");
        const toml::node* sn = t->get("sigma");
        if (!mn) throw_input_error(file, np.line, tp + "mu", "missing: a " + np.kind + " prior needs mu and sigma");
        if (!sn) throw_input_error(file, np.line, tp + "sigma", "missing: a " + np.kind + " prior needs mu and sigma");
        np.mu = number(mn, file, tp + "mu", -1e300, 1e300, "any finite number");
        np.sigma = number(sn, file, tp + "sigma", 1e-300, 1e300, "> 0");
      }
      s.priors.push_back(np);
    }
  }
  return s;
}

}  // namespace drumcal::uq
