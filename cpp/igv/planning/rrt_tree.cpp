#include "igv/planning/rrt_tree.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

namespace igv::planning {
namespace {

constexpr double kCostEps = 1e-9;  // a rewire must strictly improve, so ancestors are never re-parented

double distance(const Pose& a, const Pose& b) { return std::hypot(a.x - b.x, a.y - b.y); }

struct ByCost {
  template <typename C>
  bool operator()(const C& a, const C& b) const {
    return a.cost < b.cost || (a.cost == b.cost && a.id < b.id);
  }
} constexpr by_cost;

}  // namespace

ChildList& ChildList::operator=(const ChildList& other) {
  if (this != &other) {
    clear();
    copy_from(other);
  }
  return *this;
}

ChildList& ChildList::operator=(ChildList&& other) noexcept {
  if (this != &other) {
    clear();
    take_from(other);
  }
  return *this;
}

int* ChildList::heap() const {
  int* data;
  std::memcpy(&data, slots_, sizeof data);
  return data;
}

void ChildList::set_heap(int* data, int capacity) {
  static_assert(sizeof(int*) <= 2 * sizeof(int), "a heap address fits in two slots");
  std::memcpy(slots_, &data, sizeof data);
  slots_[2] = capacity;
}

void ChildList::push_back(int id) {
  if (size_ < kInline) {
    slots_[size_++] = id;
    return;
  }
  if (size_ == kInline || size_ == capacity()) {  // to the heap, or a larger heap array
    const int capacity = 2 * size_;
    int* data = new int[capacity];
    std::copy(begin(), end(), data);
    if (on_heap()) delete[] heap();
    set_heap(data, capacity);
  }
  heap()[size_++] = id;
}

void ChildList::pop_back() {
  if (size_ == kInline + 1) {  // back in place
    int* data = heap();
    std::copy(data, data + kInline, slots_);
    delete[] data;
  }
  --size_;
}

void ChildList::clear() {
  if (on_heap()) delete[] heap();
  size_ = 0;
}

void ChildList::copy_from(const ChildList& other) {
  if (other.on_heap()) {
    int* data = new int[other.capacity()];
    std::copy(other.begin(), other.end(), data);
    set_heap(data, other.capacity());
  } else {
    std::copy(other.begin(), other.end(), slots_);
  }
  size_ = other.size_;
}

void ChildList::take_from(ChildList& other) noexcept {
  std::copy(other.slots_, other.slots_ + kInline, slots_);  // the inline ids, or the heap address
  size_ = other.size_;
  other.size_ = 0;
}

RrtTree::RrtTree(const PlannerConfig& config)
    : max_nodes_(config.max_nodes),
      step_(config.step_size),
      radius_(config.rewire_radius),
      max_neighbors_(config.max_neighbors),
      repair_budget_(config.repair_budget),
      steering_(config.turning_radius) {
  config.validate();
}

void RrtTree::reset(const Grid2D& grid, const Pose& root) {
  grid_ = grid;
  has_grid_ = true;
  nodes_.clear();
  free_.clear();
  size_ = 0;
  hash_.reset(grid.origin_x(), grid.origin_y(), grid.width() * grid.resolution(),
              grid.height() * grid.resolution(), radius_);
  root_queue_.clear();
  root_visit_.clear();
  root_ = allocate(root);
}

void RrtTree::clear() {
  nodes_.clear();
  free_.clear();
  root_queue_.clear();
  root_visit_.clear();
  hash_.clear();
  root_ = -1;
  size_ = 0;
  has_grid_ = false;
}

int RrtTree::allocate(const Pose& pose) {
  int id;
  if (!free_.empty()) {
    id = free_.back();
    free_.pop_back();
  } else {
    id = capacity();
    nodes_.emplace_back();
    root_visit_.push_back(0);
  }
  TreeNode& n = nodes_[id];
  const std::uint32_t generation = n.generation + 1;
  n.children.clear();
  n.pose = pose;
  n.parent = -1;
  n.cost = n.edge_cost = n.utility = 0.0;
  n.edge = EdgeShape{};
  n.alive = true;
  n.detached = false;
  n.generation = generation;
  hash_.insert(id, pose.x, pose.y);
  ++size_;
  return id;
}

void RrtTree::release(int id) {
  TreeNode& n = nodes_[id];
  n.alive = false;
  n.children.clear();
  n.parent = -1;
  hash_.remove(id);
  free_.push_back(id);
  --size_;
}

void RrtTree::link(int child, int parent, const EdgeShape& edge) {
  TreeNode& c = nodes_[child];
  c.parent = parent;
  c.edge = edge;
  c.edge_cost = edge.total();
  if (!steering_.is_dubins()) c.pose.yaw = edge.heading;  // straight edges: yaw is the arrival direction
  nodes_[parent].children.push_back(child);
  propagate_cost(child);
}

void RrtTree::unlink(int child) {
  TreeNode& c = nodes_[child];
  if (c.parent < 0) return;
  auto& siblings = nodes_[c.parent].children;
  auto it = std::find(siblings.begin(), siblings.end(), child);
  if (it != siblings.end()) {
    *it = siblings.back();
    siblings.pop_back();
  }
  c.parent = -1;
}

void RrtTree::propagate_cost(int id) {
  // Breadth first (each cost is parent + edge, so any order that visits a parent before its children gives
  // the same values), iterative so that a long chain cannot overflow the stack. A root move visits every
  // node: each is prefetched when queued, so its cache line is on its way while the queue ahead is worked.
  std::vector<int>& queue = stack_;
  queue.assign(1, id);
  for (std::size_t head = 0; head < queue.size(); ++head) {
    TreeNode& n = nodes_[queue[head]];
    n.cost = n.parent < 0 ? 0.0 : nodes_[n.parent].cost + n.edge_cost;
    for (int c : n.children) {
      __builtin_prefetch(&nodes_[c]);
      queue.push_back(c);
    }
  }
}

void RrtTree::set_detached(int id, bool detached) {
  std::vector<int>& stack = stack_;
  stack.assign(1, id);
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    nodes_[v].detached = detached;
    for (int c : nodes_[v].children) stack.push_back(c);
  }
}

void RrtTree::remove_subtree(int id) {
  unlink(id);
  std::vector<int> stack{id};
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    for (int c : nodes_[v].children) stack.push_back(c);
    release(v);
  }
}

void RrtTree::gather_near(const Pose& pose, std::vector<int>& out) {
  near_d2_.clear();
  hash_.for_each_within(pose.x, pose.y, radius_, [&](int id, double d2) { near_d2_.push_back({d2, id}); });
  if (static_cast<int>(near_d2_.size()) > max_neighbors_) {
    std::nth_element(near_d2_.begin(), near_d2_.begin() + max_neighbors_, near_d2_.end());
    near_d2_.resize(max_neighbors_);
  }
  out.clear();
  for (const auto& [d2, id] : near_d2_) out.push_back(id);
}

int RrtTree::extend(const Eigen::Vector2d& sample, const EdgeChecker& checker) {
  if (root_ < 0 || size_ >= max_nodes_) return -1;
  const int nearest = hash_.nearest(sample.x(), sample.y(), [](int) { return true; });
  if (nearest < 0) return -1;
  const EdgeShape step_edge = steering_.toward(nodes_[nearest].pose, sample, step_);
  if (step_edge.total() < 0.25 * grid_.resolution()) return -1;  // no progress: sample on a node
  const Pose pose = steering_.end_pose(nodes_[nearest].pose, step_edge);
  if (!checker.point_free(pose.x, pose.y)) return -1;

  // Choose the parent among the k nearest within the radius. Branch and bound: the Euclidean distance
  // is a lower bound of any edge length, so candidates are visited by cost(u) + |u - x| and the Dubins
  // connection and collision check run only while they can still beat the best valid parent.
  gather_near(pose, near_);
  candidates_.clear();
  for (int u : near_) {
    candidates_.push_back({nodes_[u].cost + distance(nodes_[u].pose, pose), u, EdgeShape{}});
  }
  std::sort(candidates_.begin(), candidates_.end(), by_cost);
  int parent = -1;
  EdgeShape parent_edge;
  double parent_cost = std::numeric_limits<double>::infinity();
  // The new node's heading is free: each candidate parent connects with the arrival heading of its own
  // bearing (a straight run-in), and the node takes the heading of the chosen edge.
  for (const Candidate& c : candidates_) {
    if (c.cost >= parent_cost) break;
    const EdgeShape e =
        steering_.toward(nodes_[c.id].pose, pose.xy(), std::numeric_limits<double>::infinity());
    const double cost = nodes_[c.id].cost + e.total();
    if (cost < parent_cost && checker.edge_free(steering_, nodes_[c.id].pose, e)) {
      parent = c.id;
      parent_edge = e;
      parent_cost = cost;
    }
  }
  if (parent < 0) return -1;
  const int id = allocate(steering_.end_pose(nodes_[parent].pose, parent_edge));
  link(id, parent, parent_edge);

  // Rewire: neighbours that get cheaper through the new node take it as their parent.
  for (int w : near_) {
    if (w != parent) try_rewire(id, w, checker);
  }
  return id;
}

bool RrtTree::try_rewire(int from, int to, const EdgeChecker& checker) {
  if (to == root_ || to == from) return false;
  // Lower bound first: most neighbours cannot improve, and then no Dubins word is computed.
  if (nodes_[from].cost + distance(nodes_[from].pose, nodes_[to].pose) + kCostEps >= nodes_[to].cost)
    return false;
  const EdgeShape e = steering_.connect(nodes_[from].pose, nodes_[to].pose);
  const double cost = nodes_[from].cost + e.total();
  // Strict improvement: an ancestor of `from` has a lower cost, so no cycle can form.
  if (cost + kCostEps >= nodes_[to].cost) return false;
  if (!checker.edge_free(steering_, nodes_[from].pose, e)) return false;
  unlink(to);
  link(to, from, e);
  return true;
}

void RrtTree::move_root(const Pose& robot, const EdgeChecker& checker) {
  const TreeNode& old = nodes_[root_];
  if (distance(old.pose, robot) < 1e-6 &&
      std::abs(std::remainder(old.pose.yaw - robot.yaw, 2 * M_PI)) < 1e-6) {
    return;
  }
  if (size_ >= max_nodes_) prune(max_nodes_ - 1, {});
  const int old_root = root_;
  const int new_root = allocate(robot);
  root_ = new_root;
  const EdgeShape back = steering_.connect(robot, nodes_[old_root].pose);
  if (checker.edge_free(steering_, robot, back)) {
    link(old_root, new_root, back);
  } else {
    set_detached(old_root, true);
    repair(std::deque<int>{old_root}, checker);
  }
  // RT-RRT*: the root queue restarts whenever the root changes.
  ++root_stamp_;
  root_queue_.clear();
  root_queue_.push_back(new_root);
  root_visit_[new_root] = root_stamp_;
}

void RrtTree::rewire_from_root(const EdgeChecker& checker, int budget) {
  if (root_queue_.empty() && root_ >= 0) {
    ++root_stamp_;  // a full pass finished: start the next one
    root_queue_.push_back(root_);
    root_visit_[root_] = root_stamp_;
  }
  int evaluations = 0;
  while (!root_queue_.empty() && evaluations < budget) {
    const int x = root_queue_.front();
    root_queue_.pop_front();
    if (!alive(x) || nodes_[x].detached) continue;
    gather_near(nodes_[x].pose, near_);
    for (int w : near_) {
      if (w == x) continue;
      ++evaluations;
      try_rewire(x, w, checker);
      if (root_visit_[w] != root_stamp_) {
        root_visit_[w] = root_stamp_;
        root_queue_.push_back(w);
      }
    }
  }
}

void RrtTree::repair(std::deque<int> cut, const EdgeChecker& checker) {
  int attempts = 0;
  while (!cut.empty()) {
    const int v = cut.front();
    cut.pop_front();
    if (!alive(v)) continue;
    if (attempts >= repair_budget_) {
      remove_subtree(v);
      continue;
    }
    ++attempts;
    int best = -1;
    EdgeShape best_edge;
    if (checker.point_free(nodes_[v].pose.x, nodes_[v].pose.y)) {
      candidates_.clear();
      hash_.for_each_within(nodes_[v].pose.x, nodes_[v].pose.y, radius_, [&](int u, double d2) {
        if (u != v && !nodes_[u].detached)
          candidates_.push_back({nodes_[u].cost + std::sqrt(d2), u, EdgeShape{}});
      });
      std::sort(candidates_.begin(), candidates_.end(), by_cost);
      double best_cost = std::numeric_limits<double>::infinity();
      for (const Candidate& c : candidates_) {
        if (c.cost >= best_cost) break;  // the same branch and bound as in extend()
        const EdgeShape e = steering_.connect(nodes_[c.id].pose, nodes_[v].pose);
        const double cost = nodes_[c.id].cost + e.total();
        if (cost < best_cost && checker.edge_free(steering_, nodes_[c.id].pose, e)) {
          best = c.id;
          best_edge = e;
          best_cost = cost;
        }
      }
    }
    if (best >= 0) {
      set_detached(v, false);
      link(v, best, best_edge);
      continue;
    }
    // v cannot be reached: drop it, its children become cut branches of their own.
    const std::vector<int> children(nodes_[v].children.begin(), nodes_[v].children.end());
    for (int c : children) {
      nodes_[c].parent = -1;
      cut.push_back(c);
    }
    nodes_[v].children.clear();
    release(v);
  }
}

int RrtTree::prune(int target, const std::vector<char>& keep) {
  int removed = 0;
  const Pose root_pose = nodes_[root_].pose;
  while (size_ > target) {
    struct Leaf {
      double score;
      int id;
    };
    std::vector<Leaf> leaves;
    double far = 1e-9;
    for (int id = 0; id < capacity(); ++id) {
      if (nodes_[id].alive) far = std::max(far, distance(nodes_[id].pose, root_pose));
    }
    for (int id = 0; id < capacity(); ++id) {
      const TreeNode& n = nodes_[id];
      if (!n.alive || id == root_ || !n.children.empty()) continue;
      if (id < static_cast<int>(keep.size()) && keep[id]) continue;
      // Far and low-utility leaves go first.
      leaves.push_back({n.utility + 0.5 * (1.0 - distance(n.pose, root_pose) / far), id});
    }
    if (leaves.empty()) break;
    const std::size_t count = std::min(leaves.size(), static_cast<std::size_t>(size_ - target));
    std::nth_element(leaves.begin(), leaves.begin() + (count - 1), leaves.end(),
                     [](const Leaf& a, const Leaf& b) {
                       return a.score < b.score || (a.score == b.score && a.id < b.id);
                     });
    for (std::size_t i = 0; i < count; ++i) {
      unlink(leaves[i].id);
      release(leaves[i].id);
      ++removed;
    }
  }
  return removed;
}

std::vector<int> RrtTree::path_to(int id) const {
  std::vector<int> path;
  for (int v = id; v >= 0; v = nodes_[v].parent) {
    path.push_back(v);
    if (static_cast<int>(path.size()) > size_) break;  // defensive: a cycle would be an invariant bug
  }
  std::reverse(path.begin(), path.end());
  return path;
}

std::vector<int> RrtTree::alive_ids() const {
  std::vector<int> ids;
  ids.reserve(size_);
  for (int id = 0; id < capacity(); ++id) {
    if (nodes_[id].alive) ids.push_back(id);
  }
  return ids;
}

std::string RrtTree::check_invariants(const EdgeChecker* checker) const {
  std::ostringstream err;
  if (size_ > max_nodes_) err << "size " << size_ << " exceeds max_nodes " << max_nodes_ << "; ";
  if (!alive(root_)) return "root is not alive";
  if (nodes_[root_].cost != 0.0 || nodes_[root_].parent != -1) err << "root has a parent or nonzero cost; ";
  int count = 0;
  for (int id = 0; id < capacity() && err.tellp() == 0; ++id) {
    const TreeNode& n = nodes_[id];
    if (!n.alive) continue;
    ++count;
    if (n.detached) err << "node " << id << " still detached; ";
    if (id == root_) continue;
    if (!alive(n.parent)) {
      err << "node " << id << " has no alive parent; ";
      continue;
    }
    const TreeNode& p = nodes_[n.parent];
    if (std::find(p.children.begin(), p.children.end(), id) == p.children.end()) {
      err << "node " << id << " missing from its parent's children; ";
    }
    if (std::abs(n.cost - (p.cost + n.edge_cost)) > 1e-6 * (1.0 + n.cost)) {
      err << "node " << id << " cost " << n.cost << " != parent cost " << p.cost << " + edge " << n.edge_cost
          << "; ";
    }
    if (std::abs(n.edge_cost - n.edge.total()) > 1e-9) err << "node " << id << " edge cost != edge length; ";
    const Pose end = steering_.end_pose(p.pose, n.edge);
    if (std::hypot(end.x - n.pose.x, end.y - n.pose.y) > 1e-6) {
      err << "node " << id << " edge ends " << std::hypot(end.x - n.pose.x, end.y - n.pose.y) << " m off; ";
    }
    if (checker && !checker->edge_free(steering_, p.pose, n.edge))
      err << "edge into node " << id << " is blocked; ";
    int hops = 0;
    int v = id;
    while (v != root_ && v >= 0 && hops <= size_) {
      v = nodes_[v].parent;
      ++hops;
    }
    if (v != root_) err << "node " << id << " does not reach the root; ";
  }
  if (err.tellp() == 0 && count != size_) err << "alive count " << count << " != size " << size_ << "; ";
  return err.str();
}

}  // namespace igv::planning
