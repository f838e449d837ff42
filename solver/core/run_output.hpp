#pragma once
/// \file run_output.hpp
/// Writes a run's results: DIR/result.json, DIR/profile.csv, VTK fields (last and time
/// averaged) and PNG pictures (flow pattern, profile). Every file is written atomically.
#include <string>

#include "core/simulation.hpp"
#include "mesh/drum_mesh.hpp"
#include "scene/scene.hpp"

namespace drumcal {

/// result.json as text (the keys documented in the README).
std::string result_json(const Scene& scene, const RunResult& r);
/// Writes everything the scene's outputs table asks for into dir (created if needed).
/// The last field of a run (DIR/state.json, for warm starts: `drumcal run --from DIR`).
std::string state_json(const Scene& scene, const RunResult& r);
/// Reads DIR/state.json; InputError if missing, malformed or on another grid than the scene's.
FlowField read_state(const std::string& dir, const Scene& scene);
void write_run_outputs(const std::string& dir, const Scene& scene, const RunResult& r);

}  // namespace drumcal
