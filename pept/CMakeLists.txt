# drumcal::pept — PEPT processing for `drumcal targets`: tracer trajectories and their drum
# header, the Lagrangian-to-Eulerian map on the solver's grid, and the targets (angle of repose,
# profile) measured with the solver's diagnostics (diagnostics/bed_diagnostics.hpp).
add_library(drumcal_pept STATIC tracer_data.cpp lagrangian_eulerian.cpp pept_targets.cpp)
add_library(drumcal::pept ALIAS drumcal_pept)
target_include_directories(drumcal_pept PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(drumcal_pept
  PUBLIC drumcal_solver
  PRIVATE tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)
drumcal_set_warnings(drumcal_pept)
