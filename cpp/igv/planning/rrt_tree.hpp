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
#include <cstddef>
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

// The child ids of a tree node. Most nodes have at most a few children, so up to kInline ids are stored
// in place and only larger lists go to the heap: walking a subtree (cost propagation after a rewire or a
// root move, which visits every node) then reads one cache line per node. Element order is that of the
// std::vector<int> it stands in for: push_back appends, pop_back drops the last.
class ChildList {
 public:
  static constexpr int kInline = 5;
  ChildList() = default;
  ChildList(const ChildList& other) { copy_from(other); }
  ChildList(ChildList&& other) noexcept { take_from(other); }
  ChildList& operator=(const ChildList& other);
  ChildList& operator=(ChildList&& other) noexcept;
  ~ChildList() { clear(); }

  int size() const { return size_; }
  bool empty() const { return size_ == 0; }
  const int* begin() const { return on_heap() ? heap() : slots_; }
  const int* end() const { return begin() + size_; }
  int* begin() { return on_heap() ? heap() : slots_; }
  int* end() { return begin() + size_; }
  int back() const { return begin()[size_ - 1]; }
  void push_back(int id);
  void pop_back();
  void clear();

 private:
  // On the heap, slots_ holds the array's address (memcpy'd into the first two slots) and its capacity.
  bool on_heap() const { return size_ > kInline; }
  int* heap() const;
  void set_heap(int* data, int capacity);
  int capacity() const { return slots_[2]; }
  void copy_from(const ChildList& other);
  void take_from(ChildList& other) noexcept;

  int slots_[kInline] = {};
  int size_ = 0;
};

// The fields that cost propagation, pruning and the candidate scan read come first, in one cache line;
// the geometry is in the second.
struct alignas(64) TreeNode {
  double cost = 0.0;       // path length from the root
  double edge_cost = 0.0;  // length of the edge parent -> this
  double utility = 0.0;    // U_final from the latest cycle (pruning keeps valuable leaves)
  int parent = -1;
  std::uint32_t generation = 0;  // bumped when the slot is reused, so ids can be remembered safely
  bool alive = false;
  bool detached = false;  // inside a cut branch that awaits repair
  ChildList children;
  Pose pose;
  EdgeShape edge;  // parent -> this
};
static_assert(offsetof(TreeNode, pose) <= 64, "the propagation fields of a TreeNode fill one cache line");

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
  std::vector<int> stack_;                       // scratch of the subtree walks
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
