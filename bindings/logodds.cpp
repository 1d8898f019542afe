// Bindings for macronav/logodds.hpp (placeholder until the module lands).
#include "bind_common.hpp"

namespace macronav::bind {
void bind_logodds(py::module_& /*m*/) {}
}  // namespace macronav::bind
