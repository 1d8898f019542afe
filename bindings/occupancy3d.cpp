// Bindings for macronav/occupancy3d.hpp (placeholder until the module lands).
#include "bind_common.hpp"

namespace macronav::bind {
void bind_occupancy3d(py::module_& /*m*/) {}
}  // namespace macronav::bind
