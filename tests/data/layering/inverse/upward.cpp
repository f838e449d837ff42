// inverse/ sits below uq/: an include of a uq header is an arrow the wrong way.
#include "fit_spec.hpp"
#include "study.hpp"
