cmake_minimum_required(VERSION 3.25)
project(drumcal VERSION 0.1.0 LANGUAGES CXX)

# ---------------------------------------------------------------------------
# Options (prefixed, MFEM style)
# ---------------------------------------------------------------------------
option(DRUMCAL_BUILD_TESTS "Build the test suite" ON)
option(DRUMCAL_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
option(DRUMCAL_SANITIZERS "Build with AddressSanitizer and UBSan" OFF)
option(DRUMCAL_FUZZ "Build libFuzzer targets (needs clang)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

include(cmake/warnings.cmake)
include(cmake/sanitizers.cmake)

# ---------------------------------------------------------------------------
# Dependencies: Debian 12 packages, config mode, versions pinned to Debian's
# ---------------------------------------------------------------------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SUNDIALS 6.4 REQUIRED)
find_package(Ceres 2.1 REQUIRED)
find_package(NLopt 2.7 REQUIRED)
find_package(MPI REQUIRED COMPONENTS CXX)
find_package(tomlplusplus 3.3 REQUIRED)
find_package(CLI11 2.1 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Threads REQUIRED)
# SuiteSparse KLU (libsuitesparse-dev, already a dependency of libceres-dev): the sparse LU of the
# solver's segregated systems. Debian 12 ships no CMake config for SuiteSparse 5, so find it here.
find_path(KLU_INCLUDE_DIR klu.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(KLU_LIBRARY klu REQUIRED)
find_library(BTF_LIBRARY btf REQUIRED)
find_library(AMD_LIBRARY amd REQUIRED)
find_library(COLAMD_LIBRARY colamd REQUIRED)
find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig REQUIRED)
add_library(drumcal_klu INTERFACE)
target_include_directories(drumcal_klu SYSTEM INTERFACE ${KLU_INCLUDE_DIR})
target_link_libraries(drumcal_klu INTERFACE ${KLU_LIBRARY} ${BTF_LIBRARY} ${AMD_LIBRARY}
                      ${COLAMD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY})

add_subdirectory(common)
add_subdirectory(solver)
add_subdirectory(fidelity)
add_subdirectory(pept)
add_subdirectory(inverse)
add_subdirectory(uq)
add_subdirectory(app)
if(DRUMCAL_FUZZ)
  add_subdirectory(fuzz)
endif()

if(DRUMCAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
