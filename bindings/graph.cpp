// Bindings for macronav/graph.hpp (placeholder until the module lands).
#include "bind_common.hpp"

namespace macronav::bind {
void bind_graph(py::module_& /*m*/) {}
}  // namespace macronav::bind
