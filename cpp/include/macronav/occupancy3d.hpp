/// @file occupancy3d.hpp
/// @brief 3-D occupancy from point clouds through OctoMap, its projection to a 2-D grid, and a simulated 3-D LiDAR
/// against an extruded 2-D map.
///
/// World coordinates are metres. A 2-D grid frame is `(rows, cols, resolution, origin_x, origin_y)`: cell
/// `(r, c)` covers `[origin_x + c * res, origin_x + (c + 1) * res) x [origin_y + r * res, ...)` (row = y).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "macronav/grid.hpp"

namespace octomap {
class OcTree;
}

namespace macronav {

/// Metric frame of a 2-D grid (see the file comment).
struct GridFrame {
  int rows = 0;
  int cols = 0;
  double resolution = 1.0;  ///< metres per cell
  double origin_x = 0.0;    ///< metres, lower-left corner of cell (0, 0)
  double origin_y = 0.0;
};

/// Log-odds sensor model of the octree (OctoMap's defaults).
struct OctreeSensorModel {
  double prob_hit = 0.7;
  double prob_miss = 0.4;
  double clamp_min = 0.1192;
  double clamp_max = 0.971;
  double occupancy_threshold = 0.5;  ///< a voxel is occupied when its probability exceeds this
};

/// Largest `.bt` file OccupancyMap3D::load() reads (256 MiB, about 128 million nodes).
constexpr std::size_t kMaxOctreeFileBytes = std::size_t{256} << 20;

/// An `octomap::OcTree` with point-cloud insertion, height-band projection and `.bt` files.
class OccupancyMap3D {
 public:
  /// Empty map with voxels of `resolution` metres (InvalidArgument unless positive and finite).
  explicit OccupancyMap3D(double resolution, const OctreeSensorModel& model = {});
  ~OccupancyMap3D();
  OccupancyMap3D(OccupancyMap3D&&) noexcept;
  OccupancyMap3D& operator=(OccupancyMap3D&&) noexcept;

  /// Voxel edge length in metres.
  double resolution() const;
  /// Number of leaf voxels (after pruning).
  std::size_t num_leaves() const;

  /// Ray insertion of `n` points (`xyz` row-major, metres) seen from `origin`: every voxel a ray crosses gets a
  /// miss update, each endpoint voxel a hit (as OctoMap's `insertPointCloud`: the voxels of OctoMap's 3-D
  /// Amanatides–Woo traversal `computeRayKeys`, hits win within one cloud). Rays longer than `max_range` are cut
  /// there and give no hit; `max_range <= 0` means unlimited. A ray reaching past the octree's extent (+-32767
  /// voxels around 0) is cut at the extent and gives no hit. Non-finite points are skipped. Throws InvalidArgument
  /// when `origin` is not finite or lies outside the extent.
  void insert_point_cloud(const double* xyz, std::size_t n, const Eigen::Vector3d& origin, double max_range);

  /// Sets the finest voxel containing `p` to the clamped occupied or free value (hand-built scenes, tests).
  void set_voxel(const Eigen::Vector3d& p, bool occupied);

  /// Occupancy probability of the voxel containing `p`, or -1 when it was never observed.
  double probability(const Eigen::Vector3d& p) const;

  /// Projects the height band `[z_min, z_max]` into `out` (frame `frame`): OCCUPIED where an occupied voxel overlaps
  /// the band above the cell, else FREE where a voxel observed free overlaps it, else UNKNOWN. A voxel covers the
  /// cells whose area it overlaps, so coarse voxels fill several fine cells and vice versa.
  void project(double z_min, double z_max, const GridFrame& frame, OccupancyView out) const;

  /// Writes the compact binary `.bt` file (FileError on failure).
  void save(const std::string& path) const;
  /// Reads a `.bt` file; FileNotFound / FileError (naming the file) for a missing, corrupt or truncated one, and
  /// FileError for anything but a regular file (directory, FIFO, device) or one above kMaxOctreeFileBytes.
  static OccupancyMap3D load(const std::string& path);

  /// The wrapped tree, for C++ users who need the full OctoMap API.
  const octomap::OcTree& tree() const { return *tree_; }

 private:
  explicit OccupancyMap3D(std::unique_ptr<octomap::OcTree> tree);
  std::unique_ptr<octomap::OcTree> tree_;
};

/// Simulated 3-D LiDAR: beams on `n_azimuth` azimuths (beam i at 2*pi*i/n) times the given elevations.
struct Lidar3DOptions {
  int n_azimuth = 360;
  std::vector<double> elevations_deg = {-15, -13, -11, -9, -7, -5, -3, -1, 1, 3, 5, 7, 9, 11, 13, 15};
  double max_range = 20.0;    ///< metres; longer beams return nothing
  double wall_height = 2.5;   ///< occupied cells are extruded from z = 0 to this height
  bool floor = true;          ///< a floor plane at z = 0 returns beams that reach it
  double range_noise = 0.0;   ///< standard deviation (m) of Gaussian noise along each beam
  double dropout = 0.0;       ///< probability that a beam returns nothing
  std::uint64_t seed = 0;     ///< seed of noise and dropout
};

/// Casts the LiDAR from `sensor` (metres) against `grid` (frame `frame`) extruded to `wall_height`; returns the hit
/// points in metres. Cells outside the grid return nothing. Throws InvalidArgument for bad options.
std::vector<Eigen::Vector3d> simulate_lidar_3d(ConstOccupancyView grid, const GridFrame& frame,
                                               const Eigen::Vector3d& sensor, const Lidar3DOptions& options = {});

}  // namespace macronav
