#include "macronav/occupancy3d.hpp"

#include <octomap/OcTree.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>

#include "file_bytes.hpp"
#include "macronav/image_io.hpp"
#include "macronav/mapgen.hpp"
#include "macronav/raycast.hpp"

namespace macronav {

namespace {

void require_finite3(const Eigen::Vector3d& p, const char* what) {
  if (!p.allFinite()) throw InvalidArgument(std::string(what) + ": coordinates must be finite");
}

void check_frame(const GridFrame& f, OccupancyView out) {
  if (f.rows <= 0 || f.cols <= 0) throw InvalidArgument("spec: grid shape must be positive");
  if (!(std::isfinite(f.resolution) && f.resolution > 0)) throw InvalidArgument("spec: resolution must be positive");
  if (!std::isfinite(f.origin_x) || !std::isfinite(f.origin_y)) throw InvalidArgument("spec: origin must be finite");
  if (out.data == nullptr || out.rows != f.rows || out.cols != f.cols)
    throw InvalidArgument("out: grid must have the spec's shape");
}

// Walks the binary node stream of a .bt file (2 bytes per node, 2 bits per child: 00 none, 01/10 leaf, 11 inner)
// without building anything; returns false when the data ends early or nests deeper than an octree can.
bool count_binary_nodes(const std::uint8_t* data, std::size_t size, std::size_t& pos, int depth, std::size_t& nodes) {
  if (depth > 16 || pos + 2 > size) return false;
  const std::uint16_t bits = static_cast<std::uint16_t>(data[pos] | (data[pos + 1] << 8));
  pos += 2;
  for (int child = 0; child < 8; ++child) {
    const int b = (bits >> (2 * child)) & 3;
    if (b == 0) continue;
    ++nodes;
    if (b == 3 && !count_binary_nodes(data, size, pos, depth + 1, nodes)) return false;
  }
  return true;
}

}  // namespace

OccupancyMap3D::OccupancyMap3D(double resolution, const OctreeSensorModel& m) {
  if (!(std::isfinite(resolution) && resolution > 0))
    throw InvalidArgument("resolution: expected a positive finite number of metres");
  auto prob = [](double v, const char* name) {
    if (!(v > 0.0 && v < 1.0)) throw InvalidArgument(std::string(name) + ": expected a probability in (0, 1)");
  };
  prob(m.prob_hit, "prob_hit");
  prob(m.prob_miss, "prob_miss");
  prob(m.clamp_min, "clamp_min");
  prob(m.clamp_max, "clamp_max");
  prob(m.occupancy_threshold, "occupancy_threshold");
  if (!(m.prob_hit > 0.5)) throw InvalidArgument("prob_hit: must exceed 0.5");
  if (!(m.prob_miss < 0.5)) throw InvalidArgument("prob_miss: must be below 0.5");
  if (!(m.clamp_min < m.clamp_max)) throw InvalidArgument("clamp_min: must be below clamp_max");
  tree_ = std::make_unique<octomap::OcTree>(resolution);
  tree_->setProbHit(m.prob_hit);
  tree_->setProbMiss(m.prob_miss);
  tree_->setClampingThresMin(m.clamp_min);
  tree_->setClampingThresMax(m.clamp_max);
  tree_->setOccupancyThres(m.occupancy_threshold);
}

OccupancyMap3D::OccupancyMap3D(std::unique_ptr<octomap::OcTree> tree) : tree_(std::move(tree)) {}
OccupancyMap3D::~OccupancyMap3D() = default;
OccupancyMap3D::OccupancyMap3D(OccupancyMap3D&&) noexcept = default;
OccupancyMap3D& OccupancyMap3D::operator=(OccupancyMap3D&&) noexcept = default;

double OccupancyMap3D::resolution() const { return tree_->getResolution(); }
std::size_t OccupancyMap3D::num_leaves() const { return tree_->getNumLeafNodes(); }

void OccupancyMap3D::insert_point_cloud(const double* xyz, std::size_t n, const Eigen::Vector3d& origin,
                                        double max_range) {
  require_finite3(origin, "origin");
  if (std::isnan(max_range)) throw InvalidArgument("max_range: must not be NaN");
  // The tree holds keys 0 .. 2^16 - 1 around 0: coordinates within +-32767 voxels (one voxel of margin).
  const double bound = tree_->getResolution() * 32767.0;
  if (origin.cwiseAbs().maxCoeff() >= bound)
    throw InvalidArgument("origin: lies outside the octree's extent of +-" + std::to_string(bound) + " m");
  const bool limited = max_range > 0 && std::isfinite(max_range);
  auto to_octomap = [](const Eigen::Vector3d& p) {
    return octomap::point3d(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  };
  const octomap::point3d o = to_octomap(origin);
  // OctoMap's insertPointCloud (free voxels along each ray by computeRayKeys, the endpoint voxel a hit, hits win
  // within one cloud), with the ray cut in double precision first: at max_range (no hit), and at the tree's
  // extent (no hit), so a far point shortens its ray instead of being dropped.
  octomap::KeySet free_keys, hit_keys;
  octomap::KeyRay ray;
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d p(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
    if (!p.allFinite()) continue;
    Eigen::Vector3d d = p - origin;
    const double scale = d.cwiseAbs().maxCoeff();
    bool hit = true;
    if (scale > 0) {
      const Eigen::Vector3d dir = (d / scale).normalized();  // no overflow for huge points
      if ((d / 2).norm() > (limited ? max_range / 2 : std::numeric_limits<double>::infinity())) {
        d = dir * max_range;
        hit = false;
      }
      double t = 1.0;  // keep the end inside the tree
      for (int k = 0; k < 3; ++k)
        if (d[k] != 0) t = std::min(t, ((d[k] > 0 ? bound : -bound) - origin[k]) / d[k]);
      if (t < 1.0) {
        d *= t;
        hit = false;
      }
      p = origin + d;
    }
    const octomap::point3d end = to_octomap(p);
    if (tree_->computeRayKeys(o, end, ray)) free_keys.insert(ray.begin(), ray.end());
    octomap::OcTreeKey key;
    if (hit && tree_->coordToKeyChecked(end, key)) hit_keys.insert(key);
  }
  for (const octomap::OcTreeKey& key : free_keys)
    if (hit_keys.count(key) == 0) tree_->updateNode(key, false, /*lazy_eval=*/false);
  for (const octomap::OcTreeKey& key : hit_keys) tree_->updateNode(key, true, /*lazy_eval=*/false);
}

void OccupancyMap3D::set_voxel(const Eigen::Vector3d& p, bool occupied) {
  require_finite3(p, "point");
  const float value = occupied ? tree_->getClampingThresMaxLog() : tree_->getClampingThresMinLog();
  tree_->setNodeValue(p.x(), p.y(), p.z(), value, /*lazy_eval=*/false);
}

double OccupancyMap3D::probability(const Eigen::Vector3d& p) const {
  require_finite3(p, "point");
  const octomap::OcTreeNode* node = tree_->search(p.x(), p.y(), p.z());
  return node ? node->getOccupancy() : -1.0;
}

void OccupancyMap3D::project(double z_min, double z_max, const GridFrame& f, OccupancyView out) const {
  check_frame(f, out);
  if (!std::isfinite(z_min) || !std::isfinite(z_max) || z_min > z_max)
    throw InvalidArgument("z_min: expected finite z_min <= z_max");
  std::fill(out.data, out.data + out.size(), kUnknown);
  if (tree_->size() == 0) return;
  // Voxel coordinates come back as floats: tolerances keep a voxel that merely touches a band or cell edge out.
  const double res = f.resolution, eps = 1e-4, z_eps = 1e-4 * tree_->getResolution();
  const double x_end = f.origin_x + f.cols * res, y_end = f.origin_y + f.rows * res;
  // Clamp the query box to the tree's key range so begin_leafs_bbx never rejects it.
  const double half = tree_->getResolution() * 32767.0;
  auto clampc = [&](double v) { return std::clamp(v, -half, half); };
  const octomap::point3d lo(static_cast<float>(clampc(f.origin_x)), static_cast<float>(clampc(f.origin_y)),
                            static_cast<float>(clampc(z_min)));
  const octomap::point3d hi(static_cast<float>(clampc(x_end)), static_cast<float>(clampc(y_end)),
                            static_cast<float>(clampc(z_max)));
  for (auto it = tree_->begin_leafs_bbx(lo, hi), end = tree_->end_leafs_bbx(); it != end; ++it) {
    const double s = it.getSize(), hs = s / 2.0;
    const double cz = it.getZ();
    const bool in_band = z_min == z_max ? (cz - hs <= z_min + z_eps && z_min < cz + hs - z_eps)
                                        : (cz - hs < z_max - z_eps && cz + hs > z_min + z_eps);
    if (!in_band) continue;
    const double cx = it.getX(), cy = it.getY();
    const int c0 = std::max(0, static_cast<int>(std::floor((cx - hs - f.origin_x) / res + eps)));
    const int c1 = std::min(f.cols, static_cast<int>(std::ceil((cx + hs - f.origin_x) / res - eps)));
    const int r0 = std::max(0, static_cast<int>(std::floor((cy - hs - f.origin_y) / res + eps)));
    const int r1 = std::min(f.rows, static_cast<int>(std::ceil((cy + hs - f.origin_y) / res - eps)));
    const bool occupied = tree_->isNodeOccupied(*it);
    for (int r = r0; r < r1; ++r)
      for (int c = c0; c < c1; ++c) {
        std::int8_t& v = out(r, c);
        if (occupied)
          v = kOccupied;
        else if (v != kOccupied)
          v = kFree;
      }
  }
}

void OccupancyMap3D::save(const std::string& path) const {
  std::ofstream os(path, std::ios::binary);
  if (!os) throw FileError(path + ": cannot open for writing (" + std::strerror(errno) + ")");
  if (!tree_->writeBinaryConst(os) || !os.flush()) throw FileError(path + ": writing the octree failed");
}

OccupancyMap3D OccupancyMap3D::load(const std::string& path) {
  const std::vector<std::uint8_t> bytes = detail::read_regular_file(path, kMaxOctreeFileBytes);
  // Header: "# Octomap OcTree binary file", comments, "id OcTree", "size N", "res R", "data", then the nodes.
  std::size_t pos = 0;
  auto next_line = [&](std::string& line) {
    if (pos >= bytes.size()) return false;
    const std::size_t start = pos;
    while (pos < bytes.size() && bytes[pos] != '\n') ++pos;
    line.assign(bytes.begin() + start, bytes.begin() + pos);
    if (pos < bytes.size()) ++pos;
    return true;
  };
  std::string line;
  if (!next_line(line) || line.rfind("# Octomap OcTree binary file", 0) != 0)
    throw FileError(path + ": not an OctoMap binary (.bt) file (bad first line)");
  std::string id;
  long long size = -1;
  double res = -1.0;
  bool data = false;
  while (next_line(line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "id") ls >> id;
    else if (key == "size") ls >> size;
    else if (key == "res") ls >> res;
    else if (key == "data") {
      data = true;
      break;
    } else {
      throw FileError(path + ": unexpected header line '" + line + "'");
    }
  }
  if (!data) throw FileError(path + ": truncated header (no 'data' line)");
  if (id != "OcTree") throw FileError(path + ": tree type '" + id + "' is not OcTree");
  if (size < 0 || !(std::isfinite(res) && res > 0)) throw FileError(path + ": header lacks a valid size or res");
  std::size_t nodes = 0, end = pos;
  if (size > 0) {
    nodes = 1;
    if (!count_binary_nodes(bytes.data(), bytes.size(), end, 0, nodes))
      throw FileError(path + ": truncated or corrupt node data");
    if (static_cast<long long>(nodes) != size)
      throw FileError(path + ": header says " + std::to_string(size) + " nodes, data holds " + std::to_string(nodes));
  }
  auto tree = std::make_unique<octomap::OcTree>(res);
  if (size > 0) {
    std::istringstream ds(std::string(bytes.begin() + pos, bytes.begin() + end), std::ios::binary);
    tree->readBinaryData(ds);
    if (!ds) throw FileError(path + ": reading node data failed");
  }
  return OccupancyMap3D(std::move(tree));
}

std::vector<Eigen::Vector3d> simulate_lidar_3d(ConstOccupancyView grid, const GridFrame& f,
                                               const Eigen::Vector3d& sensor, const Lidar3DOptions& o) {
  require_nonempty(grid, "grid");
  if (f.rows != grid.rows || f.cols != grid.cols) throw InvalidArgument("grid: shape must match the frame");
  if (!(std::isfinite(f.resolution) && f.resolution > 0)) throw InvalidArgument("resolution: must be positive");
  require_finite3(sensor, "sensor");
  if (o.n_azimuth <= 0 || o.n_azimuth > 1000000) throw InvalidArgument("n_azimuth: expected 1..1000000");
  if (o.elevations_deg.empty()) throw InvalidArgument("elevations_deg: expected at least one elevation");
  for (double e : o.elevations_deg)
    if (!(std::isfinite(e) && std::fabs(e) < 89.0)) throw InvalidArgument("elevations_deg: expected |e| < 89 degrees");
  if (!(std::isfinite(o.max_range) && o.max_range > 0)) throw InvalidArgument("max_range: must be positive");
  if (!(std::isfinite(o.wall_height) && o.wall_height > 0)) throw InvalidArgument("wall_height: must be positive");
  if (!(std::isfinite(o.range_noise) && o.range_noise >= 0)) throw InvalidArgument("range_noise: must be >= 0");
  if (!(o.dropout >= 0 && o.dropout <= 1)) throw InvalidArgument("dropout: expected a probability in [0, 1]");
  const double res = f.resolution, h = o.wall_height;
  const Point p((sensor.x() - f.origin_x) / res, (sensor.y() - f.origin_y) / res);
  if (!grid.contains(p)) throw InvalidArgument("sensor: lies outside the grid");
  if (sensor.z() < 0) throw InvalidArgument("sensor: z must be >= 0 (the floor)");
  {
    int r, c;
    cell_of(p, r, c);
    if (is_occupied(grid(r, c)) && sensor.z() <= h) throw InvalidArgument("sensor: lies inside a wall");
  }
  MapRng rng(o.seed);
  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<std::size_t>(o.n_azimuth) * o.elevations_deg.size());
  // The horizontal walk of an azimuth is the supercover traversal of raycast.hpp (the line-of-sight rule) from the
  // sensor to its reach; every elevation reads the same cells, each with the horizontal distance s (cells) at
  // which the beam enters it, up to the reach or the map border.
  const double reach = std::min(o.max_range / res, std::hypot(double(grid.cols), double(grid.rows)) + 2.0);
  struct Crossing {
    std::int8_t value;
    double s_in;
  };
  std::vector<Crossing> cells;
  for (int a = 0; a < o.n_azimuth; ++a) {
    const double az = 2.0 * M_PI * a / o.n_azimuth;
    const double dx = std::cos(az), dy = std::sin(az);
    cells.clear();
    double s_end = reach;
    const SupercoverSegment seg(p, p + reach * Point(dx, dy));
    seg.walk([&](int c, int r) {
      const double s = seg.entry_param(c, r) * reach;
      if (!grid.contains(r, c)) {
        s_end = s;
        return false;
      }
      cells.push_back({grid(r, c), s});
      return true;
    });
    for (double el_deg : o.elevations_deg) {
      const double el = el_deg * M_PI / 180.0, tan_el = std::tan(el);
      const double noise = o.range_noise > 0 ? o.range_noise * rng.normal() : 0.0;
      const bool dropped = o.dropout > 0 && rng.uniform() < o.dropout;
      const double s_max = o.max_range * std::cos(el) / res;  // horizontal reach, cells
      auto z_at = [&](double s) { return sensor.z() + s * res * tan_el; };
      double s_hit = -1.0;
      for (std::size_t k = 0; k < cells.size() && cells[k].s_in <= s_max; ++k) {
        const double s_in = cells[k].s_in, s_out = k + 1 < cells.size() ? cells[k + 1].s_in : s_end;
        const double z_in = z_at(s_in);
        if (is_occupied(cells[k].value)) {
          if (z_in <= h) {
            s_hit = s_in;  // side face
          } else if (tan_el < 0) {
            const double s_top = (h - sensor.z()) / (res * tan_el);
            if (s_top <= s_out) s_hit = s_top;  // top face
          } else {
            break;  // above every wall and rising
          }
        } else if (o.floor && tan_el < 0) {
          const double s_floor = -sensor.z() / (res * tan_el);
          if (s_floor <= s_out) s_hit = s_floor;
        } else if (tan_el >= 0 && z_in > h) {
          break;
        }
        if (s_hit >= 0) break;
      }
      if (s_hit < 0 || s_hit > s_max || dropped) continue;
      const double range = s_hit * res / std::cos(el) + noise;
      if (range <= 0) continue;
      const double ce = std::cos(el);
      points.emplace_back(sensor.x() + range * ce * dx, sensor.y() + range * ce * dy, sensor.z() + range * std::sin(el));
    }
  }
  return points;
}

}  // namespace macronav
