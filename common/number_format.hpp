#pragma once
/// \file number_format.hpp
/// Numbers in text outputs and JSON, one rule each, for every writer of CSV files, reports and
/// JSON documents.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>

namespace drumcal {

/// v with `digits` significant digits ("%.*g"); "" when v is not finite, so that a CSV cell of
/// a missing value is empty.
inline std::string format_g_or_empty(double v, int digits) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

/// v as a stream prints it with `digits` significant digits (shortest of fixed and scientific,
/// no trailing zeros: "0.5", "1e+20", "nan"): the form of numbers in messages.
inline std::string format_significant(double v, int digits) {
  std::ostringstream os;
  os.precision(digits);
  os << v;
  return os.str();
}

/// v as a JSON number; null when v is not finite (JSON has no nan or inf).
template <class Json = nlohmann::json>
Json json_number(double v) {
  return std::isfinite(v) ? Json(v) : Json(nullptr);
}

}  // namespace drumcal
