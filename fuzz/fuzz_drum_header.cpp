/// libFuzzer target: a PEPT drum header as text (pept::parse_drum_header, validate_header).
#include "fuzz_common.hpp"
#include "pept/tracer_data.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text;
  if (!drumcal::fuzz::input_text(data, size, text, false)) return 0;
  drumcal::fuzz::expect_parse_or_input_error([&] {
    const auto h = drumcal::pept::parse_drum_header(text, "fuzz_header.toml");
    drumcal::pept::validate_header(h, "fuzz_header.toml");
    const Eigen::Vector2d p = drumcal::pept::project(h, h.centre);
    if (!(p.allFinite())) __builtin_trap();  // a validated header projects its centre to (0, 0)
  });
  return 0;
}
