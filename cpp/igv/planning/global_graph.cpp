#include "igv/planning/global_graph.hpp"

#include <algorithm>
#include <functional>
#include <limits>
#include <queue>

namespace igv::planning {

void GlobalGraph::reset(const Grid2D& grid, double spacing) {
  spacing_ = spacing;
  hash_.reset(grid.origin_x(), grid.origin_y(), grid.width() * grid.resolution(),
              grid.height() * grid.resolution(), spacing);
  position_.clear();
  adjacency_.clear();
}

int GlobalGraph::add_or_merge(const Eigen::Vector2d& p, const EdgeChecker& checker) {
  int best = -1;
  double best_d2 = 0;
  hash_.for_each_within(p.x(), p.y(), spacing_, [&](int v, double d2) {
    if ((best < 0 || d2 < best_d2) && checker.segment_free(p, position_[v])) {
      best = v;
      best_d2 = d2;
    }
  });
  if (best >= 0) return best;
  const int v = vertex_count();
  position_.push_back(p);
  adjacency_.emplace_back();
  hash_.insert(v, p.x(), p.y());
  return v;
}

bool GlobalGraph::has_edge(int a, int b) const {
  return std::any_of(adjacency_[a].begin(), adjacency_[a].end(), [b](const Edge& e) { return e.to == b; });
}

bool GlobalGraph::connect(int a, int b, const EdgeChecker& checker) {
  if (a == b) return false;
  if (has_edge(a, b)) return true;
  if (!checker.segment_free(position_[a], position_[b])) return false;
  const double cost = (position_[a] - position_[b]).norm();
  adjacency_[a].push_back({b, cost});
  adjacency_[b].push_back({a, cost});
  return true;
}

void GlobalGraph::remove_edge(int a, int b) {
  auto drop = [](std::vector<Edge>& list, int to) {
    list.erase(std::remove_if(list.begin(), list.end(), [to](const Edge& e) { return e.to == to; }),
               list.end());
  };
  drop(adjacency_[a], b);
  drop(adjacency_[b], a);
}

int GlobalGraph::edge_count() const {
  std::size_t n = 0;
  for (const auto& list : adjacency_) n += list.size();
  return static_cast<int>(n / 2);
}

void GlobalGraph::shortest_paths(int source, std::vector<double>& dist, std::vector<int>& previous) const {
  dist.assign(position_.size(), std::numeric_limits<double>::infinity());
  previous.assign(position_.size(), -1);
  if (source < 0 || source >= vertex_count()) return;
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  dist[source] = 0;
  open.push({0.0, source});
  while (!open.empty()) {
    const auto [d, v] = open.top();
    open.pop();
    if (d > dist[v]) continue;
    for (const Edge& e : adjacency_[v]) {
      if (d + e.cost < dist[e.to]) {
        dist[e.to] = d + e.cost;
        previous[e.to] = v;
        open.push({dist[e.to], e.to});
      }
    }
  }
}

std::vector<int> GlobalGraph::unwind(const std::vector<int>& previous, int source, int target) {
  std::vector<int> path;
  for (int v = target; v >= 0; v = previous[v]) {
    path.push_back(v);
    if (v == source) break;
  }
  if (path.empty() || path.back() != source) return {};
  std::reverse(path.begin(), path.end());
  return path;
}

}  // namespace igv::planning
