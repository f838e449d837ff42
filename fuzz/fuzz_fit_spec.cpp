/// libFuzzer target: a fit specification as text (inverse::parse_fit_spec). Paths in it are only
/// resolved, not opened, by the parser.
#include "fit_spec.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text;
  if (!drumcal::fuzz::input_text(data, size, text, false)) return 0;
  drumcal::fuzz::expect_parse_or_input_error([&] {
    (void)drumcal::inverse::parse_fit_spec(text, "fuzz_fit.toml", DRUMCAL_SOURCE_ROOT "/experiments/fits");
  });
  return 0;
}
