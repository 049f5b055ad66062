#include "igv/planning/spatial_hash.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace igv::planning {

void SpatialHash::reset(double x0, double y0, double size_x, double size_y, double bucket_size) {
  if (!(bucket_size > 0) || !(size_x > 0) || !(size_y > 0)) {
    throw std::invalid_argument("SpatialHash needs a positive extent and bucket size, got bucket " +
                                std::to_string(bucket_size));
  }
  x0_ = x0;
  y0_ = y0;
  bucket_ = bucket_size;
  cols_ = std::max(1, static_cast<int>(std::ceil(size_x / bucket_size)));
  rows_ = std::max(1, static_cast<int>(std::ceil(size_y / bucket_size)));
  buckets_.assign(static_cast<std::size_t>(rows_) * cols_, {});
  bucket_of_.clear();
  slot_of_.clear();
  count_ = 0;
}

void SpatialHash::clear() {
  for (auto& b : buckets_) b.clear();
  std::fill(bucket_of_.begin(), bucket_of_.end(), -1);
  count_ = 0;
}

int SpatialHash::bucket_col(double x) const {
  return std::clamp(static_cast<int>(std::floor((x - x0_) / bucket_)), 0, cols_ - 1);
}

int SpatialHash::bucket_row(double y) const {
  return std::clamp(static_cast<int>(std::floor((y - y0_) / bucket_)), 0, rows_ - 1);
}

void SpatialHash::insert(int id, double x, double y) {
  if (id >= static_cast<int>(bucket_of_.size())) {
    bucket_of_.resize(id + 1, -1);
    slot_of_.resize(id + 1, -1);
  }
  if (bucket_of_[id] >= 0) remove(id);
  const int b = bucket_row(y) * cols_ + bucket_col(x);
  bucket_of_[id] = b;
  slot_of_[id] = static_cast<int>(buckets_[b].size());
  buckets_[b].push_back({id, x, y});
  ++count_;
}

void SpatialHash::remove(int id) {
  if (id < 0 || id >= static_cast<int>(bucket_of_.size()) || bucket_of_[id] < 0) return;
  auto& bucket = buckets_[bucket_of_[id]];
  const int slot = slot_of_[id];
  bucket[slot] = bucket.back();
  slot_of_[bucket[slot].id] = slot;
  bucket.pop_back();
  bucket_of_[id] = -1;
  --count_;
}

}  // namespace igv::planning
