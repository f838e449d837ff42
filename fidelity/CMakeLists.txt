# drumcal::fidelity — the fidelity ladder of `drumcal fidelity`: rungs of one scene evaluated by the
# drum forward model (forward/drum_model.hpp) on threads, their errors against a reference run,
# ladder.json/.csv and a picture. A client of the forward model beside the fits (inverse/) and
# the studies (uq/), in a folder of its own because it needs neither of them.
add_library(drumcal_fidelity STATIC ladder.cpp)
add_library(drumcal::fidelity ALIAS drumcal_fidelity)
target_include_directories(drumcal_fidelity PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(drumcal_fidelity
  PUBLIC drumcal_solver
  PRIVATE Threads::Threads nlohmann_json::nlohmann_json)
drumcal_set_warnings(drumcal_fidelity)
