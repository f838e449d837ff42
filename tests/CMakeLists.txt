# Tests: one GoogleTest executable per folder, labelled after the folder (unit, verification,
# regression, inverse, uq, mpi, slow). Long tests go in tests/slow (label "slow"); CI
# runs everything except "slow" (ctest -LE slow).
find_package(GTest 1.12 REQUIRED)
include(GoogleTest)

set(DRUMCAL_SOURCE_ROOT ${PROJECT_SOURCE_DIR})
set(DRUMCAL_BINARY ${PROJECT_BINARY_DIR}/drumcal)

function(drumcal_test_folder folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cpp)
  if(NOT sources)
    return()
  endif()
  set(target drumcal_${folder}_tests)
  add_executable(${target} ${sources})
  # the project root too, so tests may name a library header by its folder ("inverse/targets.hpp")
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR})
  target_link_libraries(${target} PRIVATE drumcal_uq drumcal_inverse drumcal_fidelity drumcal_pept drumcal_solver GTest::gtest_main
                        nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
  target_compile_definitions(${target} PRIVATE
    DRUMCAL_SOURCE_ROOT="${DRUMCAL_SOURCE_ROOT}" DRUMCAL_BINARY="${DRUMCAL_BINARY}"
    DRUMCAL_SHARED_ROOT="${DRUMCAL_SOURCE_ROOT}/../shared")
  add_dependencies(${target} drumcal)
  drumcal_set_warnings(${target})
  gtest_discover_tests(${target} TEST_PREFIX "${folder}." PROPERTIES LABELS ${folder}
                       DISCOVERY_TIMEOUT 60)
endfunction()

foreach(folder unit verification regression inverse uq mpi slow)
  drumcal_test_folder(${folder})
endforeach()

# The layering rule (cmake/check_includes.cmake): on the tree, and on fixtures that break it
# (each of the three arrows must be reported, and nothing else).
set(check_includes ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/cmake/check_includes.cmake)
add_test(NAME layering.include_rule COMMAND ${check_includes})
add_test(NAME layering.check_finds_violations
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -DFIXTURES=${CMAKE_CURRENT_SOURCE_DIR}/data/layering
                 -P ${PROJECT_SOURCE_DIR}/cmake/check_includes.cmake)
set_tests_properties(layering.include_rule layering.check_finds_violations PROPERTIES LABELS unit)
set_tests_properties(layering.check_finds_violations PROPERTIES PASS_REGULAR_EXPRESSION
  "solver/cycle.cpp:3: folder 'solver' includes 'pept/tracer_data.hpp'.*inverse/upward.cpp:3: folder 'inverse' includes 'uq/study.hpp'.*app/internal.cpp:4: folder 'app' includes solver-internal header 'core/two_fluid_solver.hpp'.*layering: 3 include\\(s\\) break the rule")
