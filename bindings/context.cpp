// Bindings for macronav/context.hpp (placeholder until the module lands).
#include "bind_common.hpp"

namespace macronav::bind {
void bind_context(py::module_& /*m*/) {}
}  // namespace macronav::bind
