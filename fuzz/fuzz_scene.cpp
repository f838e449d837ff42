/// libFuzzer target: a scene file as text (parse_scene_string: TOML, schema keys, types,
/// ranges, [speed_dependent], cross-field validation). The scene is named as if it sat in
/// experiments/study/, so `base = "base.toml"` in a mutated input reads the shipped base scene.
#include "fuzz_common.hpp"
#include "scene/scene_io.hpp"

#include <sstream>

namespace {
// scene_to_toml's comment lines name the source file and line, which differ between the two.
std::string without_comments(const std::string& toml) {
  std::istringstream in(toml);
  std::string line, out;
  while (std::getline(in, line))
    if (line.rfind('#', 0) != 0) out += line + "\n";
  return out;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text;
  if (!drumcal::fuzz::input_text(data, size, text, true)) return 0;
  drumcal::fuzz::expect_parse_or_input_error([&] {
    const std::string name = DRUMCAL_SOURCE_ROOT "/experiments/study/fuzz_input.toml";
    const drumcal::Scene s = drumcal::parse_scene_string(text, name);
    // A scene that was accepted prints (every key) as TOML that reads back, and prints the same
    // again (the property `drumcal check` relies on: its output is a valid scene file).
    const std::string printed = drumcal::scene_to_toml(s);
    drumcal::Scene again;
    try {
      again = drumcal::parse_scene_string(printed, name);
    } catch (const drumcal::InputError&) {
      __builtin_trap();  // scene_to_toml wrote something its own reader rejects
    }
    if (without_comments(drumcal::scene_to_toml(again)) != without_comments(printed)) __builtin_trap();
  });
  return 0;
}
