#include "macronav/grid.hpp"

#include <cmath>

namespace macronav {

void require_finite(const Point& p, const char* what) {
  if (!std::isfinite(p.x()) || !std::isfinite(p.y()))
    throw InvalidArgument(std::string(what) + ": coordinates must be finite");
}

}  // namespace macronav
