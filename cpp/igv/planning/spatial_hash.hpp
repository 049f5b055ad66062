#pragma once
// Uniform-bucket spatial hash for neighbour queries on the planar tree and graph.
//
// The map is bounded (the shared Grid2D), so buckets are a dense array rather than a hash table:
// O(1) insert/remove (swap-remove with a per-id slot), radius queries touch the buckets
// overlapping the query disc, nearest queries grow rings of buckets outward.
#include <cstddef>
#include <vector>

namespace igv::planning {

class SpatialHash {
 public:
  // Covers [x0, x0 + size_x) x [y0, y0 + size_y); points outside are clamped into border buckets.
  void reset(double x0, double y0, double size_x, double size_y, double bucket_size);
  void insert(int id, double x, double y);
  void remove(int id);
  void clear();
  std::size_t size() const { return count_; }

  // Calls visit(id, squared_distance) for every point within radius of (x, y).
  template <typename Visit>
  void for_each_within(double x, double y, double radius, Visit&& visit) const {
    const double r2 = radius * radius;
    const int c0 = bucket_col(x - radius), c1 = bucket_col(x + radius);
    const int r0 = bucket_row(y - radius), r1 = bucket_row(y + radius);
    for (int r = r0; r <= r1; ++r) {
      for (int c = c0; c <= c1; ++c) {
        for (const Entry& e : buckets_[static_cast<std::size_t>(r) * cols_ + c]) {
          const double dx = e.x - x, dy = e.y - y, d2 = dx * dx + dy * dy;
          if (d2 <= r2) visit(e.id, d2);
        }
      }
    }
  }

  // The id nearest to (x, y) among points for which accept(id) holds, or -1 when none.
  template <typename Accept>
  int nearest(double x, double y, Accept&& accept) const {
    if (count_ == 0) return -1;
    const int bc = bucket_col(x), br = bucket_row(y);
    int best = -1;
    double best_d2 = 0;
    for (int ring = 0; ring <= std::max(rows_, cols_); ++ring) {
      // Every point in a bucket of ring k is at least (k - 1) buckets away.
      if (best >= 0) {
        const double lower = (ring - 1) * bucket_;
        if (lower > 0 && lower * lower > best_d2) break;
      }
      for (int r = br - ring; r <= br + ring; ++r) {
        if (r < 0 || r >= rows_) continue;
        const bool edge_row = r == br - ring || r == br + ring;
        for (int c = bc - ring; c <= bc + ring; c += (edge_row ? 1 : 2 * ring)) {
          if (c >= 0 && c < cols_) {
            for (const Entry& e : buckets_[static_cast<std::size_t>(r) * cols_ + c]) {
              const double dx = e.x - x, dy = e.y - y, d2 = dx * dx + dy * dy;
              if ((best < 0 || d2 < best_d2) && accept(e.id)) {
                best = e.id;
                best_d2 = d2;
              }
            }
          }
          if (ring == 0) break;
        }
      }
    }
    return best;
  }

 private:
  struct Entry {
    int id;
    double x;
    double y;
  };
  int bucket_col(double x) const;
  int bucket_row(double y) const;

  double x0_ = 0, y0_ = 0, bucket_ = 1;
  int rows_ = 0, cols_ = 0;
  std::size_t count_ = 0;
  std::vector<std::vector<Entry>> buckets_;
  std::vector<int> bucket_of_;  // per id, -1 when absent
  std::vector<int> slot_of_;
};

}  // namespace igv::planning
