# drumcal::solver — the forward model: scene, closures, mesh, two-fluid solver, diagnostics,
# output. Depends on Eigen and SUNDIALS; toml++ only in scene/scene_toml.cpp (private).
# Code outside solver/ includes only the headers listed in public_headers.txt (test
# layering.include_rule, cmake/check_includes.cmake).
file(GLOB_RECURSE DRUMCAL_SOLVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(drumcal_solver STATIC ${DRUMCAL_SOLVER_SOURCES})
add_library(drumcal::solver ALIAS drumcal_solver)
target_include_directories(drumcal_solver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(drumcal_solver
  PUBLIC drumcal_common Eigen3::Eigen Threads::Threads
  PRIVATE drumcal_klu SUNDIALS::kinsol_shared SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared
          SUNDIALS::sunlinsolspgmr_shared tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)
drumcal_set_warnings(drumcal_solver)
