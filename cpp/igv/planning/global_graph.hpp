#pragma once
// The global graph of historical vertices (paper Sec. II-C): tree nodes and robot positions seen so
// far, merged to one vertex per graph_spacing, with the edges between them. It outlives tree pruning
// and gives region-level guidance (Dijkstra) when the local tree has too few valid sub-goals.
// Edges are straight segments checked when they are added; a path is re-checked against the current
// map before use and edges found blocked are removed.
#include <Eigen/Core>
#include <vector>

#include "igv/planning/edge_checker.hpp"
#include "igv/planning/spatial_hash.hpp"

namespace igv::planning {

class GlobalGraph {
 public:
  struct Edge {
    int to;
    double cost;
  };

  void reset(const Grid2D& grid, double spacing);
  // The visible vertex within `spacing` of p, or a new vertex at p.
  int add_or_merge(const Eigen::Vector2d& p, const EdgeChecker& checker);
  // Adds a straight edge a-b when it is collision-free now; returns whether the edge exists afterwards.
  bool connect(int a, int b, const EdgeChecker& checker);
  void remove_edge(int a, int b);
  bool has_edge(int a, int b) const;

  int vertex_count() const { return static_cast<int>(position_.size()); }
  int edge_count() const;
  const Eigen::Vector2d& position(int v) const { return position_[v]; }
  const std::vector<Edge>& edges(int v) const { return adjacency_[v]; }

  // Dijkstra from `source`: dist (inf when unreachable) and the predecessor of each vertex.
  void shortest_paths(int source, std::vector<double>& dist, std::vector<int>& previous) const;
  // Vertices source ... target following `previous`; empty when target is unreachable.
  static std::vector<int> unwind(const std::vector<int>& previous, int source, int target);

 private:
  double spacing_ = 0.4;
  SpatialHash hash_;
  std::vector<Eigen::Vector2d> position_;
  std::vector<std::vector<Edge>> adjacency_;
};

}  // namespace igv::planning
