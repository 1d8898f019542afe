// Bindings for macronav/raycast.hpp (placeholder until the module lands).
#include "bind_common.hpp"

namespace macronav::bind {
void bind_raycast(py::module_& /*m*/) {}
}  // namespace macronav::bind
