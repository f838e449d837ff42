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
