/// libFuzzer target: a calibration targets file as text (inverse::parse_targets). profile_csv
/// paths resolve in experiments/targets/, where the bundled DEM profile CSVs are.
#include "fuzz_common.hpp"
#include "targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text;
  if (!drumcal::fuzz::input_text(data, size, text, true)) return 0;
  drumcal::fuzz::expect_parse_or_input_error([&] {
    const auto t = drumcal::inverse::parse_targets(text, "fuzz_targets.toml",
                                                   DRUMCAL_SOURCE_ROOT "/experiments/targets");
    if (!t.speeds.empty()) (void)t.at(t.speeds.front().rpm, "fuzz");
  });
  return 0;
}
