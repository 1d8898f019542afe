/// @file macronav.hpp
/// @brief Umbrella header of the MacroNav map core.
#pragma once

#include "macronav/context.hpp"
#include "macronav/distance.hpp"
#include "macronav/frontiers.hpp"
#include "macronav/geodesic.hpp"
#include "macronav/graph.hpp"
#include "macronav/grid.hpp"
#include "macronav/image_io.hpp"
#include "macronav/logodds.hpp"
#include "macronav/mapgen.hpp"
#include "macronav/occupancy3d.hpp"
#include "macronav/random.hpp"
#include "macronav/raycast.hpp"
#include "macronav/sampling.hpp"
#include "macronav/version.hpp"
