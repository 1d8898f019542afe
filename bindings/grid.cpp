// Occupancy constants shared by every module.
#include "bind_common.hpp"

namespace macronav::bind {
void bind_grid(py::module_& m) {
  m.attr("UNKNOWN") = static_cast<int>(kUnknown);
  m.attr("FREE") = static_cast<int>(kFree);
  m.attr("OCCUPIED") = static_cast<int>(kOccupied);
  m.attr("FREE_THRESHOLD") = static_cast<int>(kFreeThreshold);
  m.attr("OCCUPIED_THRESHOLD") = static_cast<int>(kOccupiedThreshold);
}
}  // namespace macronav::bind
