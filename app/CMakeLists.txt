# The drumcal executable: CLI11 subcommands, one file each (app/cmd_<name>.cpp), registered in
# main.cpp's explicit list.
file(GLOB DRUMCAL_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(drumcal ${DRUMCAL_APP_SOURCES})
target_include_directories(drumcal PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(drumcal PRIVATE drumcal_uq drumcal_inverse drumcal_fidelity drumcal_pept drumcal_solver CLI11::CLI11
                      nlohmann_json::nlohmann_json MPI::MPI_CXX)
drumcal_set_warnings(drumcal)
# The executable lands at build/drumcal so the README commands stay short.
set_target_properties(drumcal PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
