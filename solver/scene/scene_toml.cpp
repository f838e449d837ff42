/// The TOML scene reader: the ONLY translation unit that includes toml++ (compile time, and the
/// rest of the solver stays free of the parser).
///
/// A scene file and its base chain are flattened into one map "dotted.key" -> value with the
/// file and line of each value (a child's key replaces its base's: deep merge per key), then every
/// value is checked against the schema and stored in a Scene. toml++ node copies drop their
/// source position, which is why the flat map keeps file and line itself.
#include <toml++/toml.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>

#include "common/input_file.hpp"
#include "scene/scene_io.hpp"

namespace drumcal {

void apply_override_impl(Scene& scene, const KeyInfo& key, const std::string& value,
                         const std::string& source);

namespace {

namespace fs = std::filesystem;

struct FlatEntry {
  KeyValue value;
  std::string origin;  ///< "file:line"
};
struct FlatArray {
  std::vector<double> values;
  std::string origin;
};
struct Flat {
  std::map<std::string, FlatEntry> keys;
  std::map<std::string, FlatArray> speed;  ///< [speed_dependent] entries, "rpm" included
  std::string interpolate;                 ///< speed_dependent.interpolate ("" when absent)
  std::string interpolate_origin;
};

std::string origin_of(const std::string& file, const toml::node& n) {
  return input_location(file, static_cast<int>(n.source().begin.line), "");
}

const char* node_type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table: return "table";
    case toml::node_type::array: return "array";
    case toml::node_type::string: return "string";
    case toml::node_type::integer: return "integer";
    case toml::node_type::floating_point: return "float";
    case toml::node_type::boolean: return "boolean";
    case toml::node_type::date: return "date";
    case toml::node_type::time: return "time";
    case toml::node_type::date_time: return "date-time";
    default: return "value";
  }
}

// A TOML scalar as a KeyValue; false for arrays, tables, dates and times.
bool to_key_value(const toml::node& n, KeyValue& out) {
  if (auto f = n.as_floating_point()) {
    out = KeyValue::of_float(f->get());
  } else if (auto i = n.as_integer()) {
    out = KeyValue::of_int(i->get());
  } else if (auto b = n.as_boolean()) {
    out = KeyValue::of_bool(b->get());
  } else if (auto s = n.as_string()) {
    out = KeyValue::of_string(s->get());
  } else {
    return false;
  }
  return true;
}

[[noreturn]] void unknown_key(const std::string& file, const toml::node& n,
                              const std::string& path, const std::string& what = "unknown key") {
  throw InputError(input_location(file, static_cast<int>(n.source().begin.line), path) + ": " +
                   what + " (" + key_hint(path) + ")");
}

void flatten_speed(const toml::table& t, const std::string& prefix, const std::string& file,
                   Flat& flat) {
  for (auto&& [k, node] : t) {
    const std::string path = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (auto sub = node.as_table()) {
      flatten_speed(*sub, path, file, flat);
      continue;
    }
    const std::string full = "speed_dependent." + path;
    if (path == "interpolate") {
      const auto* str = node.as_string();
      if (!str || (str->get() != "linear" && str->get() != "exact"))
        throw InputError(origin_of(file, node) + ": key '" + full + "': expected \"linear\" " +
                         "(linear in rpm between the listed speeds, never beyond them) or " +
                         "\"exact\" (only the listed speeds), got " +
                         (str ? "'" + str->get() + "'" : std::string(node_type_name(node))) +
                         " (allowed: linear, exact)");
      flat.interpolate = str->get();
      flat.interpolate_origin = origin_of(file, node);
      continue;
    }
    if (path != "rpm") {
      const KeyInfo* key = find_key(path);
      if (!key) unknown_key(file, node, path, "[speed_dependent] entry is not a scene key");
      if (key->type != KeyType::kFloat)
        throw InputError(origin_of(file, node) + ": key '" + full + "': only float keys can be " +
                         "speed-dependent ('" + path + "' is " + key->type_name() + ")");
    }
    const toml::array* arr = node.as_array();
    if (!arr || arr->empty())
      throw InputError(origin_of(file, node) + ": key '" + full +
                       "': expected a non-empty array of numbers, one per speed, got " +
                       node_type_name(node));
    FlatArray fa;
    fa.origin = origin_of(file, node);
    for (const auto& el : *arr) {
      if (auto f = el.as_floating_point())
        fa.values.push_back(f->get());
      else if (auto i = el.as_integer())
        fa.values.push_back(static_cast<double>(i->get()));
      else
        throw InputError(origin_of(file, el) + ": key '" + full +
                         "': expected numbers in the array, got " + node_type_name(el));
    }
    flat.speed[path] = std::move(fa);
  }
}

void flatten(const toml::table& t, const std::string& prefix, const std::string& file,
             Flat& flat) {
  for (auto&& [k, node] : t) {
    const std::string name(k.str());
    const std::string path = prefix.empty() ? name : prefix + "." + name;
    if (prefix.empty() && name == "base") continue;  // handled by read_chain
    if (prefix.empty() && name == "speed_dependent") {
      const toml::table* sd = node.as_table();
      if (!sd)
        throw InputError(origin_of(file, node) + ": key 'speed_dependent': expected a table");
      flatten_speed(*sd, "", file, flat);
      continue;
    }
    const KeyInfo* key = find_key(path);
    if (auto sub = node.as_table()) {
      if (key)
        throw InputError(origin_of(file, node) + ": key '" + path + "': expected " +
                         key->type_name() + ", got a table (allowed: " + key->range_text() + ")");
      flatten(*sub, path, file, flat);
      continue;
    }
    if (!key) unknown_key(file, node, path);
    FlatEntry e;
    e.origin = origin_of(file, node);
    if (!to_key_value(node, e.value))
      throw InputError(e.origin + ": key '" + path + "': expected " + key->type_name() + ", got " +
                       node_type_name(node) + " (allowed: " + key->range_text() + ")");
    flat.keys[path] = std::move(e);
  }
}

toml::table parse_toml_file(const std::string& file) {
  try {
    return toml::parse_file(file);
  } catch (const toml::parse_error& e) {
    const auto& b = e.source().begin;
    throw InputError(file + ":" + std::to_string(b.line) + ":" + std::to_string(b.column) +
                     ": TOML syntax error: " + std::string(e.description()));
  }
}

toml::table parse_toml_text(const std::string& text, const std::string& file) {
  try {
    return toml::parse(text, file);
  } catch (const toml::parse_error& e) {
    const auto& b = e.source().begin;
    throw InputError(file + ":" + std::to_string(b.line) + ":" + std::to_string(b.column) +
                     ": TOML syntax error: " + std::string(e.description()));
  }
}

// Reads `file` (or, when `text` is given, that text under the name `file`) and its base chain
// into `flat`, base first so that the child's keys win.
void read_chain(const std::string& file, std::vector<std::string>& chain, Flat& flat,
                const std::string* text = nullptr) {
  std::error_code ec;
  const std::string canon = fs::weakly_canonical(fs::path(file), ec).string();
  for (const auto& c : chain) {
    if (c == canon) {
      std::string cycle;
      for (const auto& x : chain) cycle += x + " -> ";
      throw InputError("base scene cycle: " + cycle + canon);
    }
  }
  chain.push_back(canon);
  const toml::table t = text ? parse_toml_text(*text, file) : parse_toml_file(file);
  if (const toml::node* b = t.get("base")) {
    const auto base = b->as_string();
    if (!base)
      throw InputError(origin_of(file, *b) + ": key 'base': expected a string (a scene file "
                       "path relative to this file), got " + node_type_name(*b));
    const fs::path base_path = (fs::path(file).parent_path() / base->get()).lexically_normal();
    if (const std::string why = input_file_problem(base_path.string()); !why.empty())
      throw InputError(origin_of(file, *b) + ": key 'base': base scene '" + base->get() +
                       "' named in " + file + " " + why + " (looked for " + base_path.string() +
                       ")");
    read_chain(base_path.string(), chain, flat);
  }
  flatten(t, "", file, flat);
  chain.pop_back();
}

}  // namespace

void apply_override_impl(Scene& scene, const KeyInfo& key, const std::string& value,
                         const std::string& source) {
  const bool stringy = key.type == KeyType::kString || key.type == KeyType::kEnum;
  KeyValue v;
  bool ok = false;
  if (!value.empty()) {
    try {
      const toml::table t = toml::parse("v = " + value);
      ok = to_key_value(*t.get("v"), v);
    } catch (const toml::parse_error&) {
      ok = false;
    }
  }
  if (stringy && (!ok || v.kind != KeyValue::Kind::kString)) {
    v = KeyValue::of_string(value);  // a bare word: --set numerics.mode=steady
    ok = true;
  }
  if (!ok)
    throw InputError(input_location(source, 0, key.path) + ": cannot read '" + value +
                     "' as a " + key.type_name() + " value (allowed: " + key.range_text() + ")");
  assign_key(scene, key, v, source);
}

namespace {

// The flattened chain as a Scene: keys, [speed_dependent] table, --set overrides, validation.
Scene build_scene(const Flat& flat, const std::string& path, const std::vector<std::string>& sets) {
  Scene s;
  s.source_file = path;
  for (const auto& [key, e] : flat.keys) {
    assign_key(s, *find_key(key), e.value, e.origin);
    s.key_origin[key] = e.origin;
  }

  SpeedDependentTable table;
  if (!flat.interpolate.empty() && flat.speed.find("rpm") == flat.speed.end())
    throw InputError(flat.interpolate_origin +
                     ": key 'speed_dependent.interpolate': the [speed_dependent] table needs "
                     "rpm = [...], the speeds to interpolate between");
  table.linear = flat.interpolate == "linear";
  if (!flat.speed.empty()) {
    const auto rpm = flat.speed.find("rpm");
    if (rpm == flat.speed.end())
      throw InputError(flat.speed.begin()->second.origin +
                       ": key 'speed_dependent.rpm': the [speed_dependent] table needs "
                       "rpm = [...], the speeds its arrays refer to");
    table.rpm = rpm->second.values;
    table.origin = rpm->second.origin;
    const KeyInfo* rpm_key = find_key("operation.rpm");
    for (size_t i = 0; i < table.rpm.size(); ++i) {
      if (!rpm_key->in_range(table.rpm[i]))
        throw InputError(table.origin + ": key 'speed_dependent.rpm': " +
                         format_double(table.rpm[i]) + " is outside " + rpm_key->range_text());
      for (size_t j = 0; j < i; ++j)
        if (table.rpm[j] == table.rpm[i])
          throw InputError(table.origin + ": key 'speed_dependent.rpm': speed " +
                           format_double(table.rpm[i]) + " is listed twice");
    }
    for (const auto& [key, a] : flat.speed) {
      if (key == "rpm") continue;
      if (a.values.size() != table.rpm.size())
        throw InputError(a.origin + ": key 'speed_dependent." + key + "': " +
                         std::to_string(a.values.size()) + " values for " +
                         std::to_string(table.rpm.size()) + " speeds in speed_dependent.rpm");
      // Check every listed value against the key's range now, not only the one in use.
      Scene probe;
      for (double x : a.values) assign_key(probe, *find_key(key), KeyValue::of_float(x), a.origin);
      table.values.push_back({key, a.values, a.origin, false});
    }
  }

  // --set overrides (the table is applied once, after them, for the final operation.rpm).
  for (const auto& kv : sets) apply_set(s, kv);
  for (auto& v : table.values) {
    const auto it = s.key_origin.find(v.key);
    if (it != s.key_origin.end() && it->second.rfind("--set", 0) == 0) v.overridden = true;
  }
  s.speed_dependent = std::move(table);
  apply_speed_dependent(s);
  validate_scene(s, path);
  return s;
}

}  // namespace

Scene load_scene(const std::string& path, const std::vector<std::string>& sets) {
  if (const std::string why = input_file_problem(path); !why.empty())
    throw InputError("scene file '" + path + "' " + why);
  {
    // A scene names at least one key (or its base): an empty or truncated file is no scene.
    std::ifstream in(path, std::ios::binary);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (text.find('=') == std::string::npos)
      throw InputError(input_location(path, 0, "") + ": the scene file holds no key (allowed: a TOML "
                       "file with at least one key, e.g. base = \"base.toml\" or title = \"...\")");
  }
  Flat flat;
  std::vector<std::string> chain;
  read_chain(path, chain, flat);
  return build_scene(flat, path, sets);
}

Scene parse_scene_string(const std::string& text, const std::string& name) {
  Flat flat;
  std::vector<std::string> chain;
  read_chain(name, chain, flat, &text);
  return build_scene(flat, name, {});
}

}  // namespace drumcal
