#pragma once
// Expansion samples from a mixture (config weights w_*): IGM mass and VLM-SM value on unexplored
// cells, frontier cells, and uniform, all inside the local window around the robot.
//
// Weighted components draw a cell from a two-level table rebuilt each cycle over the window only:
// block sums (8x8 cells) with a cumulative array (binary search), then a scan inside the block.
// The rebuild costs O(window cells) (about 40k cells for a 10 m window at 0.05 m), cheaper than an
// alias table over the whole map, so the table is refreshed every cycle. A component without mass
// (no IGM, V = 0 everywhere, no frontiers) drops out and the weights renormalise.
#include <Eigen/Core>
#include <array>
#include <random>
#include <vector>

#include "igv/planning/planner_config.hpp"
#include "igv/planning/planner_types.hpp"

namespace igv::planning {

class MixtureSampler {
 public:
  enum Component { kIgm = 0, kVlm = 1, kFrontier = 2, kUniform = 3 };

  explicit MixtureSampler(const PlannerConfig& config);
  // Rebuilds the tables for this cycle's maps and robot position.
  void prepare(const PlannerInputs& in);
  // One world point (within a cell, uniformly jittered).
  Eigen::Vector2d sample();
  Component last_component() const { return last_; }
  std::mt19937_64& rng() { return rng_; }

 private:
  struct WeightedCells {
    std::vector<double> block_cdf;  // cumulative block sums
    std::vector<int> block_index;   // block id of each cdf entry (only blocks with mass)
    bool empty() const { return block_cdf.empty() || block_cdf.back() <= 0; }
  };
  template <typename Weight>
  void build(WeightedCells& table, Weight&& weight);
  Cell draw(const WeightedCells& table);
  template <typename Weight>
  Cell draw_in_block(int block, double target, Weight&& weight) const;
  Eigen::Vector2d jitter(const Cell& c);
  double uniform01() { return std::uniform_real_distribution<double>(0.0, 1.0)(rng_); }

  std::array<double, 4> weights_;
  double local_radius_;
  std::mt19937_64 rng_;
  const Grid2D* grid_ = nullptr;
  PlannerInputs const* in_ = nullptr;
  int row0_ = 0, row1_ = 0, col0_ = 0, col1_ = 0;  // window, inclusive
  int block_cols_ = 0;
  WeightedCells igm_, vlm_;
  std::vector<Cell> frontiers_;
  std::array<double, 4> active_cdf_{};
  Component last_ = kUniform;
};

}  // namespace igv::planning
