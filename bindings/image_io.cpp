// Bindings for macronav/image_io.hpp (placeholder until the module lands).
#include "bind_common.hpp"

namespace macronav::bind {
void bind_image_io(py::module_& /*m*/) {}
}  // namespace macronav::bind
