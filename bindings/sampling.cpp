// Bindings for macronav/sampling.hpp (placeholder until the module lands).
#include "bind_common.hpp"

namespace macronav::bind {
void bind_sampling(py::module_& /*m*/) {}
}  // namespace macronav::bind
