/// @file macronav.hpp
/// @brief Umbrella header of the MacroNav map core.
#pragma once

#include "macronav/grid.hpp"
#include "macronav/version.hpp"
#include "macronav/raycast.hpp"
#include "macronav/mapgen.hpp"
#include "macronav/image_io.hpp"
#include "macronav/frontiers.hpp"
#include "macronav/graph.hpp"
#include "macronav/distance.hpp"
#include "macronav/sampling.hpp"
#include "macronav/geodesic.hpp"
#include "macronav/context.hpp"
#include "macronav/random.hpp"
#include "macronav/logodds.hpp"
#include "macronav/occupancy3d.hpp"
