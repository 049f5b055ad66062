#pragma once
// The IGV-RRT tree: RRT* insertion and rewiring, RT-RRT* root moves and root-queue rewiring,
// repair of branches cut by map updates, and a node budget with pruning of low-value leaves.
//
// Invariants kept after every public call (check_invariants() verifies them):
//  - every alive node except the root has an alive parent and is in its parent's child list;
//  - cost(v) = cost(parent) + edge_cost(v), edge_cost(v) = length of the stored edge, and the edge
//    from the parent's pose ends at v's pose;
//  - every edge was collision-free on the map it was last checked against (revalidate() re-checks
//    after a map update and cuts/repairs what became blocked);
//  - every node reaches the root; size() <= max_nodes.
#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <string>
#include <utility>
#include <vector>

#include "igv/planning/edge_checker.hpp"
#include "igv/planning/planner_config.hpp"
#include "igv/planning/planner_types.hpp"
#include "igv/planning/spatial_hash.hpp"
#include "igv/planning/steering.hpp"

namespace igv::planning {

struct TreeNode {
  Pose pose;
  int parent = -1;
  double cost = 0.0;       // path length from the root
  double edge_cost = 0.0;  // length of the edge parent -> this
  EdgeShape edge;          // parent -> this
  std::vector<int> children;
  bool alive = false;
  bool detached = false;         // inside a cut branch that awaits repair
  std::uint32_t generation = 0;  // bumped when the slot is reused, so ids can be remembered safely
  double utility = 0.0;          // U_final from the latest cycle (pruning keeps valuable leaves)
};

class RrtTree {
 public:
  explicit RrtTree(const PlannerConfig& config);

  // A fresh tree with only the root, its spatial hash sized to the grid.
  void reset(const Grid2D& grid, const Pose& root);
  // No tree and no grid (the next plan() starts afresh).
  void clear();
  bool empty() const { return root_ < 0; }
  bool covers(const Grid2D& grid) const { return has_grid_ && grid == grid_; }

  int root() const { return root_; }
  int size() const { return size_; }
  int capacity() const { return static_cast<int>(nodes_.size()); }
  int max_nodes() const { return max_nodes_; }
  const TreeNode& node(int id) const { return nodes_[id]; }
  bool alive(int id) const { return id >= 0 && id < capacity() && nodes_[id].alive; }
  void set_utility(int id, double u) { nodes_[id].utility = u; }
  const Steering& steering() const { return steering_; }

  // One RRT* step toward `sample`: steer from the nearest node, choose the cheapest collision-free
  // parent in the neighbourhood, rewire the neighbours through the new node. Returns the new id, or
  // -1 (no progress, blocked, or the tree is at its node budget).
  int extend(const Eigen::Vector2d& sample, const EdgeChecker& checker);

  // RT-RRT* root move: a new root at the robot pose, the old root re-parented under it (or, if that
  // edge is blocked, its branch repaired node by node); the root queue restarts at the new root.
  // Needs one free slot: call prune() first when the tree is full.
  void move_root(const Pose& robot, const EdgeChecker& checker);

  // RT-RRT* root rewiring: continue the breadth-first queue from the root, trying to shorten each
  // visited node's neighbours through it; at most `budget` edge evaluations per call.
  void rewire_from_root(const EdgeChecker& checker, int budget);

  // Re-check the edges whose bounding box meets `dirty(x0, y0, x1, y1)` (a query on the cells that
  // became blocked); blocked branches are cut and then repaired or removed. Returns the number cut.
  template <typename Dirty>
  int revalidate(const EdgeChecker& checker, Dirty&& dirty);

  // Remove leaves with the lowest keep score (utility plus nearness to the root) until
  // size() <= target; nodes flagged in `keep` (indexed by id) are never removed.
  int prune(int target, const std::vector<char>& keep);

  // Node ids root ... id.
  std::vector<int> path_to(int id) const;
  std::vector<int> alive_ids() const;

  // Empty when every invariant above holds, else a description of the first violation.
  std::string check_invariants(const EdgeChecker* checker) const;

 private:
  int allocate(const Pose& pose);
  void release(int id);
  void link(int child, int parent, const EdgeShape& edge);
  void unlink(int child);
  void propagate_cost(int id);
  void set_detached(int id, bool detached);
  void remove_subtree(int id);
  // The max_neighbors nearest ids within the rewiring radius (RRT* neighbourhood).
  void gather_near(const Pose& pose, std::vector<int>& out);
  bool try_rewire(int from, int to, const EdgeChecker& checker);
  // Reconnect each cut node to its cheapest attached neighbour, or drop it and retry its children.
  void repair(std::deque<int> cut, const EdgeChecker& checker);

  int max_nodes_;
  double step_;
  double radius_;
  int max_neighbors_;
  int repair_budget_;
  Steering steering_;
  Grid2D grid_{0, 0, 1, 1, 1};
  bool has_grid_ = false;
  std::vector<TreeNode> nodes_;
  std::vector<int> free_;
  int root_ = -1;
  int size_ = 0;
  SpatialHash hash_;
  std::deque<int> root_queue_;
  std::vector<std::uint32_t> root_visit_;  // stamp per id: queued in the current root pass
  std::uint32_t root_stamp_ = 1;
  struct Candidate {
    double cost;
    int id;
    EdgeShape edge;
  };
  std::vector<int> near_;                        // scratch
  std::vector<std::pair<double, int>> near_d2_;  // scratch
  std::vector<Candidate> candidates_;            // scratch
};

template <typename Dirty>
int RrtTree::revalidate(const EdgeChecker& checker, Dirty&& dirty) {
  std::deque<int> cut;
  for (int id = 0; id < capacity(); ++id) {
    const TreeNode& n = nodes_[id];
    if (!n.alive || id == root_ || n.parent < 0) continue;
    // Every point of an edge lies within its length of the start pose.
    const Pose& p = nodes_[n.parent].pose;
    const double reach = n.edge_cost;
    if (!dirty(p.x - reach, p.y - reach, p.x + reach, p.y + reach)) continue;
    if (!checker.edge_free(steering_, p, n.edge)) cut.push_back(id);
  }
  // Unlink all first, so that no surviving link still crosses a blocked cell.
  for (int id : cut) {
    unlink(id);
    set_detached(id, true);
  }
  const int n_cut = static_cast<int>(cut.size());
  repair(std::move(cut), checker);
  return n_cut;
}

}  // namespace igv::planning
