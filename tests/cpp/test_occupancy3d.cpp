#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sys/stat.h>

#include "macronav/image_io.hpp"
#include "macronav/occupancy3d.hpp"

using namespace macronav;

namespace {
std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("macronav_h3_" + name)).string();
}
}  // namespace

TEST(Occupancy3D, ProjectHandBuiltScene) {
  OccupancyMap3D map(0.1);
  // Voxel centres sit at (k + 0.5) * 0.1. An occupied column in the band, one above it, and free voxels.
  map.set_voxel({0.25, 0.15, 0.55}, true);   // cell (1, 2): occupied in band
  map.set_voxel({0.45, 0.15, 2.05}, true);   // cell (1, 4): occupied above the band only
  map.set_voxel({0.45, 0.15, 0.35}, false);  // ... and free in the band -> free
  map.set_voxel({0.05, 0.05, 0.95}, false);  // cell (0, 0): free in band
  map.set_voxel({0.05, 0.05, 0.25}, true);   // cell (0, 0): occupied just below the band -> stays free
  map.set_voxel({0.35, 0.35, 0.45}, false);  // cell (3, 3): free and occupied in the band -> occupied
  map.set_voxel({0.35, 0.35, 0.75}, true);
  GridFrame f{5, 6, 0.1, 0.0, 0.0};
  OccupancyGrid g(5, 6, 7);
  map.project(0.3, 1.0, f, g.view());
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 6; ++c) {
      std::int8_t expect = kUnknown;
      if ((r == 1 && c == 2) || (r == 3 && c == 3)) expect = kOccupied;
      if ((r == 1 && c == 4) || (r == 0 && c == 0)) expect = kFree;
      EXPECT_EQ(g(r, c), expect) << r << "," << c;
    }
  // A coarser grid (0.2 m cells, shifted origin): the 0.1 m voxels land in the cells that contain them.
  GridFrame coarse{3, 3, 0.2, 0.0, 0.0};
  OccupancyGrid gc(3, 3, 7);
  map.project(0.3, 1.0, coarse, gc.view());
  EXPECT_EQ(gc(0, 1), kOccupied);  // voxel (0.25, 0.15)
  EXPECT_EQ(gc(0, 0), kFree);
  EXPECT_EQ(gc(0, 2), kFree);      // voxel (0.45, 0.15) free in band
  EXPECT_EQ(gc(1, 1), kOccupied);  // voxel (0.35, 0.35)
  EXPECT_EQ(gc(2, 2), kUnknown);
}

TEST(Occupancy3D, PointCloudRayInsertion) {
  OccupancyMap3D map(0.1);
  // A wall of points at x = 2.05 seen from (0.05, 0.05, 1.05).
  std::vector<double> pts;
  for (double y = -0.95; y < 1.0; y += 0.1)
    for (double z = 0.55; z < 1.6; z += 0.1) pts.insert(pts.end(), {2.05, y, z});
  map.insert_point_cloud(pts.data(), pts.size() / 3, {0.05, 0.05, 1.05}, -1.0);
  EXPECT_GT(map.probability({2.05, 0.05, 1.05}), 0.5);
  EXPECT_LT(map.probability({1.05, 0.05, 1.05}), 0.5);
  EXPECT_GE(map.probability({1.05, 0.05, 1.05}), 0.0);
  EXPECT_EQ(map.probability({3.05, 0.05, 1.05}), -1.0);  // behind the wall: never observed
  GridFrame f{10, 40, 0.1, 0.0, -0.5};
  OccupancyGrid g(10, 40, 7);
  map.project(0.9, 1.2, f, g.view());
  const int row = 5;  // y = 0.05
  EXPECT_EQ(g(row, 20), kOccupied);
  for (int c = 0; c < 20; ++c) EXPECT_EQ(g(row, c), kFree) << c;
  for (int c = 21; c < 40; ++c) EXPECT_EQ(g(row, c), kUnknown) << c;
  // max_range cuts rays: no hit, free only up to the range.
  OccupancyMap3D short_map(0.1);
  short_map.insert_point_cloud(pts.data(), pts.size() / 3, {0.05, 0.05, 1.05}, 1.0);
  EXPECT_LT(short_map.probability({0.55, 0.05, 1.05}), 0.5);
  EXPECT_EQ(short_map.probability({2.05, 0.05, 1.05}), -1.0);
}

TEST(Occupancy3D, SaveLoadAndCorruptFiles) {
  OccupancyMap3D map(0.2);
  for (int i = 0; i < 20; ++i) map.set_voxel({0.1 * i, 0.3, 0.5}, i % 3 == 0);
  const std::string path = temp_path("m.bt");
  map.save(path);
  OccupancyMap3D back = OccupancyMap3D::load(path);
  EXPECT_DOUBLE_EQ(back.resolution(), 0.2);
  EXPECT_EQ(back.num_leaves(), map.num_leaves());
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector3d p(0.1 * i, 0.3, 0.5);
    EXPECT_EQ(back.probability(p) > 0.5, map.probability(p) > 0.5);
  }
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  const std::string bad = temp_path("bad.bt");
  std::ofstream(bad, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() - 5));
  EXPECT_THROW(OccupancyMap3D::load(bad), FileError);
  std::ofstream(bad, std::ios::binary) << "garbage that is not an octree";
  EXPECT_THROW(OccupancyMap3D::load(bad), FileError);
  EXPECT_THROW(OccupancyMap3D::load(temp_path("missing.bt")), FileNotFound);
  std::remove(path.c_str());
  std::remove(bad.c_str());
}

TEST(Occupancy3D, SimulatedLidarHitsWallsAndFloor) {
  // 10 m x 8 m room at 0.1 m/cell, walls 0.5 m thick.
  const int rows = 80, cols = 100;
  OccupancyGrid g(rows, cols, kFree);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      if (r < 5 || c < 5 || r >= rows - 5 || c >= cols - 5) g(r, c) = kOccupied;
  GridFrame f{rows, cols, 0.1, 0.0, 0.0};
  Lidar3DOptions o;
  o.n_azimuth = 90;
  o.max_range = 30.0;
  const Eigen::Vector3d sensor(5.0, 4.0, 1.0);
  auto pts = simulate_lidar_3d(g.view(), f, sensor, o);
  ASSERT_EQ(pts.size(), 90u * o.elevations_deg.size());
  int floor_hits = 0;
  for (const auto& p : pts) {
    const bool on_floor = std::fabs(p.z()) < 1e-6;
    const bool on_wall = std::fabs(p.x() - 0.5) < 1e-6 || std::fabs(p.x() - 9.5) < 1e-6 ||
                         std::fabs(p.y() - 0.5) < 1e-6 || std::fabs(p.y() - 7.5) < 1e-6;
    EXPECT_TRUE(on_floor || (on_wall && p.z() >= 0 && p.z() <= 2.5)) << p.transpose();
    floor_hits += on_floor;
  }
  EXPECT_GT(floor_hits, 0);
  // Short range: only the floor within reach answers; noise and dropout are seeded.
  o.max_range = 5.0;
  auto near = simulate_lidar_3d(g.view(), f, sensor, o);
  for (const auto& p : near) EXPECT_LE((p - sensor).norm(), 5.0 + 1e-9);
  EXPECT_GT(near.size(), 100u);
  EXPECT_LT(near.size(), pts.size());
  o.dropout = 0.5;
  o.range_noise = 0.05;
  o.seed = 4;
  auto a = simulate_lidar_3d(g.view(), f, sensor, o), b = simulate_lidar_3d(g.view(), f, sensor, o);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_LT(a.size(), near.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[i]);
  EXPECT_THROW(simulate_lidar_3d(g.view(), f, {0.2, 0.2, 1.0}, o), InvalidArgument);  // inside a wall
}

// Only regular files up to kMaxOctreeFileBytes are read: a directory, a FIFO (refused, not waited on), a device
// and an oversized (sparse) file each give a FileError naming the file.
TEST(Occupancy3D, LoadAcceptsRegularFilesUpToTheLimitOnly) {
  const std::string dir = temp_path("dir.bt"), fifo = temp_path("fifo.bt"), big = temp_path("big.bt");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directory(dir);
  std::remove(fifo.c_str());
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  std::ofstream(big, std::ios::binary) << "# Octomap OcTree binary file\n";
  std::filesystem::resize_file(big, kMaxOctreeFileBytes + 1);  // sparse: nothing is written
  for (const std::string& path : {dir, fifo, std::string("/dev/zero"), big}) {
    try {
      OccupancyMap3D::load(path);
      ADD_FAILURE() << path << " was read";
    } catch (const FileNotFound&) {
      ADD_FAILURE() << path << ": not a missing file";
    } catch (const FileError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  std::filesystem::remove_all(dir);
  std::remove(fifo.c_str());
  std::remove(big.c_str());
}

// A far point shortens its ray to the octree's extent (no hit) instead of being dropped; huge points too.
TEST(Occupancy3D, FarPointsAreCutNotDropped) {
  OccupancyMap3D map(1.0);
  const double far[6] = {1e300, 0.5, 0.5, -1e9, 0.5, 0.5};
  map.insert_point_cloud(far, 2, {0.5, 0.5, 0.5}, -1.0);
  for (double x : {1.5, 100.5, 32000.5, -1.5, -32000.5}) EXPECT_LT(map.probability({x, 0.5, 0.5}), 0.5) << x;
  EXPECT_THROW(map.insert_point_cloud(far, 1, {1e6, 0.0, 0.0}, -1.0), InvalidArgument);
  OccupancyMap3D cut(1.0);
  cut.insert_point_cloud(far, 1, {0.5, 0.5, 0.5}, 10.0);  // max_range first
  EXPECT_LT(cut.probability({9.5, 0.5, 0.5}), 0.5);
  EXPECT_EQ(cut.probability({11.5, 0.5, 0.5}), -1.0);
}
