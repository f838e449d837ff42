#pragma once
/// \file toml_input.hpp
/// The readers' one way to parse a TOML input (targets, fit spec, study spec, posterior spec,
/// tracer header): a syntax error becomes InputError("FILE:LINE: WHAT: toml++'s description").
/// Also the typed getters the readers share. Header-only, for the translation units that
/// already see toml++.
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <toml++/toml.h>

#include "common/input_error.hpp"

namespace drumcal {

inline toml::table parse_toml_input(const std::string& text, const std::string& file,
                                    const std::string& what = "TOML syntax error") {
  try {
    return toml::parse(text, file);
  } catch (const toml::parse_error& e) {
    throw InputError(input_location(file, static_cast<int>(e.source().begin.line), "") + ": " + what + ": " +
                     std::string(e.description()));
  }
}

/// The whole number a TOML value holds: an integer, or a float that is a whole number of
/// magnitude below 2^63 (people write 1e5); nullopt for anything else. toml++'s own
/// value<int64_t>() casts a float without a range check (undefined behaviour for 2e47) and
/// truncates 2.5 to 2, so the readers call this instead.
inline std::optional<long long> toml_whole_number(const toml::node* n) {
  if (n == nullptr) return std::nullopt;
  if (const auto* i = n->as_integer()) return i->get();
  if (const auto* f = n->as_floating_point()) {
    const double d = f->get();
    if (std::isfinite(d) && d == std::floor(d) && std::fabs(d) < 9.2e18) return static_cast<long long>(d);
  }
  return std::nullopt;
}

/// The line of a TOML node in its file; 0 for no node.
inline int toml_line(const toml::node* n) { return n ? static_cast<int>(n->source().begin.line) : 0; }

/// Every key of `t` is one of `allowed`; else InputError("FILE:LINE: key 'PREFIXKEY': unknown key
/// (allowed: A, B, ...)") for the first key that is not.
inline void check_toml_keys(const toml::table& t, const std::vector<std::string>& allowed, const std::string& file,
                            const std::string& prefix) {
  for (const auto& [k, v] : t) {
    bool ok = false;
    for (const auto& a : allowed) ok = ok || (a == k.str());
    if (ok) continue;
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    throw_input_error(file, toml_line(&v), prefix + std::string(k.str()), "unknown key (allowed: " + list + ")");
  }
}

/// The table `key` of `root`: nullptr when absent; InputError("FILE:LINE: key 'KEY': must be a
/// table ([KEY])") when it is not a table.
inline const toml::table* optional_toml_table(const toml::table& root, const std::string& key,
                                              const std::string& file) {
  const toml::node* n = root.get(key);
  if (!n) return nullptr;
  if (!n->is_table()) throw_input_error(file, toml_line(n), key, "must be a table ([" + key + "])");
  return n->as_table();
}

/// The whole number (toml_whole_number) `n` holds, in [lo, hi]; else InputError("FILE:LINE: key
/// 'KEY': must be an integer in [LO, HI]").
inline long long toml_integer(const toml::node* n, const std::string& file, const std::string& key, long long lo,
                              long long hi) {
  const auto v = toml_whole_number(n);
  if (!v || *v < lo || *v > hi)
    throw_input_error(file, toml_line(n), key,
                      "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return *v;
}

}  // namespace drumcal
