/// libFuzzer target: a UQ study specification as text (uq::parse_study), then, for studies
/// without a fit report, resolve_inputs (method vs inputs, analytic model inputs) and the member
/// count. The design itself is not built (method.samples may be 2^30).
#include "fuzz_common.hpp"
#include "study_spec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text;
  if (!drumcal::fuzz::input_text(data, size, text, false)) return 0;
  drumcal::fuzz::expect_parse_or_input_error([&] {
    const auto spec = drumcal::uq::parse_study(text, "fuzz_study.toml", DRUMCAL_SOURCE_ROOT "/experiments/studies");
    if (!spec.fit_report.empty()) return;
    const auto inputs = drumcal::uq::resolve_inputs(spec, {});
    if (spec.members(inputs.k()) <= 0) __builtin_trap();
  });
  return 0;
}
