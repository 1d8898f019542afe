// Bindings for macronav/mapgen.hpp (placeholder until the module lands).
#include "bind_common.hpp"

namespace macronav::bind {
void bind_mapgen(py::module_& /*m*/) {}
}  // namespace macronav::bind
