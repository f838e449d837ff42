#pragma once
/// \file parameter_key.hpp
/// The rule the commands that vary scene keys (fit, ensemble) apply to a parameter's key: it
/// names a float scene key.
#include <string>

#include "common/input_error.hpp"
#include "scene/schema.hpp"

namespace drumcal::app {

/// The scene key `key` names; InputError("WHERE: ...") when it names none, or a key that is not a
/// float ("... only float scene keys can VARIED_AS", e.g. VARIED_AS = "be fitted").
inline const KeyInfo& float_parameter_key(const std::string& key, const std::string& where,
                                          const std::string& varied_as) {
  const KeyInfo* k = find_key(key);
  if (!k) throw InputError(where + ": '" + key + "' is not a scene key (" + key_hint(key) + ")");
  if (k->type != KeyType::kFloat)
    throw InputError(where + ": '" + key + "' is a " + k->type_name() + " key; only float scene keys can " +
                     varied_as);
  return *k;
}

}  // namespace drumcal::app
