/// @file context.hpp
/// @brief Robot-centred context images of the belief map, the encoder's input.
#pragma once

#include "macronav/grid.hpp"

namespace macronav {

/// Largest accepted `window` and `size` (guards against accidental huge allocations).
constexpr int kMaxContextSide = 1 << 12;

/// Context value of one belief cell: known free +1, occupied -1, unknown 0; intermediate probabilities
/// (25..64, neither free nor occupied) also 0, as nothing is known for sure there.
constexpr float context_value(std::int8_t v) noexcept { return is_free(v) ? 1.0f : (is_occupied(v) ? -1.0f : 0.0f); }

/// Smallest occupied share of a pixel's area that marks it an obstacle under `keep_obstacles` (fractional
/// footprints only).
constexpr float kContextObstacleWeight = 1e-6f;

/// First cell (row or column) of a window of side `window` centred at coordinate `center`: the window is
/// snapped to whole cells, `round(center - window / 2)`, so it is off-centre by at most half a cell.
int context_window_origin(double center, int window) noexcept;

/// Renders the `window x window` cells around `center` (see context_window_origin) as context values
/// (cells outside the map are unknown, 0) and area-resamples them to `out` (`size x size`, row-major,
/// row = y): each output pixel is the area-weighted mean of the cells under its footprint, for
/// downsampling and upsampling alike. That is what OpenCV `INTER_AREA` computes (the tests compare the
/// two); a separable pass with precomputed overlap weights does it several times faster for
/// non-integer factors. An integer downsampling factor gives block means, an integer upsampling factor
/// repeats cells. The result is clamped to [-1, 1] against rounding. Only the window is read.
///
/// With `keep_obstacles`, every pixel whose footprint holds an occupied cell is -1, so walls thinner than a
/// pixel survive the downsampling instead of fading into their free surroundings. "Holds" means: any occupied
/// cell of the block for an integer factor, and an occupied area weight above kContextObstacleWeight
/// otherwise (a sliver from rounding does not count).
/// @throws InvalidArgument for an empty belief, a centre outside the map, `window` or `size` outside
///         `[1, kMaxContextSide]`, or a missing output.
void render_context(ConstOccupancyView belief, const Point& center, int window, int size, float* out,
                    bool keep_obstacles = false);

/// As above, returning a new `size x size` grid.
Grid<float> render_context(ConstOccupancyView belief, const Point& center, int window, int size,
                           bool keep_obstacles = false);

}  // namespace macronav
