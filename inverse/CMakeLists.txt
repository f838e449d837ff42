# drumcal::inverse — parameter identification (targets, fit specs, Ceres and NLopt optimisers,
# evaluation engine, covariance). Sees the forward model only through forward/forward_model.hpp.
file(GLOB_RECURSE DRUMCAL_INVERSE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(drumcal_inverse STATIC ${DRUMCAL_INVERSE_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/../solver/forward/forward_model.hpp)
add_library(drumcal::inverse ALIAS drumcal_inverse)
target_include_directories(drumcal_inverse PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(drumcal_inverse
  PUBLIC drumcal_solver
  PRIVATE Ceres::ceres NLopt::nlopt tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)
drumcal_set_warnings(drumcal_inverse)
