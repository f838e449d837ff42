/// drumcal check SCENE [--set key=value]...: read and validate a scene, print it resolved.
#include <iostream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "scene/scene_io.hpp"

namespace drumcal::app {

void register_check(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "check",
      "Read and validate a scene file (its base chain, --set overrides and speed-dependent "
      "table) and print the resolved scene with every key, defaults included, as TOML. Nothing "
      "is run. Exit status 2 on any error in the scene.");
  auto scene = std::make_shared<std::string>();
  auto sets = std::make_shared<std::vector<std::string>>();
  cmd->add_option("scene", *scene, "scene file (TOML)")->required();
  cmd->add_option("--set", *sets,
                  "override a key, KEY=VALUE (repeatable), e.g. --set operation.rpm=42")
      ->allow_extra_args(false);
  cmd->callback([scene, sets] {
    const Scene s = load_scene(*scene, *sets);
    std::cout << scene_to_toml(s);
  });
}

}  // namespace drumcal::app
