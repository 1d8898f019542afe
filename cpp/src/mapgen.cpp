#include "macronav/mapgen.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

namespace macronav {

namespace {

struct Rect {
  int x0, y0, x1, y1;  // half-open [x0, x1) x [y0, y1)
  int cx() const { return (x0 + x1) / 2; }
  int cy() const { return (y0 + y1) / 2; }
};

void fill_rect(OccupancyView g, int x0, int y0, int x1, int y1, std::int8_t v) {
  x0 = std::max(x0, 0);
  y0 = std::max(y0, 0);
  x1 = std::min(x1, g.cols);
  y1 = std::min(y1, g.rows);
  for (int r = y0; r < y1; ++r)
    for (int c = x0; c < x1; ++c) g(r, c) = v;
}

bool rect_all_occupied(ConstOccupancyView g, int x0, int y0, int x1, int y1) {
  for (int r = y0; r < y1; ++r)
    for (int c = x0; c < x1; ++c)
      if (!is_occupied(g(r, c))) return false;
  return true;
}

// Rounds `v` down onto the lattice margin + k * snap.
int snap_down(int v, int margin, int snap) { return margin + ((v - margin) / snap) * snap; }

// Start (left or top) of a corridor band of width `cw` through a room spanning [lo, hi).
int corridor_start(int lo, int hi, int cw, int margin, int snap) {
  if (hi - lo <= cw) return lo + (hi - lo - cw) / 2;
  int s = snap_down((lo + hi) / 2 - cw / 2, margin, snap);
  return std::clamp(s, lo, hi - cw);
}

void require_map(ConstOccupancyView out, const char* who) {
  if (out.data == nullptr || out.rows <= 0 || out.cols <= 0)
    throw InvalidArgument(std::string(who) + ": width and height must be positive");
}

void check_range(const char* name, double v, double lo, double hi) {
  if (!(v >= lo && v <= hi)) {
    std::ostringstream s;
    s << name << ": expected a value in [" << lo << ", " << hi << "], got " << v;
    throw InvalidArgument(s.str());
  }
}

int area_scaled(int cols, int rows, double per_640x480, int at_least) {
  const double v = per_640x480 * static_cast<double>(cols) * rows / (640.0 * 480.0);
  return std::max(at_least, static_cast<int>(v + 0.5));
}

void validate(const DungeonParams& p) {
  check_range("rooms", p.rooms, 0, 10000);
  check_range("room_min", p.room_min, 4, 1 << 20);
  check_range("room_max", p.room_max, p.room_min, 1 << 20);
  check_range("corridor_width", p.corridor_width, 1, 1 << 20);
  check_range("wall_thickness", p.wall_thickness, 1, 1 << 20);
  check_range("margin", p.margin, 1, 1 << 20);
  check_range("snap", p.snap, 1, 1 << 20);
  check_range("loopiness", p.loopiness, 0.0, 1.0);
  check_range("dead_ends", p.dead_ends, 0, 10000);
  check_range("clutter", p.clutter, 0.0, 1000.0);
  check_range("clutter_size", p.clutter_size, 1, 1 << 20);
}

void validate(const FieldParams& p) {
  check_range("border", p.border, 1, 1 << 20);
  check_range("obstacles", p.obstacles, 0, 1000000);
  check_range("obstacle_min", p.obstacle_min, 1, 1 << 20);
  check_range("obstacle_max", p.obstacle_max, p.obstacle_min, 1 << 20);
  check_range("disc_fraction", p.disc_fraction, 0.0, 1.0);
}

void place_field_obstacles(OccupancyView out, MapRng& rng, const FieldParams& p, int count) {
  const int W = out.cols, H = out.rows;
  for (int i = 0; i < count; ++i) {
    const bool disc = rng.uniform() < p.disc_fraction;
    const int sx = rng.uniform_int(p.obstacle_min, p.obstacle_max);
    const int sy = disc ? sx : rng.uniform_int(p.obstacle_min, p.obstacle_max);
    const int cx = rng.uniform_int(p.border, W - p.border - 1), cy = rng.uniform_int(p.border, H - p.border - 1);
    const int x0 = cx - sx / 2, y0 = cy - sy / 2;
    if (!disc) {
      fill_rect(out, x0, y0, x0 + sx, y0 + sy, kOccupied);
      continue;
    }
    // Disc of diameter sx centred on cell (cy, cx): integer test on doubled coordinates.
    const std::int64_t d2 = static_cast<std::int64_t>(sx) * sx;
    for (int r = std::max(0, y0 - 1); r < std::min(H, y0 + sx + 1); ++r)
      for (int c = std::max(0, x0 - 1); c < std::min(W, x0 + sx + 1); ++c) {
        const std::int64_t dx = 2 * (c - cx), dy = 2 * (r - cy);
        if (dx * dx + dy * dy <= d2) out(r, c) = kOccupied;
      }
  }
}

}  // namespace

std::size_t keep_largest_free_region(OccupancyView g) {
  require_nonempty(g, "keep_largest_free_region");
  // Run-length labelling: horizontal runs of free cells, joined by union-find where runs of adjacent rows
  // overlap (4-connectivity). Roots are the earliest run of a region, so ties go to the first in row-major order.
  struct Run {
    int row, c0, c1;  // [c0, c1)
  };
  std::vector<Run> runs;
  std::vector<std::size_t> row_start(static_cast<std::size_t>(g.rows) + 1, 0);
  for (int r = 0; r < g.rows; ++r) {
    row_start[r] = runs.size();
    const std::int8_t* row = g.data + g.index(r, 0);
    for (int c = 0; c < g.cols;) {
      if (!is_free(row[c])) {
        ++c;
        continue;
      }
      const int c0 = c;
      while (c < g.cols && is_free(row[c])) ++c;
      runs.push_back({r, c0, c});
    }
  }
  row_start[g.rows] = runs.size();
  if (runs.empty()) return 0;
  std::vector<std::size_t> parent(runs.size());
  for (std::size_t i = 0; i < runs.size(); ++i) parent[i] = i;
  auto find = [&](std::size_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  for (int r = 1; r < g.rows; ++r) {
    std::size_t i = row_start[r - 1], j = row_start[r];
    while (i < row_start[r] && j < row_start[r + 1]) {
      const Run &a = runs[i], &b = runs[j];
      if (a.c0 < b.c1 && b.c0 < a.c1) {
        const std::size_t ra = find(i), rb = find(j);
        if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb);
      }
      if (a.c1 < b.c1) ++i; else ++j;
    }
  }
  std::vector<std::size_t> area(runs.size(), 0);
  for (std::size_t i = 0; i < runs.size(); ++i) area[find(i)] += static_cast<std::size_t>(runs[i].c1 - runs[i].c0);
  std::size_t best = 0;
  for (std::size_t i = 1; i < runs.size(); ++i)
    if (area[i] > area[best]) best = i;
  for (std::size_t i = 0; i < runs.size(); ++i)
    if (find(i) != best) std::fill(g.data + g.index(runs[i].row, runs[i].c0), g.data + g.index(runs[i].row, runs[i].c1), kOccupied);
  return area[best];
}

void generate_dungeon(OccupancyView out, std::uint64_t seed, const DungeonParams& p) {
  require_map(out, "generate_dungeon");
  validate(p);
  const int W = out.cols, H = out.rows;
  if (p.room_min + 2 * p.margin > std::min(W, H))
    throw InvalidArgument("generate_map: a " + std::to_string(W) + " x " + std::to_string(H) +
                          " map cannot hold a room of room_min=" + std::to_string(p.room_min) +
                          " inside margin=" + std::to_string(p.margin));
  std::fill(out.data, out.data + out.size(), kOccupied);
  MapRng rng(seed);
  const int target = p.rooms > 0 ? p.rooms : area_scaled(W, H, 9.0, 2);
  const int cw = p.corridor_width;

  // Rooms: rejection-sampled rectangles on the lattice, at least wall_thickness apart.
  std::vector<Rect> rooms;
  for (int attempt = 0; attempt < target * 60 && static_cast<int>(rooms.size()) < target; ++attempt) {
    auto side = [&](int limit) {
      int s = rng.uniform_int(p.room_min, std::max(p.room_min, std::min(p.room_max, limit)));
      return std::max(p.room_min, (s / p.snap) * p.snap);
    };
    const int w = std::min(side(W - 2 * p.margin), W - 2 * p.margin);
    const int h = std::min(side(H - 2 * p.margin), H - 2 * p.margin);
    int x0 = snap_down(rng.uniform_int(p.margin, W - p.margin - w), p.margin, p.snap);
    int y0 = snap_down(rng.uniform_int(p.margin, H - p.margin - h), p.margin, p.snap);
    Rect room{x0, y0, x0 + w, y0 + h};
    bool separated = true;
    for (const Rect& o : rooms) {
      const int t = p.wall_thickness;
      if (!(room.x0 >= o.x1 + t || o.x0 >= room.x1 + t || room.y0 >= o.y1 + t || o.y0 >= room.y1 + t)) {
        separated = false;
        break;
      }
    }
    if (separated) rooms.push_back(room);
  }
  for (const Rect& r : rooms) fill_rect(out, r.x0, r.y0, r.x1, r.y1, kFree);

  // Corridors: Prim's spanning tree over room centres, then loop edges to near neighbours.
  const int n = static_cast<int>(rooms.size());
  auto dist2 = [&](int a, int b) {
    const std::int64_t dx = rooms[a].cx() - rooms[b].cx(), dy = rooms[a].cy() - rooms[b].cy();
    return dx * dx + dy * dy;
  };
  std::vector<std::pair<int, int>> edges;
  std::vector<char> linked(static_cast<std::size_t>(n) * n, 0);
  {
    std::vector<char> in_tree(n, 0);
    std::vector<std::int64_t> best(n, std::numeric_limits<std::int64_t>::max());
    std::vector<int> parent(n, -1);
    best[0] = 0;
    for (int it = 0; it < n; ++it) {
      int u = -1;
      for (int v = 0; v < n; ++v)
        if (!in_tree[v] && (u < 0 || best[v] < best[u])) u = v;
      in_tree[u] = 1;
      if (parent[u] >= 0) edges.emplace_back(parent[u], u);
      for (int v = 0; v < n; ++v)
        if (!in_tree[v] && dist2(u, v) < best[v]) {
          best[v] = dist2(u, v);
          parent[v] = u;
        }
    }
  }
  for (auto [a, b] : edges) linked[a * n + b] = linked[b * n + a] = 1;
  for (int a = 0; a < n; ++a) {
    std::vector<int> order;
    for (int b = 0; b < n; ++b)
      if (b != a) order.push_back(b);
    std::stable_sort(order.begin(), order.end(), [&](int x, int y) { return dist2(a, x) < dist2(a, y); });
    for (std::size_t k = 0; k < std::min<std::size_t>(2, order.size()); ++k) {
      const int b = order[k];
      const bool take = rng.uniform() < p.loopiness;
      if (take && !linked[a * n + b]) {
        linked[a * n + b] = linked[b * n + a] = 1;
        edges.emplace_back(a, b);
      }
    }
  }
  for (auto [a, b] : edges) {
    const Rect &A = rooms[a], &B = rooms[b];
    const int ax = corridor_start(A.x0, A.x1, cw, p.margin, p.snap);
    const int ay = corridor_start(A.y0, A.y1, cw, p.margin, p.snap);
    const int bx = corridor_start(B.x0, B.x1, cw, p.margin, p.snap);
    const int by = corridor_start(B.y0, B.y1, cw, p.margin, p.snap);
    if (rng.below(2) == 0) {  // horizontal leg at A's height, then vertical leg at B's column
      fill_rect(out, std::min(ax, bx), ay, std::max(ax, bx) + cw, ay + cw, kFree);
      fill_rect(out, bx, std::min(ay, by), bx + cw, std::max(ay, by) + cw, kFree);
    } else {  // vertical leg at A's column, then horizontal leg at B's height
      fill_rect(out, ax, std::min(ay, by), ax + cw, std::max(ay, by) + cw, kFree);
      fill_rect(out, std::min(ax, bx), by, std::max(ax, bx) + cw, by + cw, kFree);
    }
  }

  // Dead ends: stubs leaving a room wall into solid rock, kept only where they touch nothing else.
  for (int k = 0; k < p.dead_ends && n > 0; ++k) {
    for (int attempt = 0; attempt < 30; ++attempt) {
      const Rect& room = rooms[rng.below(static_cast<std::uint64_t>(n))];
      const int dir = static_cast<int>(rng.below(4));  // 0 left, 1 right, 2 up, 3 down
      const int len = std::max(2 * cw, (rng.uniform_int(2 * cw, std::max(2 * cw, p.room_max)) / p.snap) * p.snap);
      const int t = p.wall_thickness;
      Rect stub{}, guard{};
      if (dir < 2) {
        if (room.y1 - room.y0 < cw) continue;
        const int y = snap_down(rng.uniform_int(room.y0, room.y1 - cw), p.margin, p.snap);
        const int ys = std::clamp(y, room.y0, room.y1 - cw);
        stub = dir == 0 ? Rect{room.x0 - len, ys, room.x0, ys + cw} : Rect{room.x1, ys, room.x1 + len, ys + cw};
        guard = dir == 0 ? Rect{stub.x0 - t, ys - t, stub.x1, ys + cw + t} : Rect{stub.x0, ys - t, stub.x1 + t, ys + cw + t};
      } else {
        if (room.x1 - room.x0 < cw) continue;
        const int x = snap_down(rng.uniform_int(room.x0, room.x1 - cw), p.margin, p.snap);
        const int xs = std::clamp(x, room.x0, room.x1 - cw);
        stub = dir == 2 ? Rect{xs, room.y0 - len, xs + cw, room.y0} : Rect{xs, room.y1, xs + cw, room.y1 + len};
        guard = dir == 2 ? Rect{xs - t, stub.y0 - t, xs + cw + t, stub.y1} : Rect{xs - t, stub.y0, xs + cw + t, stub.y1 + t};
      }
      if (stub.x0 < p.margin || stub.y0 < p.margin || stub.x1 > W - p.margin || stub.y1 > H - p.margin) continue;
      guard = {std::max(guard.x0, 0), std::max(guard.y0, 0), std::min(guard.x1, W), std::min(guard.y1, H)};
      if (!rect_all_occupied(out, guard.x0, guard.y0, guard.x1, guard.y1)) continue;
      fill_rect(out, stub.x0, stub.y0, stub.x1, stub.y1, kFree);
      break;
    }
  }

  // Clutter: obstacle blocks inside rooms; pockets they cut off are filled below.
  const std::vector<std::int8_t> before_clutter(out.data, out.data + out.size());
  const int cs = p.clutter_size;
  for (const Rect& room : rooms) {
    const double whole = std::floor(p.clutter);
    const int count = static_cast<int>(whole) + (rng.uniform() < p.clutter - whole ? 1 : 0);
    if (room.x1 - room.x0 <= cs || room.y1 - room.y0 <= cs) continue;
    for (int i = 0; i < count; ++i) {
      const int x = rng.uniform_int(room.x0, room.x1 - cs), y = rng.uniform_int(room.y0, room.y1 - cs);
      fill_rect(out, x, y, x + cs, y + cs, kOccupied);
    }
  }
  if (keep_largest_free_region(out) == 0) {  // clutter filled every room: the layout without it
    std::copy(before_clutter.begin(), before_clutter.end(), out.data);
    keep_largest_free_region(out);
  }
}

void generate_field(OccupancyView out, std::uint64_t seed, const FieldParams& p) {
  require_map(out, "generate_field");
  validate(p);
  const int W = out.cols, H = out.rows;
  if (2 * p.border + 2 > std::min(W, H))
    throw InvalidArgument("generate_map: a " + std::to_string(W) + " x " + std::to_string(H) +
                          " map is too small for border=" + std::to_string(p.border));
  const auto walled_field = [&] {
    std::fill(out.data, out.data + out.size(), kFree);
    fill_rect(out, 0, 0, W, p.border, kOccupied);
    fill_rect(out, 0, H - p.border, W, H, kOccupied);
    fill_rect(out, 0, 0, p.border, H, kOccupied);
    fill_rect(out, W - p.border, 0, W, H, kOccupied);
  };
  walled_field();
  MapRng rng(seed);
  const int count = p.obstacles > 0 ? p.obstacles : area_scaled(W, H, 60.0, 1);
  // Obstacles that leave no free cell (small maps) are drawn again, half as many each time, from the same
  // stream: maps that had free space are unchanged, and with no obstacles the free interior remains (>= 2 x 2).
  for (int n = count;; n /= 2) {
    place_field_obstacles(out, rng, p, n);
    if (keep_largest_free_region(out) > 0 || n == 0) break;
    walled_field();
  }
}

namespace {

// Parameter tables: name -> member; the generic entry validates names and integrality here.
template <class P>
struct ParamSpec {
  const char* name;
  int P::*int_member;
  double P::*real_member;
};

const std::vector<ParamSpec<DungeonParams>>& dungeon_specs() {
  static const std::vector<ParamSpec<DungeonParams>> specs = {
      {"rooms", &DungeonParams::rooms, nullptr},
      {"room_min", &DungeonParams::room_min, nullptr},
      {"room_max", &DungeonParams::room_max, nullptr},
      {"corridor_width", &DungeonParams::corridor_width, nullptr},
      {"wall_thickness", &DungeonParams::wall_thickness, nullptr},
      {"margin", &DungeonParams::margin, nullptr},
      {"snap", &DungeonParams::snap, nullptr},
      {"loopiness", nullptr, &DungeonParams::loopiness},
      {"dead_ends", &DungeonParams::dead_ends, nullptr},
      {"clutter", nullptr, &DungeonParams::clutter},
      {"clutter_size", &DungeonParams::clutter_size, nullptr},
  };
  return specs;
}

const std::vector<ParamSpec<FieldParams>>& field_specs() {
  static const std::vector<ParamSpec<FieldParams>> specs = {
      {"border", &FieldParams::border, nullptr},
      {"obstacles", &FieldParams::obstacles, nullptr},
      {"obstacle_min", &FieldParams::obstacle_min, nullptr},
      {"obstacle_max", &FieldParams::obstacle_max, nullptr},
      {"disc_fraction", nullptr, &FieldParams::disc_fraction},
  };
  return specs;
}

template <class P>
std::map<std::string, double> defaults_of(const std::vector<ParamSpec<P>>& specs) {
  P p;
  std::map<std::string, double> out;
  for (const auto& s : specs) out[s.name] = s.int_member ? static_cast<double>(p.*(s.int_member)) : p.*(s.real_member);
  return out;
}

template <class P>
P parse_params(const std::vector<ParamSpec<P>>& specs, const std::string& style,
               const std::map<std::string, double>& given) {
  P p;
  for (const auto& [name, value] : given) {
    auto it = std::find_if(specs.begin(), specs.end(), [&](const auto& s) { return name == s.name; });
    if (it == specs.end()) {
      std::string known;
      for (const auto& s : specs) known += std::string(known.empty() ? "" : ", ") + s.name;
      throw InvalidArgument("generate_map: unknown parameter '" + name + "' for style '" + style +
                            "' (known: " + known + ")");
    }
    if (!std::isfinite(value)) throw InvalidArgument(name + ": expected a finite number");
    if (it->int_member) {
      if (value != std::floor(value) || std::fabs(value) > 1e9)
        throw InvalidArgument(name + ": expected an integer, got " + std::to_string(value));
      p.*(it->int_member) = static_cast<int>(value);
    } else {
      p.*(it->real_member) = value;
    }
  }
  return p;
}

}  // namespace

std::vector<std::string> map_styles() { return {"dungeon", "field"}; }

std::map<std::string, double> map_style_defaults(const std::string& style) {
  if (style == "dungeon") return defaults_of(dungeon_specs());
  if (style == "field") return defaults_of(field_specs());
  throw InvalidArgument("style: unknown map style '" + style + "' (known: dungeon, field)");
}

void generate_map(OccupancyView out, std::uint64_t seed, const std::string& style,
                  const std::map<std::string, double>& params) {
  if (style == "dungeon")
    generate_dungeon(out, seed, parse_params(dungeon_specs(), style, params));
  else if (style == "field")
    generate_field(out, seed, parse_params(field_specs(), style, params));
  else
    throw InvalidArgument("style: unknown map style '" + style + "' (known: dungeon, field)");
}

OccupancyGrid generate_map(int width, int height, std::uint64_t seed, const std::string& style,
                           const std::map<std::string, double>& params) {
  if (width <= 0 || height <= 0 || width > (1 << 15) || height > (1 << 15))
    throw InvalidArgument("generate_map: width and height must be in [1, 32768], got " + std::to_string(width) +
                          " x " + std::to_string(height));
  OccupancyGrid g(height, width, kOccupied);
  generate_map(g.view(), seed, style, params);
  return g;
}

}  // namespace macronav
