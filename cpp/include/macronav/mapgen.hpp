/// @file mapgen.hpp
/// @brief Seeded procedural building layouts ("dungeon" rooms and corridors, "field" scattered obstacles).
///
/// Every generator is deterministic on every platform: it draws from a SplitMix64 stream with integer
/// arithmetic for all random choices (no `std::*_distribution`, whose output differs between standard
/// libraries). The map border is always occupied, and exactly one 4-connected free region remains
/// (smaller pockets are filled), so every free cell is reachable from every other.
#pragma once

#include <cmath>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "macronav/grid.hpp"
#include "macronav/random.hpp"

namespace macronav {

/// The portable SplitMix64 stream plus the draws that the generators and the simulated sensors need.
class MapRng : public SplitMix64 {
 public:
  using SplitMix64::SplitMix64;
  /// Uniform integer in `[lo, hi]` (requires lo <= hi).
  int uniform_int(int lo, int hi) noexcept {
    return lo + static_cast<int>(below(static_cast<std::uint64_t>(static_cast<std::int64_t>(hi) - lo + 1)));
  }
  /// Standard normal draw (Box-Muller).
  double normal() noexcept {
    const double u1 = 1.0 - uniform(), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
};

/// Parameters of the "dungeon" style (all lengths in cells). Defaults match dungeon-nav at 0.2 m/cell.
struct DungeonParams {
  int rooms = 0;               ///< target room count; 0 = scale with the map area (9 on 640 x 480)
  int room_min = 48;           ///< smallest room side
  int room_max = 112;          ///< largest room side
  int corridor_width = 32;     ///< corridor (and doorway) width
  int wall_thickness = 16;     ///< minimum solid wall between two rooms
  int margin = 16;             ///< occupied band along the map border (the "outside")
  int snap = 16;               ///< rooms and corridors lie on a lattice of this pitch (1 = none)
  double loopiness = 0.3;      ///< probability of each extra corridor beyond the spanning tree (0..1)
  int dead_ends = 2;           ///< corridor stubs that lead nowhere
  double clutter = 0.0;        ///< expected number of obstacle blocks per room
  int clutter_size = 8;        ///< side of one obstacle block
};

/// Parameters of the "field" style: an open walled area with scattered box and disc obstacles.
struct FieldParams {
  int border = 8;              ///< occupied band along the map border
  int obstacles = 0;           ///< obstacle count; 0 = scale with the map area (60 on 640 x 480)
  int obstacle_min = 6;        ///< smallest obstacle size (side or diameter)
  int obstacle_max = 32;       ///< largest obstacle size
  double disc_fraction = 0.5;  ///< fraction of obstacles that are discs rather than boxes (0..1)
};

/// Fills `out` with a dungeon layout: rooms joined by a spanning tree of L-shaped corridors, extra loop
/// corridors, dead-end stubs and optional clutter. Throws InvalidArgument for bad parameters or a map too
/// small to hold one room.
void generate_dungeon(OccupancyView out, std::uint64_t seed, const DungeonParams& params = {});

/// Fills `out` with an open field of scattered obstacles inside a border wall.
void generate_field(OccupancyView out, std::uint64_t seed, const FieldParams& params = {});

/// Names of the available styles ("dungeon", "field").
std::vector<std::string> map_styles();

/// Default value of every parameter of `style` (InvalidArgument for an unknown style).
std::map<std::string, double> map_style_defaults(const std::string& style);

/// Generic entry used by the bindings: `params` overrides defaults by name. Throws InvalidArgument naming
/// an unknown style, an unknown parameter, or a bad value (non-integral where an integer is expected, out
/// of range).
void generate_map(OccupancyView out, std::uint64_t seed, const std::string& style,
                  const std::map<std::string, double>& params = {});

/// Convenience overload that allocates the `(height, width)` grid.
OccupancyGrid generate_map(int width, int height, std::uint64_t seed, const std::string& style = "dungeon",
                           const std::map<std::string, double>& params = {});

/// Keeps the largest 4-connected free region of `g` and turns every other free cell occupied.
/// Returns the number of free cells kept. Ties go to the region found first in row-major order.
std::size_t keep_largest_free_region(OccupancyView g);

}  // namespace macronav
