#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "igv/mapping/occupancy_map.hpp"

using igv::mapping::CameraPose;
using igv::mapping::CellState;
using igv::mapping::DepthInsertOptions;
using igv::mapping::DepthView;
using igv::mapping::Grid2D;
using igv::mapping::OccupancyMap;

namespace {

constexpr int kW = 160;
constexpr int kH = 120;
constexpr double kHfov = M_PI / 2.0;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

std::int8_t at(const std::vector<std::int8_t>& p, const Grid2D& g, double x, double y) {
  const auto c = g.world_to_cell(x, y);
  return p[g.index(c.row, c.col)];
}

// Brute-force reference of the projection rule: probe the octree at the centre of every
// voxel overlapping each cell (grid and octree are aligned in these tests).
std::vector<std::int8_t> probe_projection(const OccupancyMap& map, double z_min, double z_max) {
  const Grid2D& g = map.grid();
  const double res = map.octree_resolution();
  const double step = std::min(res, g.resolution());
  std::vector<std::int8_t> out(g.size(), -1);
  for (int r = 0; r < g.height(); ++r) {
    for (int c = 0; c < g.width(); ++c) {
      std::int8_t s = -1;
      const double x0 = g.origin_x() + c * g.resolution(), y0 = g.origin_y() + r * g.resolution();
      for (double x = x0 + 0.5 * step; x < x0 + g.resolution(); x += step) {
        for (double y = y0 + 0.5 * step; y < y0 + g.resolution(); y += step) {
          for (double z = (std::floor(z_min / res) + 0.5) * res; z < z_max + 0.5 * res; z += res) {
            const auto* node = map.octree().search(x, y, z);
            if (node != nullptr) s = std::max<std::int8_t>(s, map.octree().isNodeOccupied(node) ? 1 : 0);
          }
        }
      }
      out[g.index(r, c)] = s;
    }
  }
  return out;
}

// Camera at (0.02, 0.03, 1.0) facing +x toward an infinite wall x = 3.05 (mid-voxel).
constexpr double kWallX = 3.05;
const CameraPose kFacingWall{0.02, 0.03, 1.0, 0.0, 0.0};

std::vector<float> wall_depth() {
  return std::vector<float>(kW * kH, static_cast<float>(kWallX - kFacingWall.x));
}

}  // namespace

TEST(OccupancyMap, FlatWallIsOccupiedExactlyAtItsColumnFreeInFrontUnknownBehind) {
  for (double grid_res : {0.1, 0.05}) {
    const Grid2D grid(-2.0, -5.0, grid_res, static_cast<int>(8.0 / grid_res),
                      static_cast<int>(10.0 / grid_res));
    OccupancyMap map(grid, 0.1);
    const std::vector<float> depth = wall_depth();
    const auto stats = map.insert_depth(DepthView{depth.data(), kH, kW}, kFacingWall, {kHfov, 6.0});
    EXPECT_EQ(stats.hits, static_cast<std::size_t>(kW * kH));
    const auto& p = map.project(0.1, 1.5);
    // Hits span y = y0 +- d * tan(45 deg) * 79.5 / 80 at the outermost pixel centres.
    const double half_span = (kWallX - kFacingWall.x) * 79.5 / 80.0;
    for (int r = 0; r < grid.height(); ++r) {
      for (int c = 0; c < grid.width(); ++c) {
        const auto centre = grid.cell_center(r, c);
        const double x = centre.x(), y = centre.y();
        const std::int8_t s = p[grid.index(r, c)];
        const bool wall_column = x > 3.0 && x < 3.1;
        // A cell is occupied when its 0.1 m voxel holds a hit.
        const double y_lo = std::floor(y / 0.1) * 0.1, y_hi = y_lo + 0.1;
        const bool hit_rows =
            y_hi > kFacingWall.y - half_span + 1e-9 && y_lo < kFacingWall.y + half_span - 1e-9;
        if (wall_column && hit_rows) {
          EXPECT_EQ(s, 1) << "wall cell (" << r << ", " << c << ")";
        } else {
          EXPECT_NE(s, 1) << "only the wall is occupied, cell (" << r << ", " << c << ")";
        }
        if (x > 3.1) {
          EXPECT_EQ(s, -1) << "behind the wall is unknown";
        }
        // Inside the FOV wedge with a voxel of margin: free.
        if (x > 0.3 && x < 2.9 && std::abs(y - kFacingWall.y) < (x - kFacingWall.x) - 0.3) {
          EXPECT_EQ(s, 0) << "in front of the wall, cell (" << r << ", " << c << ")";
        }
        if (x < -0.2) {
          EXPECT_EQ(s, -1) << "behind the camera is unknown";
        }
      }
    }
    EXPECT_EQ(map.project_full(0.1, 1.5), p);
  }
}

TEST(OccupancyMap, NanAndInvalidPixelsFollowTheDocumentedRules) {
  const Grid2D grid(-2.0, -5.0, 0.1, 80, 100);
  const std::vector<float> nan_depth(kW * kH, kNaN);
  {
    OccupancyMap map(grid);
    const auto stats = map.insert_depth(DepthView{nan_depth.data(), kH, kW}, kFacingWall, {kHfov, 2.0});
    EXPECT_EQ(stats.no_return, static_cast<std::size_t>(kW * kH));
    for (auto s : map.project()) EXPECT_EQ(s, -1) << "NaN inserts nothing by default";
  }
  {
    OccupancyMap map(grid);
    DepthInsertOptions clear{kHfov, 2.0};
    clear.clear_no_return = true;
    map.insert_depth(DepthView{nan_depth.data(), kH, kW}, kFacingWall, clear);
    const auto& p = map.project();
    EXPECT_EQ(at(p, grid, 1.0, kFacingWall.y), 0) << "cleared up to max_range";
    EXPECT_EQ(at(p, grid, 1.85, kFacingWall.y), 0);
    EXPECT_EQ(at(p, grid, 2.3, kFacingWall.y), -1) << "nothing beyond max_range";
    for (auto s : p) EXPECT_NE(s, 1) << "no hit from a no-return ray";
  }
  {
    OccupancyMap map(grid);
    std::vector<float> bad(kW * kH);
    for (std::size_t i = 0; i < bad.size(); ++i) {
      const float values[] = {0.0f, -1.0f, std::numeric_limits<float>::infinity(),
                              -std::numeric_limits<float>::infinity(), 0.2f};
      bad[i] = values[i % 5];
    }
    DepthInsertOptions options{kHfov, 5.0};
    options.min_range = 0.5;  // 0.2 m is inside the blind zone
    const auto stats = map.insert_depth(DepthView{bad.data(), kH, kW}, kFacingWall, options);
    EXPECT_EQ(stats.invalid, bad.size());
    EXPECT_EQ(map.octree().size(), 0u) << "invalid pixels insert nothing";
  }
  {
    OccupancyMap map(grid);
    const std::vector<float> far(kW * kH, 4.0f);  // beyond max_range 2 m: truncated
    const auto stats = map.insert_depth(DepthView{far.data(), kH, kW}, kFacingWall, {kHfov, 2.0});
    EXPECT_EQ(stats.truncated, far.size());
    const auto& p = map.project();
    EXPECT_EQ(at(p, grid, 1.5, kFacingWall.y), 0);
    EXPECT_EQ(at(p, grid, 2.5, kFacingWall.y), -1);
    EXPECT_EQ(at(p, grid, 4.05, kFacingWall.y), -1) << "a truncated return is not a hit";
  }
}

TEST(OccupancyMap, IncrementalProjectionEqualsFullRecomputeAndBruteForce) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> xy(-3.0, 3.0), yaw(-M_PI, M_PI), pitch(-0.4, 0.2),
      depth_value(0.3, 4.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (double grid_res : {0.05, 0.1, 0.2}) {
    const Grid2D grid(-4.0, -4.0, grid_res, static_cast<int>(8.0 / grid_res),
                      static_cast<int>(8.0 / grid_res));
    OccupancyMap map(grid, 0.1);
    std::vector<float> depth(40 * 30);
    for (int frame = 0; frame < 12; ++frame) {
      for (auto& d : depth) d = unit(rng) < 0.1 ? kNaN : static_cast<float>(depth_value(rng));
      const CameraPose pose{xy(rng), xy(rng), 0.3 + 1.2 * unit(rng), yaw(rng), pitch(rng)};
      DepthInsertOptions options{1.4, 3.5};
      options.clear_no_return = frame % 2 == 0;
      map.insert_depth(DepthView{depth.data(), 30, 40}, pose, options);
      const auto& incremental = map.project(0.25, 1.15);
      ASSERT_EQ(incremental, map.project_full(0.25, 1.15)) << "grid " << grid_res << " frame " << frame;
      if (frame % 4 == 3) {
        ASSERT_EQ(incremental, probe_projection(map, 0.25, 1.15))
            << "grid " << grid_res << " frame " << frame;
        map.project(0.0, 0.5);  // a band switch recomputes; switching back must stay consistent
      }
    }
  }
}

TEST(OccupancyMap, BtRoundTripGivesEqualProjections) {
  const Grid2D grid(-2.0, -5.0, 0.05, 160, 200);
  OccupancyMap map(grid);
  const std::vector<float> depth = wall_depth();
  map.insert_depth(DepthView{depth.data(), kH, kW}, kFacingWall, {kHfov, 6.0});
  const std::string path = ::testing::TempDir() + "occupancy_roundtrip.bt";
  map.save(path);
  OccupancyMap loaded(grid, 0.3);  // adopts the file's 0.1 m
  loaded.load(path);
  EXPECT_DOUBLE_EQ(loaded.octree_resolution(), 0.1);
  EXPECT_EQ(loaded.project(0.1, 1.5), map.project(0.1, 1.5));
  EXPECT_EQ(loaded.project(0.5, 0.9), map.project(0.5, 0.9));
  std::remove(path.c_str());
}

TEST(OccupancyMap, LoadErrorsNameThePathAndKeepTheMap) {
  const Grid2D grid(-2.0, -5.0, 0.1, 80, 100);
  OccupancyMap map(grid);
  const std::vector<float> depth = wall_depth();
  map.insert_depth(DepthView{depth.data(), kH, kW}, kFacingWall, {kHfov, 6.0});
  const auto before = map.project();
  const std::string missing = ::testing::TempDir() + "does_not_exist.bt";
  try {
    map.load(missing);
    FAIL() << "expected runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  const std::string garbage = ::testing::TempDir() + "garbage.bt";
  {
    std::FILE* f = std::fopen(garbage.c_str(), "w");
    std::fputs("not an octree\n", f);
    std::fclose(f);
  }
  EXPECT_THROW(map.load(garbage), std::invalid_argument);
  EXPECT_EQ(map.project(), before);
  EXPECT_THROW(map.save("/nonexistent_dir/x.bt"), std::runtime_error);
  std::remove(garbage.c_str());
}

TEST(OccupancyMap, NavigableKeepsRobotRadiusFromOccupiedCells) {
  // Hand-made projection: one occupied cell in a free 11x11 grid with an unknown corner.
  const Grid2D grid(0.0, 0.0, 0.1, 11, 11);
  std::vector<std::int8_t> p(grid.size(), 0);
  p[grid.index(5, 5)] = 1;
  p[grid.index(0, 0)] = -1;
  const auto mask = igv::mapping::navigable_mask(p, grid, 0.2);
  for (int r = 0; r < 11; ++r) {
    for (int c = 0; c < 11; ++c) {
      const double dist = 0.1 * std::hypot(r - 5, c - 5);
      const bool expected = dist > 0.2 + 1e-12 && !(r == 0 && c == 0);
      EXPECT_EQ(mask[grid.index(r, c)], expected ? 1 : 0) << r << "," << c;
    }
  }
  // No occupied cell at all: every free cell is navigable.
  std::vector<std::int8_t> open(grid.size(), 0);
  for (auto m : igv::mapping::navigable_mask(open, grid, 0.5)) EXPECT_EQ(m, 1);
}

TEST(OccupancyMap, DistanceTransformMatchesBruteForce) {
  std::mt19937 rng(3);
  std::bernoulli_distribution site(0.03);
  const int h = 23, w = 31;
  std::vector<std::uint8_t> sites(h * w);
  for (auto& s : sites) s = site(rng);
  const auto d2 = igv::mapping::squared_distance_to_sites(sites, h, w);
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) {
      double best = std::numeric_limits<double>::infinity();
      for (int i = 0; i < h * w; ++i) {
        if (sites[i]) best = std::min(best, double((i / w - r) * (i / w - r) + (i % w - c) * (i % w - c)));
      }
      EXPECT_EQ(d2[r * w + c], best);
    }
  }
}

TEST(OccupancyMap, FrontiersAreFreeCellsTouchingUnknown) {
  const Grid2D grid(-2.0, -5.0, 0.1, 80, 100);
  OccupancyMap map(grid);
  const std::vector<float> depth = wall_depth();
  map.insert_depth(DepthView{depth.data(), kH, kW}, kFacingWall, {kHfov, 6.0});
  const auto& p = map.project();
  const auto frontiers = map.frontiers();
  ASSERT_FALSE(frontiers.empty());
  std::vector<std::uint8_t> is_frontier(grid.size(), 0);
  for (const auto& f : frontiers) {
    ASSERT_EQ(p[grid.index(f.row, f.col)], 0);
    bool touches = false;
    for (auto [dr, dc] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
      const int r = f.row + dr, c = f.col + dc;
      touches |= grid.contains(r, c) && p[grid.index(r, c)] == -1;
    }
    EXPECT_TRUE(touches);
    is_frontier[grid.index(f.row, f.col)] = 1;
  }
  // Completeness: every free cell with an unknown 4-neighbour is listed.
  EXPECT_EQ(is_frontier, map.frontier_mask());
  std::size_t expected = 0;
  for (int r = 0; r < grid.height(); ++r) {
    for (int c = 0; c < grid.width(); ++c) {
      if (p[grid.index(r, c)] != 0) continue;
      bool touches = false;
      for (auto [dr, dc] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        touches |= grid.contains(r + dr, c + dc) && p[grid.index(r + dr, c + dc)] == -1;
      }
      expected += touches;
    }
  }
  EXPECT_EQ(frontiers.size(), expected);
}

TEST(OccupancyMap, RejectsBadInput) {
  const Grid2D grid(-2.0, -5.0, 0.1, 80, 100);
  EXPECT_THROW(OccupancyMap(grid, 0.0), std::invalid_argument);
  EXPECT_THROW(OccupancyMap(grid, std::nan("")), std::invalid_argument);
  EXPECT_THROW(OccupancyMap(Grid2D(1e6, 0.0, 0.1, 10, 10), 0.1), std::invalid_argument);
  OccupancyMap map(grid);
  const std::vector<float> depth = wall_depth();
  const DepthView image{depth.data(), kH, kW};
  auto message = [&](auto&& call) {
    try {
      call();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_NE(message([&] {
              map.insert_depth(image, kFacingWall, {0.0, 5.0});
            }).find("hfov"),
            std::string::npos);
  EXPECT_NE(message([&] {
              map.insert_depth(image, kFacingWall, {M_PI, 5.0});
            }).find("hfov"),
            std::string::npos);
  EXPECT_NE(message([&] {
              map.insert_depth(image, kFacingWall, {1.0, -1.0});
            }).find("max_range"),
            std::string::npos);
  DepthInsertOptions bad_min{1.0, 5.0};
  bad_min.min_range = 6.0;
  EXPECT_NE(message([&] { map.insert_depth(image, kFacingWall, bad_min); }).find("min_range"),
            std::string::npos);
  EXPECT_NE(message([&] {
              map.insert_depth(image, CameraPose{0, std::nan(""), 1, 0, 0}, {1.0, 5.0});
            }).find("pose"),
            std::string::npos);
  EXPECT_NE(message([&] {
              map.insert_depth(DepthView{depth.data(), 0, kW}, kFacingWall, {1.0, 5.0});
            }).find("depth"),
            std::string::npos);
  EXPECT_NE(message([&] { map.project(1.0, 0.5); }).find("z_min"), std::string::npos);
  EXPECT_NE(message([&] { map.navigable(-0.1); }).find("robot_radius"), std::string::npos);
}

namespace {

std::string invalid_argument_message(const std::function<void()>& call) {
  try {
    call();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no exception";
}

}  // namespace

TEST(OccupancyMap, OctreeResolutionOutsideTheDocumentedRangeIsRejected) {
  const Grid2D grid(-2.0, -5.0, 0.1, 80, 100);
  for (double res : {1e300, 10.0, 1.5, 0.005, 1e-300, -0.1}) {
    const std::string m = invalid_argument_message([&] { OccupancyMap map(grid, res); });
    EXPECT_NE(m.find("octree_resolution must be in [0.01, 1] m"), std::string::npos) << res << ": " << m;
  }
  for (double res : {igv::mapping::kMinOctreeResolution, 0.05, 0.1, igv::mapping::kMaxOctreeResolution}) {
    EXPECT_DOUBLE_EQ(OccupancyMap(grid, res).octree_resolution(), res);
  }
  // Huge finite grid coordinates are refused without undefined int conversions.
  const std::string m = invalid_argument_message([&] { OccupancyMap map(Grid2D(1e300, 0.0, 0.1, 10, 10)); });
  EXPECT_NE(m.find("key range"), std::string::npos) << m;
}

TEST(OccupancyMap, SensorBeyondTheKeyRangeIsOneErrorAndInsertsNothing) {
  // The key range at 0.1 m is [-3276.8, 3276.8) m per axis; a grid near the edge is still valid.
  const Grid2D grid(3200.0, -5.0, 0.1, 70, 100);
  OccupancyMap map(grid, 0.1);
  const std::vector<float> depth(kW * kH, 2.0f);
  const DepthView image{depth.data(), kH, kW};
  ::testing::internal::CaptureStderr();
  for (double x : {4000.0, 3275.0, -1e300}) {
    const std::string m = invalid_argument_message([&] {
      map.insert_depth(image, CameraPose{x, 0.0, 1.0, 0.0, 0.0}, {kHfov, 5.0});
    });
    EXPECT_NE(m.find("reaches outside the octree key range [-3276.8, 3276.8) m"), std::string::npos)
        << x << ": " << m;
  }
  // z counts too: a camera 3300 m up.
  EXPECT_NE(invalid_argument_message([&] {
              map.insert_depth(image, CameraPose{3230.0, 0.0, 3300.0, 0.0, 0.0}, {kHfov, 5.0});
            }).find("key range"),
            std::string::npos);
  // max_range counts: 1e300 m of reach from a valid origin.
  EXPECT_NE(invalid_argument_message([&] {
              map.insert_depth(image, CameraPose{3230.0, 0.0, 1.0, 0.0, 0.0}, {kHfov, 1e300});
            }).find("key range"),
            std::string::npos);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(map.octree().size(), 0u);
  // Inside the key range with its reach: inserted as usual.
  const auto stats = map.insert_depth(image, CameraPose{3230.0, 0.0, 1.0, 0.0, 0.0}, {kHfov, 5.0});
  EXPECT_EQ(stats.hits, static_cast<std::size_t>(kW * kH));
  EXPECT_GT(map.octree().size(), 0u);
}

TEST(OccupancyMap, AReturnOutsideTheKeyRangeIsATruncatedRayNotAGarbageKey) {
  const Grid2D grid(-2.0, -5.0, 0.1, 80, 100);
  // A float32 depth of 1e30 m (finite) in every pixel: every ray is truncated at max_range, exactly
  // like a return at 100 m (inside the key range) that is also beyond max_range.
  OccupancyMap far(grid), near(grid);
  const std::vector<float> huge(kW * kH, 1e30f), beyond(kW * kH, 100.0f);
  ::testing::internal::CaptureStderr();
  const auto s_far = far.insert_depth(DepthView{huge.data(), kH, kW}, kFacingWall, {kHfov, 3.0});
  const auto s_near = near.insert_depth(DepthView{beyond.data(), kH, kW}, kFacingWall, {kHfov, 3.0});
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(s_far.truncated, static_cast<std::size_t>(kW * kH));
  EXPECT_EQ(s_far.hits, 0u);
  EXPECT_EQ(s_near.truncated, s_far.truncated);
  const auto p_far = far.project(), p_near = near.project();
  std::size_t free_cells = 0, occupied = 0;
  for (const auto v : p_far) {
    free_cells += v == static_cast<std::int8_t>(CellState::Free);
    occupied += v == static_cast<std::int8_t>(CellState::Occupied);
  }
  EXPECT_EQ(occupied, 0u);
  EXPECT_GT(free_cells, 100u);  // a 3 m free wedge
  // Same free wedge up to voxel rounding of the two ray ends (100 m vs the clipped max_range + 1 voxel).
  std::size_t differ = 0;
  for (std::size_t i = 0; i < p_far.size(); ++i) differ += p_far[i] != p_near[i];
  EXPECT_LT(differ, free_cells / 10) << differ << " of " << free_cells;
}

// ---- The batched insertion is OctoMap's own update -------------------------------------------------

namespace {

// Every leaf of a tree as (key, depth, log-odds), in the iterator's (deterministic, structure-defined) order.
struct Leaf {
  octomap::OcTreeKey key;
  unsigned depth;
  float log_odds;
  bool operator==(const Leaf& o) const { return key == o.key && depth == o.depth && log_odds == o.log_odds; }
};
std::vector<Leaf> leaves(const octomap::OcTree& tree) {
  std::vector<Leaf> out;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    out.push_back({it.getKey(), it.getDepth(), it->getLogOdds()});
  }
  return out;
}

// Random frames like a robot's: poses inside a 6 x 6 m area, depths 0.3..4.5 m with NaN holes, a few far
// returns beyond max_range (truncated rays).
struct RandomFrames {
  std::mt19937 rng;
  std::vector<float> depth = std::vector<float>(48 * 36);
  explicit RandomFrames(unsigned seed) : rng(seed) {}
  CameraPose next() {
    std::uniform_real_distribution<double> xy(-3.0, 3.0), yaw(-M_PI, M_PI), pitch(-0.4, 0.3), unit(0.0, 1.0);
    for (auto& d : depth) {
      const double r = unit(rng);
      d = r < 0.1 ? kNaN : static_cast<float>(r < 0.15 ? 4.0 + 6.0 * unit(rng) : 0.3 + 4.2 * unit(rng));
    }
    return CameraPose{xy(rng), xy(rng), 0.3 + 1.2 * unit(rng), yaw(rng), pitch(rng)};
  }
  DepthView view() const { return DepthView{depth.data(), 36, 48}; }
};

}  // namespace

TEST(OccupancyMap, RayKeysAreTheLibrarysKeysRayByRay) {
  std::mt19937 rng(3);
  for (double resolution : {0.05, 0.1, 0.2, 0.37}) {
    octomap::OcTree tree(resolution);
    std::uniform_real_distribution<double> coord(-8.0, 8.0);
    octomap::KeyRay library;
    for (int i = 0; i < 20000; ++i) {
      octomap::point3d origin(static_cast<float>(coord(rng)), static_cast<float>(coord(rng)),
                              static_cast<float>(coord(rng) * 0.2));
      octomap::point3d end(static_cast<float>(coord(rng)), static_cast<float>(coord(rng)),
                           static_cast<float>(coord(rng) * 0.2));
      if (i % 5 == 1) end = octomap::point3d(origin.x() + 2.0F, origin.y(), origin.z());  // axis-aligned
      if (i % 5 == 2) origin = tree.keyToCoord(tree.coordToKey(origin));                  // a voxel centre
      if (i % 5 == 3) end = origin;                                                       // zero length
      ASSERT_TRUE(tree.computeRayKeys(origin, end, library));
      const std::vector<octomap::OcTreeKey> expected(library.begin(), library.end());
      ASSERT_EQ(igv::mapping::ray_keys(tree, origin, end), expected)
          << "resolution " << resolution << " ray " << i;
    }
  }
}

TEST(OccupancyMap, BatchedInsertGivesTheLibrarysOctreeAndProjection) {
  for (double resolution : {0.1, 0.05}) {
    const Grid2D grid(-4.0, -4.0, 0.05, 160, 160);
    OccupancyMap batched(grid, resolution), reference(grid, resolution);
    batched.project(0.1, 1.5);
    reference.project(0.1, 1.5);
    RandomFrames frames(11);
    for (int frame = 0; frame < 12; ++frame) {
      const CameraPose pose = frames.next();
      DepthInsertOptions options{1.4, 4.0, 0.2};
      options.clear_no_return = frame % 3 == 0;
      batched.insert_depth(frames.view(), pose, options);
      options.method = igv::mapping::InsertMethod::OctomapReference;
      reference.insert_depth(frames.view(), pose, options);
      ASSERT_EQ(batched.project(0.1, 1.5), reference.project(0.1, 1.5)) << "frame " << frame;
    }
    EXPECT_EQ(batched.octree().size(), reference.octree().size());
    EXPECT_EQ(leaves(batched.octree()), leaves(reference.octree()));
    EXPECT_EQ(batched.project(0.4, 0.8), reference.project(0.4, 0.8));
  }
}

TEST(OccupancyMap, BatchedInsertIntoAPrunedTreeExpandsAndStopsLikeTheLibrary) {
  // A loaded .bt holds pruned leaves (one node for 8^k voxels): clamped ones that an update in their
  // direction cannot change, others that must be expanded.
  octomap::OcTree source(0.1);
  for (double x = -2.0; x < 2.0; x += 0.1) {
    for (double y = -2.0; y < 2.0; y += 0.1) {
      for (double z = 0.0; z < 1.6; z += 0.1) {
        const bool wall = x > 1.2;
        for (int k = 0; k < (wall ? 1 : 6); ++k)
          source.updateNode(x + 0.05, y + 0.05, z + 0.05, wall);  // free: clamped
      }
    }
  }
  source.updateInnerOccupancy();
  source.prune();
  const std::string path = ::testing::TempDir() + "occupancy_pruned.bt";
  ASSERT_TRUE(source.writeBinary(path));
  const Grid2D grid(-4.0, -4.0, 0.05, 160, 160);
  OccupancyMap batched(grid), reference(grid);
  batched.load(path);
  reference.load(path);
  ASSERT_LT(leaves(batched.octree()).size(), 64000u);  // pruned: fewer leaves than voxels
  RandomFrames frames(5);
  for (int frame = 0; frame < 15; ++frame) {
    const CameraPose pose = frames.next();
    DepthInsertOptions options{1.4, 4.0, 0.2};
    batched.insert_depth(frames.view(), pose, options);
    options.method = igv::mapping::InsertMethod::OctomapReference;
    reference.insert_depth(frames.view(), pose, options);
  }
  EXPECT_EQ(leaves(batched.octree()), leaves(reference.octree()));
  EXPECT_EQ(batched.project(0.1, 1.5), reference.project(0.1, 1.5));
  EXPECT_EQ(batched.project(0.1, 1.5), batched.project_full(0.1, 1.5));
  std::remove(path.c_str());
}

TEST(OccupancyMap, PinnedBandsStayInPlaceAndTakeChangesListsEveryChangedCell) {
  const Grid2D grid(-4.0, -4.0, 0.05, 160, 160);
  OccupancyMap map(grid);
  const std::vector<std::int8_t>& pinned = map.pin_band(0.1, 1.5);
  const std::int8_t* address = pinned.data();
  auto first = map.take_changes(0.1, 1.5);
  EXPECT_TRUE(first.all);
  std::vector<std::int8_t> previous = pinned;
  RandomFrames frames(9);
  for (int frame = 0; frame < 10; ++frame) {
    map.insert_depth(frames.view(), frames.next(), {1.4, 4.0, 0.2});
    map.project(0.3, 0.9);  // another band in between: the pinned one keeps its cache
    const auto changes = map.take_changes(0.1, 1.5);
    ASSERT_FALSE(changes.all);
    ASSERT_EQ(changes.projection->data(), address);
    ASSERT_EQ(*changes.projection, map.project_full(0.1, 1.5));
    std::vector<std::uint8_t> listed(grid.size(), 0);
    for (const int i : changes.cells) {
      ASSERT_EQ(listed[i], 0) << "cell " << i << " listed twice";
      listed[i] = 1;
    }
    for (std::size_t i = 0; i < grid.size(); ++i) {
      if (pinned[i] != previous[i]) ASSERT_TRUE(listed[i]) << "changed cell " << i << " not listed";
    }
    ASSERT_EQ(map.frontier_mask(0.1, 1.5), igv::mapping::frontier_mask(pinned, grid.height(), grid.width()));
    previous = pinned;
  }
  map.pin_band(0.0, 0.5);
  map.pin_band(0.5, 1.0);
  map.pin_band(1.0, 1.5);
  EXPECT_THROW(map.pin_band(1.5, 2.0), std::invalid_argument);  // kMaxPinnedBands
}

// insert_depth() against the library fed the points of world_ray() (pinhole.hpp): the same octree, one
// ray per distinct endpoint voxel (truncated rays end at max_range), and the keys computeRayKeys gives
// each ray as InsertStats' ray work. Half the frames clear no-return pixels to max_range.
TEST(OccupancyMap, InsertDepthIsTheLibraryOnWorldRayPointsAndCountsItsRayWork) {
  const Grid2D grid(-4.0, -4.0, 0.05, 160, 160);
  RandomFrames frames(5);
  for (int frame = 0; frame < 6; ++frame) {
    OccupancyMap map(grid, 0.1);
    const CameraPose pose = frames.next();
    DepthInsertOptions options{1.4, 4.0};
    options.clear_no_return = frame % 2 == 1;
    const auto stats = map.insert_depth(frames.view(), pose, options);

    octomap::OcTree library(0.1);
    const igv::mapping::PinholeCamera camera(48, 36, options.hfov);  // frames.view(): 36 rows of 48
    const Eigen::Vector3d origin = pose.origin();
    const octomap::point3d sensor(static_cast<float>(origin.x()), static_cast<float>(origin.y()),
                                  static_cast<float>(origin.z()));
    octomap::Pointcloud cloud;
    octomap::KeySet endpoints;
    for (int v = 0; v < 36; ++v) {
      for (int u = 0; u < 48; ++u) {
        const float d = frames.depth[v * 48 + u];
        const Eigen::Vector3d ray = camera.world_ray(pose, v, u);
        if (std::isnan(d) && !options.clear_no_return) continue;
        const Eigen::Vector3d p = std::isnan(d) ? origin + (options.max_range + 0.1) * ray.normalized()
                                                : origin + static_cast<double>(d) * ray;
        const octomap::point3d point(static_cast<float>(p.x()), static_cast<float>(p.y()),
                                     static_cast<float>(p.z()));
        cloud.push_back(point);
        endpoints.insert(library.coordToKey(point));
      }
    }
    library.insertPointCloud(cloud, sensor, options.max_range, /*lazy_eval=*/true, /*discretize=*/true);
    EXPECT_EQ(leaves(map.octree()), leaves(library)) << "frame " << frame;

    std::size_t voxels = 0;
    octomap::KeyRay ray;
    for (const octomap::OcTreeKey& key : endpoints) {
      octomap::point3d end = library.keyToCoord(key);
      if ((end - sensor).norm() > options.max_range) {
        end = sensor + (end - sensor).normalized() * static_cast<float>(options.max_range);
      }
      ASSERT_TRUE(library.computeRayKeys(sensor, end, ray));
      voxels += ray.size();
    }
    EXPECT_EQ(stats.rays, endpoints.size()) << "frame " << frame;
    EXPECT_EQ(stats.ray_voxels, voxels) << "frame " << frame;
    EXPECT_GT(voxels, 10 * endpoints.size());  // rays of a few metres: tens of voxels each
  }
  OccupancyMap by_library(grid, 0.1);
  DepthInsertOptions reference{1.4, 4.0};
  reference.method = igv::mapping::InsertMethod::OctomapReference;
  const auto stats = by_library.insert_depth(frames.view(), frames.next(), reference);
  EXPECT_EQ(stats.rays, 0U);  // documented: counted by the batched insert only
  EXPECT_EQ(stats.ray_voxels, 0U);
}
