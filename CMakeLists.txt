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

add_subdirectory(solver)
add_subdirectory(inverse)
add_subdirectory(uq)
add_subdirectory(app)

if(DRUMCAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
