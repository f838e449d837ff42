#pragma once
/// \file drum_model.hpp
/// The drum forward model: a base scene plus overrides, evaluated by the two-fluid solver.
/// This is the only solver entry point inverse/ and uq/ need besides forward_model.hpp.
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "forward/forward_model.hpp"

namespace drumcal {

/// Builds the drum model from a scene file (validated now; throws InputError on bad input).
/// `overrides` are applied like `--set key=value` before every evaluation; a Case's parameters
/// and the Fidelity's overrides come on top, in that order (fidelity first, then parameters).
std::unique_ptr<ForwardModel> make_drum_model(
    const std::string& scene_file,
    const std::vector<std::pair<std::string, std::string>>& overrides = {});

/// Checks now, rather than in the first forward run, that a fidelity's overrides, and its
/// cold_overrides on top of them, are scene keys with valid values on the scene file with
/// `overrides` applied. InputError otherwise, naming "<spec_file>: [fidelity] overrides" (or
/// cold_overrides), the key and its allowed range. Used by `drumcal fit` and `drumcal ensemble`.
void validate_drum_fidelity(const std::string& scene_file,
                            const std::vector<std::pair<std::string, std::string>>& overrides,
                            const Fidelity& fidelity, const std::string& spec_file);

}  // namespace drumcal
