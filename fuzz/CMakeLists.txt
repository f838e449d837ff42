# libFuzzer targets for the input parsers (issue 7, point 3). Added by the root CMakeLists.txt
# only with -DDRUMCAL_FUZZ=ON, in a build folder of its own configured with clang:
#   scripts/fuzz.sh            (configures build-fuzz-clang, builds, runs each target)
# Each target feeds the fuzz input to one parser as text; the parser must return or throw
# drumcal::InputError (fuzz_common.hpp), under AddressSanitizer and UndefinedBehaviorSanitizer.
#
# The targets are built from the parser sources only (listed below, with what they call), not
# from the whole drumcal libraries: the solver, Ceres and MPI code is irrelevant to parsing and
# would make the instrumented build several times longer on the 2-core machine. A parser that
# starts calling new code shows up as an undefined symbol here: add its source to the list.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "DRUMCAL_FUZZ needs clang (libFuzzer): configure with "
                      "-DCMAKE_CXX_COMPILER=clang++ (scripts/fuzz.sh does)")
endif()

set(DRUMCAL_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                       -fno-omit-frame-pointer -g)

set(root ${PROJECT_SOURCE_DIR})
add_library(drumcal_fuzz_parsers STATIC
  # scene: TOML reader, schema, validation, and the model-name lists the schema's enums use
  ${root}/solver/scene/scene_toml.cpp
  ${root}/solver/scene/scene_io.cpp
  ${root}/solver/scene/schema.cpp
  ${root}/solver/scene/choices.cpp
  ${root}/solver/closures/drag.cpp
  ${root}/solver/closures/frictional_viscosity.cpp
  ${root}/solver/closures/ktgf.cpp
  ${root}/solver/boundary/wall_model.cpp
  ${root}/solver/boundary/wall_normal_stress.cpp
  # targets (and the SHA-256 of the provenance files), PEPT drum header
  ${root}/inverse/targets.cpp
  ${root}/common/sha256.cpp
  ${root}/pept/tracer_data.cpp
  # fit spec (model names of the analytic test models)
  ${root}/inverse/fit_spec.cpp
  ${root}/inverse/analytic_models.cpp
  ${root}/solver/forward/forward_model.cpp
  # study spec
  ${root}/uq/study_spec.cpp
  ${root}/uq/distributions.cpp)
target_include_directories(drumcal_fuzz_parsers PUBLIC ${root} ${root}/solver ${root}/inverse ${root}/uq)
target_compile_options(drumcal_fuzz_parsers PUBLIC ${DRUMCAL_FUZZ_FLAGS})
target_link_options(drumcal_fuzz_parsers PUBLIC -fsanitize=address,undefined)
find_package(OpenSSL 3.0 REQUIRED COMPONENTS Crypto)
target_link_libraries(drumcal_fuzz_parsers PUBLIC Eigen3::Eigen Threads::Threads OpenSSL::Crypto
                      tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)

foreach(name scene targets fit_spec study_spec drum_header)
  add_executable(fuzz_${name} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE drumcal_fuzz_parsers)
  target_compile_definitions(fuzz_${name} PRIVATE DRUMCAL_SOURCE_ROOT="${root}")
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
endforeach()
add_custom_target(drumcal_fuzzers DEPENDS fuzz_scene fuzz_targets fuzz_fit_spec fuzz_study_spec
                                          fuzz_drum_header)
