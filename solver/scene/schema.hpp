#pragma once
/// \file schema.hpp
/// The scene key schema: one table (schema.cpp) of every key a scene file or `--set` may name,
/// with its type, default, allowed range, unit, documentation and the Scene member it sets.
/// `drumcal keys` prints it; the README's key table is generated from it.
///
/// Units are converted at the door: a key whose name ends in `_deg` is read in degrees and
/// stored in radians (KeyInfo::to_si); operation.rpm stays in rpm in the Scene
/// (OperationSpec::omega() gives rad/s). Everything else is SI in the file already.
///
/// No toml++ here: the TOML reader (scene_toml.cpp) converts TOML nodes into KeyValue first.
#include <limits>
#include <string>
#include <vector>

#include "scene/scene.hpp"

namespace drumcal {

enum class KeyType { kFloat, kInt, kBool, kString, kEnum };

/// A value as read from a file or the command line, before it is checked against a key.
struct KeyValue {
  enum class Kind { kFloat, kInt, kBool, kString } kind = Kind::kFloat;
  double f = 0.0;
  long long i = 0;
  bool b = false;
  std::string s;
  static KeyValue of_float(double v) { KeyValue k; k.kind = Kind::kFloat; k.f = v; return k; }
  static KeyValue of_int(long long v) { KeyValue k; k.kind = Kind::kInt; k.i = v; return k; }
  static KeyValue of_bool(bool v) { KeyValue k; k.kind = Kind::kBool; k.b = v; return k; }
  static KeyValue of_string(std::string v) {
    KeyValue k;
    k.kind = Kind::kString;
    k.s = std::move(v);
    return k;
  }
  const char* kind_name() const;  ///< "float", "integer", "boolean", "string"
  std::string text() const;       ///< the value as TOML text
};

struct KeyInfo {
  std::string path;  ///< dotted key path, e.g. "models.friction.k_lo"
  KeyType type = KeyType::kFloat;
  std::string unit;  ///< unit of the value in the file ("m", "deg", "rpm", "-", ...)
  std::string doc;   ///< one line: what it is, with its equation where there is one
  /// Allowed range for float and int keys, in file units. Infinite ends mean unbounded.
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false;  ///< true: lo itself is excluded
  bool hi_open = false;  ///< true: hi itself is excluded
  std::vector<std::string> choices;  ///< allowed (canonical) names of an enum key
  std::vector<std::pair<std::string, std::string>> aliases;  ///< (alias, canonical name) of an enum key
  double to_si = 1.0;                ///< Scene member = file value * to_si (pi/180 for _deg keys)
  /// Accessors of the Scene member (exactly one is set, matching `type`).
  double* (*f)(Scene&) = nullptr;
  int* (*i)(Scene&) = nullptr;
  bool* (*b)(Scene&) = nullptr;
  std::string* (*s)(Scene&) = nullptr;  ///< string and enum keys

  const char* type_name() const;  ///< "float", "int", "bool", "string", "enum"
  std::string range_text() const;  ///< "(0, 1)", "[0, 90) deg", "one of: a, b", "any string"
  std::string default_text() const;  ///< the default (of a default-constructed Scene) as TOML
  bool in_range(double v) const;
};

/// Every scene key, in the order `drumcal keys` and scene_to_toml print them.
const std::vector<KeyInfo>& scene_keys();
/// The key with this exact path, or nullptr.
const KeyInfo* find_key(const std::string& path);
/// The valid key nearest to `path` (Levenshtein distance, with a bonus for a matching suffix:
/// "friction.k_lo" suggests "models.friction.k_lo").
std::string nearest_key(const std::string& path);
/// The hint for an unknown key: "did you mean 'K'? 'drumcal keys' lists all" when the nearest
/// key K is really near (a typo, a missing table, a truncation, the right leaf under a wrong
/// table), else only "'drumcal keys' lists all".
std::string key_hint(const std::string& path);
/// Levenshtein edit distance (insert, delete, substitute = 1). Written by hand: 15 lines, and no
/// installed library offers it.
size_t edit_distance(const std::string& a, const std::string& b);

/// Checks `v` against `key` (type, range, enum) and stores it in the Scene member (converting
/// degrees to radians). `where` is the location for the message ("case.toml:12" or "--set");
/// errors throw InputError "WHERE: key 'K': ...". Thread-safe (touches only `scene`).
void assign_key(Scene& scene, const KeyInfo& key, const KeyValue& v, const std::string& where);

/// The member's current value as TOML text, in file units (radians back to degrees).
std::string key_value_text(const Scene& scene, const KeyInfo& key);
/// The member's current value in file units (float and int keys only).
double key_number(const Scene& scene, const KeyInfo& key);

/// Shortest decimal text that reads back to exactly `v`, always with a '.' or an exponent so
/// that TOML reads it as a float.
std::string format_double(double v);

}  // namespace drumcal
