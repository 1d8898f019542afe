// Bindings for macronav/distance.hpp (placeholder until the module lands).
#include "bind_common.hpp"

namespace macronav::bind {
void bind_distance(py::module_& /*m*/) {}
}  // namespace macronav::bind
