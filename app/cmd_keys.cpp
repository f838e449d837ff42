/// drumcal keys [--markdown]: list every scene key with type, default, range and doc.
#include <iostream>
#include <string>

#include "commands.hpp"
#include "scene/scene_io.hpp"

namespace drumcal::app {

namespace {
std::string md_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '|') o += "\\";
    o += c;
  }
  return o;
}
}  // namespace

void register_keys(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "keys",
      "List every scene key (the paths scene files, --set, fit and study specs use) with its "
      "type, default, allowed range, unit and meaning.");
  auto markdown = std::make_shared<bool>(false);
  cmd->add_flag("--markdown", *markdown, "print a Markdown table (as in the README)");
  cmd->callback([markdown] {
    if (*markdown) {
      std::cout << "| key | type | default | allowed | meaning |\n"
                   "| --- | --- | --- | --- | --- |\n";
      for (const auto& k : scene_keys())
        std::cout << "| `" << k.path << "` | " << k.type_name() << " | `"
                  << md_escape(k.default_text()) << "` | " << md_escape(k.range_text()) << " | "
                  << md_escape(k.doc) << " |\n";
      return;
    }
    for (const auto& k : scene_keys()) {
      std::cout << k.path << "  (" << k.type_name() << ", default " << k.default_text()
                << ", allowed " << k.range_text() << ")\n    " << k.doc << "\n";
    }
  });
}

}  // namespace drumcal::app
