#pragma once
/// \file toml_input.hpp
/// The readers' one way to parse a TOML input (targets, fit spec, study spec, posterior spec,
/// tracer header): a syntax error becomes InputError("FILE:LINE: WHAT: toml++'s description").
/// Header-only, for the translation units that already see toml++.
#include <cmath>
#include <optional>
#include <string>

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

}  // namespace drumcal
