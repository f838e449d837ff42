# drumcal::common — what solver, inverse, uq and the drivers all use and that is not physics:
# input errors, all-or-nothing files and output folders, the progress line, provenance of
# outputs, hashing (OpenSSL's libcrypto), PNG pictures through gnuplot.
find_package(OpenSSL 3.0 REQUIRED COMPONENTS Crypto)

# Versions of the libraries found at configure time, for the provenance block.
# drumcal_header_version(OUT HEADER PREFIX): "MAJOR.MINOR.PATCH" from the header's
# #define PREFIX_{MAIN,MAJOR}_VERSION, _{SUB,MINOR}_VERSION, _{SUBSUB,RELEASE}_VERSION lines.
function(drumcal_header_version out header prefix)
  file(STRINGS ${header} lines REGEX "#define ${prefix}_(MAIN|MAJOR|SUB|MINOR|SUBSUB|RELEASE)_VERSION +[0-9]")
  set(v "")
  foreach(line IN LISTS lines)
    string(REGEX REPLACE ".*VERSION +([0-9]+).*" "\\1" n "${line}")
    if(v STREQUAL "")
      set(v "${n}")
    else()
      string(APPEND v ".${n}")
    endif()
  endforeach()
  set(${out} "${v}" PARENT_SCOPE)
endfunction()
drumcal_header_version(DRUMCAL_KLU_VERSION ${KLU_INCLUDE_DIR}/klu.h KLU)
# Open MPI's own version from its mpi.h (FindMPI gives only the MPI standard it implements).
set(DRUMCAL_MPI_VERSION "MPI ${MPI_CXX_VERSION}")
find_file(DRUMCAL_MPI_H mpi.h PATHS ${MPI_CXX_INCLUDE_DIRS} NO_DEFAULT_PATH)
if(DRUMCAL_MPI_H)
  drumcal_header_version(ompi ${DRUMCAL_MPI_H} OMPI)
  if(NOT ompi STREQUAL "")
    set(DRUMCAL_MPI_VERSION "Open MPI ${ompi}")
  endif()
endif()
set(generated ${CMAKE_CURRENT_BINARY_DIR}/generated)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/build_info.hpp.in ${generated}/build_info.hpp @ONLY)
# The git revision is read at every build, not only at configure time.
add_custom_target(drumcal_git_revision
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${generated}/git_revision.cpp
          -P ${CMAKE_CURRENT_SOURCE_DIR}/git_revision.cmake
  BYPRODUCTS ${generated}/git_revision.cpp
  COMMENT "git revision for the provenance block")

add_library(drumcal_common STATIC atomic_file.cpp gnuplot.cpp output_folder.cpp progress.cpp sha256.cpp provenance.cpp
            ${generated}/git_revision.cpp)
add_library(drumcal::common ALIAS drumcal_common)
add_dependencies(drumcal_common drumcal_git_revision)
target_include_directories(drumcal_common PUBLIC ${PROJECT_SOURCE_DIR} PRIVATE ${generated})
target_link_libraries(drumcal_common PUBLIC nlohmann_json::nlohmann_json PRIVATE OpenSSL::Crypto)
drumcal_set_warnings(drumcal_common)
