// solver/ includes only itself and common/: an include of a driver closes a cycle.
#include "scene/scene.hpp"
#include "pept/tracer_data.hpp"
