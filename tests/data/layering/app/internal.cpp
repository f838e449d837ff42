// app may include the forward-model interface and common/, not the solver's internals.
#include "forward/forward_model.hpp"
#include "common/input_error.hpp"
#include "core/two_fluid_solver.hpp"
