// Bindings for macronav/frontiers.hpp (placeholder until the module lands).
#include "bind_common.hpp"

namespace macronav::bind {
void bind_frontiers(py::module_& /*m*/) {}
}  // namespace macronav::bind
