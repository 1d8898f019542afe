// Bindings for macronav/geodesic.hpp (placeholder until the module lands).
#include "bind_common.hpp"

namespace macronav::bind {
void bind_geodesic(py::module_& /*m*/) {}
}  // namespace macronav::bind
