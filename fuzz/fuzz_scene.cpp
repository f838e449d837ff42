/// libFuzzer target: a scene file as text (parse_scene_string: TOML, schema keys, types,
/// ranges, [speed_dependent], cross-field validation). The scene is named as if it sat in
/// experiments/study/, so `base = "base.toml"` in a mutated input reads the shipped base scene.
#include "fuzz_common.hpp"
#include "scene/scene_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text;
  if (!drumcal::fuzz::input_text(data, size, text, true)) return 0;
  drumcal::fuzz::expect_parse_or_input_error([&] {
    const drumcal::Scene s =
        drumcal::parse_scene_string(text, DRUMCAL_SOURCE_ROOT "/experiments/study/fuzz_input.toml");
    // The resolved scene must print (every key) without error.
    (void)drumcal::scene_to_toml(s);
  });
  return 0;
}
