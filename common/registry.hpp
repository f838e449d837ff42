#pragma once
/// \file registry.hpp
/// One menu of named choices: a model family (drag, frictional viscosity, wall) or a scheme
/// (convection, granular temperature form). Each entry has a canonical name, optional aliases
/// (other spellings accepted for it) and a value: a factory of the model or an enumerator. Every
/// selectable family of the scene is one Registry, so every family accepts aliases the same way
/// and reports an unknown name the same way, listing the canonical names in the project's format
/// "unknown NAME 'x' (allowed: a, b, c)".
///
/// Entries are listed explicitly where the family is defined (no static self-registration), so
/// a reader finds every model of a family in one place.
#include <algorithm>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace drumcal {

template <class Value>
class Registry {
 public:
  struct Entry {
    Entry(std::string n, Value v, std::vector<std::string> a = std::vector<std::string>())
        : name(std::move(n)), value(std::move(v)), aliases(std::move(a)) {}
    std::string name;                  ///< canonical name: what resolved scenes write
    Value value;                       ///< factory or enumerator
    std::vector<std::string> aliases;  ///< other accepted spellings of the same entry
  };

  /// `what` names the family in errors ("drag model"). A name or alias given twice is a
  /// programming error (std::logic_error).
  Registry(std::string what, std::vector<Entry> entries)
      : what_(std::move(what)), entries_(std::move(entries)) {
    std::vector<std::string> seen;
    for (const Entry& e : entries_) {
      seen.push_back(e.name);
      for (const std::string& a : e.aliases) seen.push_back(a);
    }
    std::sort(seen.begin(), seen.end());
    const auto dup = std::adjacent_find(seen.begin(), seen.end());
    if (dup != seen.end())
      throw std::logic_error(what_ + " registry: the name '" + *dup + "' is listed twice");
  }

  /// The entry of a canonical name or alias, nullptr if there is none.
  const Entry* find(const std::string& name) const {
    for (const Entry& e : entries_) {
      if (e.name == name) return &e;
      if (std::find(e.aliases.begin(), e.aliases.end(), name) != e.aliases.end()) return &e;
    }
    return nullptr;
  }
  /// The entry of `name`; std::invalid_argument "unknown <what> 'name' (allowed: ...)" if none.
  const Entry& at(const std::string& name) const {
    if (const Entry* e = find(name)) return *e;
    throw std::invalid_argument("unknown " + what_ + " '" + name + "' (allowed: " + allowed() +
                                ")");
  }
  const Value& get(const std::string& name) const { return at(name).value; }
  /// The canonical name of a name or alias (throws like at()).
  const std::string& canonical(const std::string& name) const { return at(name).name; }

  /// Canonical names, in the order listed.
  std::vector<std::string> names() const {
    std::vector<std::string> n;
    for (const Entry& e : entries_) n.push_back(e.name);
    return n;
  }
  /// (alias, canonical name) pairs, sorted by alias.
  std::vector<std::pair<std::string, std::string>> aliases() const {
    std::vector<std::pair<std::string, std::string>> a;
    for (const Entry& e : entries_)
      for (const std::string& s : e.aliases) a.emplace_back(s, e.name);
    std::sort(a.begin(), a.end());
    return a;
  }
  /// "a, b, c": the canonical names as the errors list them.
  std::string allowed() const {
    std::string s;
    for (const std::string& n : names()) s += (s.empty() ? "" : ", ") + n;
    return s;
  }
  const std::string& what() const { return what_; }

 private:
  std::string what_;
  std::vector<Entry> entries_;
};

}  // namespace drumcal
