#include "igv/sim/frame_stats.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace igv::sim {

namespace {

// Median of values[0, n) (finite, reordered in place), as numpy's float32 median.
float median_in_place(float* values, std::size_t n) {
  if (n == 0) return std::numeric_limits<float>::quiet_NaN();
  const std::size_t mid = n / 2;
  std::nth_element(values, values + mid, values + n);
  const float upper = values[mid];
  if (n % 2 == 1) return upper;
  const float lower = *std::max_element(values, values + mid);
  const float sum = lower + upper;  // float32, then halved: numpy's mean of the two middle values
  return sum / 2.0f;
}

// Dense slot of every pixel's instance id (-1 for pixels without one) and the ids in ascending order.
// Ids are dense in our worlds (box indices), so a lookup table is used when the range is modest; any
// other range goes through a sorted list of the distinct ids.
std::vector<std::int32_t> slots_of(const std::int32_t* instance, std::size_t n,
                                   std::vector<std::int32_t>& ids) {
  std::int32_t max_id = -1;
  for (std::size_t i = 0; i < n; ++i) max_id = std::max(max_id, instance[i]);
  std::vector<std::int32_t> slot(n, -1);
  if (max_id < 0) return slot;
  if (static_cast<std::size_t>(max_id) <= 4 * n + 4096) {
    std::vector<std::int32_t> table(static_cast<std::size_t>(max_id) + 1, -1);
    for (std::size_t i = 0; i < n; ++i)
      if (instance[i] >= 0) table[static_cast<std::size_t>(instance[i])] = 0;
    for (std::size_t id = 0; id < table.size(); ++id) {
      if (table[id] == 0) {
        table[id] = static_cast<std::int32_t>(ids.size());
        ids.push_back(static_cast<std::int32_t>(id));
      }
    }
    for (std::size_t i = 0; i < n; ++i)
      if (instance[i] >= 0) slot[i] = table[static_cast<std::size_t>(instance[i])];
    return slot;
  }
  for (std::size_t i = 0; i < n; ++i)
    if (instance[i] >= 0) ids.push_back(instance[i]);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  for (std::size_t i = 0; i < n; ++i) {
    if (instance[i] >= 0)
      slot[i] =
          static_cast<std::int32_t>(std::lower_bound(ids.begin(), ids.end(), instance[i]) - ids.begin());
  }
  return slot;
}

}  // namespace

InstanceStats instance_stats(const std::int32_t* instance, const std::int32_t* category, const float* depth,
                             std::size_t n) {
  InstanceStats out;
  const std::vector<std::int32_t> slot = slots_of(instance, n, out.ids);
  const std::size_t k = out.ids.size();
  out.categories.assign(k, 0);
  out.pixels.assign(k, 0);
  out.median_depth.assign(k, 0.0f);
  // Counting sort of the finite depths by slot: each instance's depths end up contiguous.
  std::vector<std::size_t> finite(k + 1, 0);
  for (std::size_t i = n; i-- > 0;) {  // backwards: the last write is the first pixel
    if (slot[i] < 0) continue;
    const auto s = static_cast<std::size_t>(slot[i]);
    out.categories[s] = category[i];
    ++out.pixels[s];
    if (std::isfinite(depth[i])) ++finite[s + 1];
  }
  for (std::size_t s = 0; s < k; ++s) finite[s + 1] += finite[s];
  std::vector<float> grouped(finite[k]);
  std::vector<std::size_t> cursor(finite.begin(), finite.end() - 1);
  for (std::size_t i = 0; i < n; ++i)
    if (slot[i] >= 0 && std::isfinite(depth[i]))
      grouped[cursor[static_cast<std::size_t>(slot[i])]++] = depth[i];
  for (std::size_t s = 0; s < k; ++s)
    out.median_depth[s] = median_in_place(grouped.data() + finite[s], finite[s + 1] - finite[s]);
  return out;
}

}  // namespace igv::sim
