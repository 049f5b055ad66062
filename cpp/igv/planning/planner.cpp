#include "igv/planning/planner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "igv/mapping/info_gain_map.hpp"
#include "igv/planning/utility.hpp"

namespace igv::planning {
namespace {

constexpr int kDirtyBlock = 8;  // cells per side of the blocks used to find edges near newly blocked cells

template <typename T>
void require_view(const GridView<T>& view, const Grid2D& g, const char* name, bool required) {
  if (view.empty()) {
    if (required) throw std::invalid_argument(std::string(name) + " is required, got an empty layer");
    return;
  }
  if (view.height != g.height() || view.width != g.width()) {
    throw std::invalid_argument(std::string(name) + " must have the grid shape (" +
                                std::to_string(g.height()) + ", " + std::to_string(g.width()) + "), got (" +
                                std::to_string(view.height) + ", " + std::to_string(view.width) + ")");
  }
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

const char* to_string(PlanMode mode) {
  switch (mode) {
    case PlanMode::kIdle:
      return "idle";
    case PlanMode::kLocal:
      return "local";
    case PlanMode::kGlobalFallback:
      return "global_fallback";
    case PlanMode::kEscape:
      return "escape";
  }
  return "unknown";
}

IgvPlanner::IgvPlanner(const PlannerConfig& config)
    : config_(config),
      tree_(config),
      sampler_(config),
      stuck_(config.stuck_window, config.stuck_displacement) {
  config_.validate();
}

void IgvPlanner::reset() {
  tree_.clear();
  graph_ = GlobalGraph{};
  sampler_ = MixtureSampler(config_);
  stuck_.clear();
  previous_navigable_.clear();
  subgoal_ = {};
  robot_vertex_ = fallback_gateway_ = -1;
  spent_gateways_.clear();
  escape_left_ = 0;
  escape_sector_ = -1;
  escape_age_ = 0;
  failed_sectors_ = 0;
  cycles_ = 0;
  gains_.clear();
}

void IgvPlanner::set_incremental_gains(bool on) {
  incremental_gains_ = on;
  gains_.clear();
}

void IgvPlanner::check_inputs(const PlannerInputs& in) const {
  if (in.grid == nullptr) throw std::invalid_argument("PlannerInputs.grid is required, got null");
  const Grid2D& g = *in.grid;
  require_view(in.navigable, g, "navigable", true);
  require_view(in.explored, g, "explored", false);
  require_view(in.occupancy, g, "occupancy", false);
  require_view(in.vlm_value, g, "vlm_value", false);
  if (in.igm != nullptr && !(in.igm->grid() == g)) {
    throw std::invalid_argument("igm grid differs from the planner inputs' grid");
  }
  const Pose& r = in.robot;
  if (!std::isfinite(r.x) || !std::isfinite(r.y) || !std::isfinite(r.yaw)) {
    throw std::invalid_argument("robot pose must be finite, got (" + std::to_string(r.x) + ", " +
                                std::to_string(r.y) + ", " + std::to_string(r.yaw) + ")");
  }
  if (!g.contains_world(r.x, r.y)) {
    throw std::invalid_argument("robot position (" + std::to_string(r.x) + ", " + std::to_string(r.y) +
                                ") is outside the grid");
  }
  for (std::size_t i = 0; i < in.frontiers.size(); ++i) {
    if (!g.contains(in.frontiers[i].row, in.frontiers[i].col)) {
      throw std::invalid_argument("frontiers[" + std::to_string(i) + "] = (" +
                                  std::to_string(in.frontiers[i].row) + ", " +
                                  std::to_string(in.frontiers[i].col) + ") is outside the grid");
    }
  }
}

PlanResult IgvPlanner::plan(const PlannerInputs& in) {
  const auto t0 = std::chrono::steady_clock::now();
  check_inputs(in);
  ++cycles_;
  const Grid2D& g = *in.grid;
  const Pose robot{in.robot.x, in.robot.y, std::remainder(in.robot.yaw, 2 * M_PI)};
  PlannerInputs inputs = in;  // shallow: views and pointers only (the frontier list is small)
  inputs.robot = robot;
  const EdgeChecker checker(g, in.navigable);
  if (!tree_.covers(g)) {
    tree_.reset(g, robot);
    gains_.clear();  // node ids restart with the tree
    graph_.reset(g, config_.graph_spacing);
    previous_navigable_.clear();
    robot_vertex_ = fallback_gateway_ = -1;
    spent_gateways_.clear();
    subgoal_ = {};
  }

  PlanResult out;
  const bool stuck = stuck_.update(robot.xy());
  if (!checker.point_free(robot.x, robot.y)) {
    // No edge can leave a blocked cell: escape (eq. 13) and keep the tree for when the robot is out.
    escape_sector_ = -1;
    escape(inputs, out);
  } else {
    maintain_tree(inputs, checker, out);
    forget_failed_sectors(robot.xy());
    if (stuck && escape_left_ == 0) start_escape(robot);
    if (escape_left_ > 0) {
      escape_step(inputs, out);
    } else {
      const bool local = choose_local(inputs, out);
      const bool need_global = out.valid_subgoals < config_.min_valid_subgoals;
      if (!(need_global && choose_global(inputs, checker, out))) {
        fallback_gateway_ = -1;
        if (local) {
          out.mode = PlanMode::kLocal;
        } else {
          // Not one tree node beyond reach and no region to go to: the map has closed around the robot
          // (its footprint is all the navigable space the tree can use). Turning in place cannot change
          // that, so the eq. (13) escape starts now instead of after the stuck window.
          start_escape(robot);
          escape_step(inputs, out);
        }
      }
    }
  }
  finish_path(out);
  out.tree_size = tree_.size();
  out.graph_vertices = graph_.vertex_count();
  out.cycle_ms = 1e3 * seconds_since(t0);
  out.select_ms = std::max(0.0, out.cycle_ms - out.upkeep_ms - out.expand_ms - out.graph_ms);
  return out;
}

void IgvPlanner::maintain_tree(const PlannerInputs& in, const EdgeChecker& checker, PlanResult& out) {
  auto t = std::chrono::steady_clock::now();
  auto lap = [&t]() {
    const double ms = 1e3 * seconds_since(t);
    t = std::chrono::steady_clock::now();
    return ms;
  };
  revalidate_changed(in, checker);
  tree_.move_root(in.robot, checker);
  tree_.rewire_from_root(checker, config_.root_rewire_budget);
  // Node budget: free a batch of far, low-utility leaves when full, keeping the sub-goal branch.
  if (tree_.size() >= config_.max_nodes - 1) {
    const int target = std::max(1, static_cast<int>((1.0 - config_.prune_fraction) * config_.max_nodes));
    tree_.prune(target, protected_nodes());
  }
  out.upkeep_ms = lap();
  sampler_.prepare(in);
  std::vector<int> new_nodes;
  for (int k = 0; k < config_.samples_per_cycle && tree_.size() < config_.max_nodes; ++k) {
    const int id = tree_.extend(sampler_.sample(), checker);
    if (id >= 0) new_nodes.push_back(id);
  }
  out.expand_ms = lap();
  update_graph(in, new_nodes, checker);
  out.graph_ms = lap();
}

int IgvPlanner::revalidate_changed(const PlannerInputs& in, const EdgeChecker& checker) {
  const Grid2D& g = *in.grid;
  const std::size_t n = g.size();
  if (previous_navigable_.size() != n) {
    previous_navigable_.assign(in.navigable.data, in.navigable.data + n);
    return 0;
  }
  if (std::equal(previous_navigable_.begin(), previous_navigable_.end(), in.navigable.data)) return 0;
  // Only cells that went navigable -> blocked can invalidate an edge.
  const int bw = (g.width() + kDirtyBlock - 1) / kDirtyBlock,
            bh = (g.height() + kDirtyBlock - 1) / kDirtyBlock;
  std::vector<int> sat(static_cast<std::size_t>(bw + 1) * (bh + 1), 0);  // summed-area table of dirty blocks
  bool any = false;
  for (int r = 0; r < g.height(); ++r) {
    for (int c = 0; c < g.width(); ++c) {
      const std::size_t i = g.index(r, c);
      if (previous_navigable_[i] && !in.navigable.at(i)) {
        sat[static_cast<std::size_t>(r / kDirtyBlock + 1) * (bw + 1) + c / kDirtyBlock + 1] = 1;
        any = true;
      }
    }
  }
  std::copy(in.navigable.data, in.navigable.data + n, previous_navigable_.begin());
  if (!any) return 0;
  for (int r = 1; r <= bh; ++r) {
    for (int c = 1; c <= bw; ++c) {
      sat[r * (bw + 1) + c] +=
          sat[(r - 1) * (bw + 1) + c] + sat[r * (bw + 1) + c - 1] - sat[(r - 1) * (bw + 1) + c - 1];
    }
  }
  const double block_m = kDirtyBlock * g.resolution();
  auto to_block = [&](double v, double origin, int count) {
    return std::clamp(static_cast<int>(std::floor((v - origin) / block_m)), 0, count - 1);
  };
  auto dirty = [&](double x0, double y0, double x1, double y1) {
    const int c0 = to_block(x0, g.origin_x(), bw), c1 = to_block(x1, g.origin_x(), bw);
    const int r0 = to_block(y0, g.origin_y(), bh), r1 = to_block(y1, g.origin_y(), bh);
    const auto at = [&](int r, int c) { return sat[static_cast<std::size_t>(r) * (bw + 1) + c]; };
    return at(r1 + 1, c1 + 1) - at(r0, c1 + 1) - at(r1 + 1, c0) + at(r0, c0) > 0;
  };
  return tree_.revalidate(checker, dirty);
}

void IgvPlanner::update_graph(const PlannerInputs& in, const std::vector<int>& new_nodes,
                              const EdgeChecker& checker) {
  const int robot_vertex = graph_.add_or_merge(in.robot.xy(), checker);
  if (robot_vertex_ >= 0) graph_.connect(robot_vertex_, robot_vertex, checker);
  robot_vertex_ = robot_vertex;
  for (int id : new_nodes) {
    if (!tree_.alive(id)) continue;
    const TreeNode& n = tree_.node(id);
    const int a = graph_.add_or_merge(n.pose.xy(), checker);
    const int b = graph_.add_or_merge(tree_.node(n.parent).pose.xy(), checker);
    graph_.connect(a, b, checker);
  }
  spent_gateways_.resize(graph_.vertex_count(), 0);
}

std::vector<char> IgvPlanner::protected_nodes() const {
  std::vector<char> keep(tree_.capacity(), 0);
  if (tree_.alive(subgoal_.id) && tree_.node(subgoal_.id).generation == subgoal_.generation) {
    for (int v : tree_.path_to(subgoal_.id)) keep[v] = 1;
  }
  return keep;
}

bool IgvPlanner::choose_local(const PlannerInputs& in, PlanResult& out) {
  candidate_ids_.clear();
  candidate_keys_.clear();
  candidate_points_.clear();
  const Eigen::Vector2d robot = in.robot.xy();
  for (int id = 0; id < tree_.capacity(); ++id) {
    if (!tree_.alive(id)) continue;
    tree_.set_utility(id, 0.0);
    if (id == tree_.root()) continue;
    const TreeNode& n = tree_.node(id);
    const Eigen::Vector2d p = n.pose.xy();
    if ((p - robot).norm() < config_.min_subgoal_distance) continue;  // already there
    // Local sub-goals live in the current region (the sampling window); beyond it the global graph guides.
    if (config_.local_radius > 0 && (p - robot).cwiseAbs().maxCoeff() > config_.local_radius) continue;
    candidate_ids_.push_back(id);
    candidate_keys_.push_back({id, n.generation});
    candidate_points_.push_back(p);
  }
  // eq. (10) on every candidate; E and S (eqs. 11-12) are re-queried only where the map changed them.
  if (incremental_gains_) {
    gains_.update(config_, in);
    out.gain_queries = static_cast<int>(
        score_candidates(config_, in, candidate_points_, candidate_keys_, gains_, candidate_terms_));
  } else {
    out.gain_queries = static_cast<int>(score_candidates(config_, in, candidate_points_, candidate_terms_));
  }
  if (config_.lambda_c > 0.0) {
    candidate_costs_.clear();
    for (int id : candidate_ids_) candidate_costs_.push_back(tree_.node(id).cost);
    discount_travel_cost(config_, candidate_costs_, candidate_terms_);
  }
  int best = -1, kept = -1;
  out.valid_subgoals = 0;
  for (std::size_t i = 0; i < candidate_ids_.size(); ++i) {
    tree_.set_utility(candidate_ids_[i], candidate_terms_[i].utility);
    if (is_valid_subgoal(config_, candidate_terms_[i])) ++out.valid_subgoals;
    if (best < 0 || candidate_terms_[i].utility > candidate_terms_[best].utility) best = static_cast<int>(i);
    if (candidate_ids_[i] == subgoal_.id && tree_.node(subgoal_.id).generation == subgoal_.generation) {
      kept = static_cast<int>(i);
    }
  }
  if (best < 0) {
    subgoal_ = {};
    return false;
  }
  // Hysteresis: the previous sub-goal stays unless a node beats it by the margin.
  if (kept >= 0 &&
      candidate_terms_[best].utility <= candidate_terms_[kept].utility + config_.hysteresis_margin) {
    best = kept;
  }
  const int id = candidate_ids_[best];
  subgoal_ = {id, tree_.node(id).generation};
  out.terms = candidate_terms_[best];
  out.sub_goal = tree_.node(id).pose;
  tree_path(id, out);
  return true;
}

IgvPlanner::RegionChoice IgvPlanner::best_region(const PlannerInputs& in,
                                                 const std::vector<double>& dist) const {
  const Grid2D& g = *in.grid;
  const int side = std::max(1, static_cast<int>(std::lround(config_.region_size / g.resolution())));
  const int rw = (g.width() + side - 1) / side, rh = (g.height() + side - 1) / side;
  struct Sums {
    double mass = 0, value = 0;
    Eigen::Vector2d mass_xy{0, 0}, value_xy{0, 0};
  };
  std::vector<Sums> regions(static_cast<std::size_t>(rw) * rh);
  const bool has_mass = in.igm != nullptr && in.igm->has_anchors();
  const double* mass = has_mass ? in.igm->mass_data() : nullptr;
  for (int r = 0; r < g.height(); ++r) {
    for (int c = 0; c < g.width(); ++c) {
      if (!in.explored.empty() && in.explored.at(r, c)) continue;
      const std::size_t i = g.index(r, c);
      const double m = mass ? mass[i] : 0.0;
      const double v = in.vlm_value.empty() ? 0.0 : std::max(0.0f, in.vlm_value.at(i));
      if (m <= 0 && v <= 0) continue;
      const Eigen::Vector2d p = g.cell_center(r, c);
      Sums& s = regions[static_cast<std::size_t>(r / side) * rw + c / side];
      s.mass += m;
      s.value += v;
      s.mass_xy += m * p;
      s.value_xy += v * p;
    }
  }
  double max_mass = 0, max_value = 0;
  for (const Sums& s : regions) {
    max_mass = std::max(max_mass, s.mass);
    max_value = std::max(max_value, s.value);
  }
  // Region evidence weighs the unexplored IGM mass and VLM value like eq. (10) weighs E and S.
  double a = config_.use_entropy ? config_.lambda_e : 0.0, b = config_.use_semantic ? config_.lambda_s : 0.0;
  if (a + b <= 0) a = b = 1.0;
  a = max_mass > 0 ? a / max_mass : 0.0;
  b = max_value > 0 ? b / max_value : 0.0;

  const Cell robot_cell = g.world_to_cell(in.robot.x, in.robot.y);
  const int robot_region = (robot_cell.row / side) * rw + robot_cell.col / side;
  auto usable = [&](int v) {
    return std::isfinite(dist[v]) && v != robot_vertex_ && !spent_gateways_[v] &&
           (graph_.position(v) - in.robot.xy()).norm() >= config_.min_subgoal_distance;
  };
  RegionChoice best;
  double best_score = 0;
  for (int k = 0; k < static_cast<int>(regions.size()); ++k) {
    const Sums& s = regions[k];
    const double value = a * s.mass + b * s.value;
    if (k == robot_region || value <= 0) continue;
    const Eigen::Vector2d centroid = (a * s.mass_xy + b * s.value_xy) / value;
    // Gateway: the reachable vertex closest to the region's evidence; among those within one graph
    // spacing of the closest, the cheapest to reach. (Dijkstra cost plus the straight gap would favour
    // near vertices whose gap runs through walls.)
    double closest = std::numeric_limits<double>::infinity();
    for (int v = 0; v < graph_.vertex_count(); ++v) {
      if (usable(v)) closest = std::min(closest, (graph_.position(v) - centroid).norm());
    }
    int gateway = -1;
    double cost = std::numeric_limits<double>::infinity();
    for (int v = 0; v < graph_.vertex_count(); ++v) {
      if (!usable(v)) continue;
      const double gap = (graph_.position(v) - centroid).norm();
      if (gap <= closest + config_.graph_spacing && dist[v] + gap < cost) {
        cost = dist[v] + gap;
        gateway = v;
      }
    }
    if (gateway < 0) continue;
    const double score = value / (1.0 + cost);  // evidence over path cost (+1 m keeps it finite)
    if (score > best_score) {
      best_score = score;
      best = {true, gateway, centroid};
    }
  }
  return best;
}

bool IgvPlanner::choose_global(const PlannerInputs& in, const EdgeChecker& checker, PlanResult& out) {
  if (robot_vertex_ < 0) return false;
  const double reach = std::max(config_.graph_spacing, config_.min_subgoal_distance);
  if (fallback_gateway_ >= 0 && (graph_.position(fallback_gateway_) - in.robot.xy()).norm() < reach) {
    spent_gateways_[fallback_gateway_] = 1;  // reached, and still no local sub-goals there
    fallback_gateway_ = -1;
  }
  std::vector<double> dist;
  std::vector<int> previous;
  for (int attempt = 0; attempt < 4; ++attempt) {
    graph_.shortest_paths(robot_vertex_, dist, previous);
    if (fallback_gateway_ < 0 || !std::isfinite(dist[fallback_gateway_])) {
      const RegionChoice choice = best_region(in, dist);
      if (!choice.found) return false;
      fallback_gateway_ = choice.gateway;
    }
    const std::vector<int> vertices = GlobalGraph::unwind(previous, robot_vertex_, fallback_gateway_);
    // Lazy validation: edges the map has blocked since they were added are dropped, then re-plan.
    bool blocked = false;
    for (std::size_t i = 1; i < vertices.size(); ++i) {
      if (!checker.segment_free(graph_.position(vertices[i - 1]), graph_.position(vertices[i]))) {
        graph_.remove_edge(vertices[i - 1], vertices[i]);
        blocked = true;
      }
    }
    if (blocked || vertices.empty()) continue;
    out.mode = PlanMode::kGlobalFallback;
    out.path.clear();
    out.path.push_back(in.robot.xy());
    for (int v : vertices) {
      const Eigen::Vector2d p = graph_.position(v);
      const Eigen::Vector2d from = out.path.back();
      const int n = static_cast<int>(std::ceil((p - from).norm() / config_.waypoint_spacing));
      for (int k = 1; k <= n; ++k) out.path.push_back(from + (p - from) * (static_cast<double>(k) / n));
    }
    const Eigen::Vector2d goal = graph_.position(fallback_gateway_);
    out.sub_goal = {goal.x(), goal.y(), std::atan2(goal.y() - in.robot.y, goal.x() - in.robot.x)};
    return true;
  }
  return false;
}

void IgvPlanner::start_escape(const Pose& robot) {
  escape_left_ = config_.escape_cycles;
  escape_sector_ = -1;
  escape_age_ = 0;
  escape_start_ = robot.xy();
  stuck_.clear();
}

void IgvPlanner::escape_step(const PlannerInputs& in, PlanResult& out) {
  escape(in, out);
  ++escape_age_;
  // escape_cycles counts the calls that drive along rho*: calls spent turning toward it (the robot turns
  // in place before it drives) do not, up to a half turn's worth of them (6 calls of 30°).
  const double off = std::abs(std::remainder(in.robot.yaw - out.escape_sector * M_PI / 4, 2 * M_PI));
  constexpr int kTurnAllowance = 6;
  if (off <= M_PI / 4 || escape_age_ > kTurnAllowance) --escape_left_;
  if (escape_left_ > 0) return;
  // The escape is over: one that left the robot where it started marks its sector as failed here, so that
  // the next escape takes the next least occupied one (R of eq. 13 without the tried directions).
  if ((in.robot.xy() - escape_start_).norm() < config_.stuck_displacement) {
    if (failed_sectors_ == 0) trapped_at_ = escape_start_;
    failed_sectors_ |= 1u << out.escape_sector;
    if ((failed_sectors_ & 0xFFu) == 0xFFu) failed_sectors_ = 0;  // all tried: start over
  }
  escape_sector_ = -1;
  stuck_.clear();  // the stuck window measures the planning that resumes, not the escape
}

void IgvPlanner::forget_failed_sectors(const Eigen::Vector2d& robot) {
  // Tried sectors belong to the spot they were tried from.
  if (failed_sectors_ != 0 && (robot - trapped_at_).norm() > config_.escape_distance) failed_sectors_ = 0;
}

void IgvPlanner::escape(const PlannerInputs& in, PlanResult& out) {
  out.mode = PlanMode::kEscape;
  out.sector_counts = sector_occupancy(in, in.robot.xy(), config_.escape_radius);
  if (escape_sector_ < 0) {
    // R: the sectors not yet tried from here, and among them those along which a motion of at least the
    // stuck threshold is possible (when there are any).
    unsigned open = ~failed_sectors_ & 0xFFu, movable = 0;
    for (int i = 0; i < 8; ++i) {
      if (!(open & (1u << i))) continue;
      const auto p = escape_path(in, in.robot.xy(), i, config_.escape_distance, config_.waypoint_spacing);
      if ((p.back() - p.front()).norm() >= config_.stuck_displacement) movable |= 1u << i;
    }
    out.escape_sector = least_occupied_sector(out.sector_counts, in.robot.yaw, movable != 0 ? movable : open);
  } else {
    out.escape_sector = escape_sector_;
  }
  escape_sector_ = escape_left_ > 0 ? out.escape_sector : -1;  // keep the direction for the whole escape
  out.path =
      escape_path(in, in.robot.xy(), out.escape_sector, config_.escape_distance, config_.waypoint_spacing);
  const Eigen::Vector2d end = out.path.back();
  out.sub_goal = {end.x(), end.y(), out.escape_sector * M_PI / 4};
}

void IgvPlanner::tree_path(int id, PlanResult& out) const {
  out.path.clear();
  const std::vector<int> ids = tree_.path_to(id);
  out.path.push_back(tree_.node(ids.front()).pose.xy());
  for (std::size_t i = 1; i < ids.size(); ++i) {
    const TreeNode& n = tree_.node(ids[i]);
    bool first = true;
    tree_.steering().sample(tree_.node(n.parent).pose, n.edge, config_.waypoint_spacing, [&](const Pose& p) {
      if (!first) out.path.push_back(p.xy());
      first = false;
    });
  }
}

void IgvPlanner::finish_path(PlanResult& out) const {
  out.prefix.clear();
  if (out.path.empty()) return;
  out.prefix.push_back(out.path.front());
  double travelled = 0;
  for (std::size_t i = 1; i < out.path.size(); ++i) {
    const double d = (out.path[i] - out.path[i - 1]).norm();
    if (travelled + d >= config_.prefix_length) {
      const double t = d > 0 ? (config_.prefix_length - travelled) / d : 0.0;
      out.prefix.push_back(out.path[i - 1] + t * (out.path[i] - out.path[i - 1]));
      return;
    }
    travelled += d;
    out.prefix.push_back(out.path[i]);
  }
}

}  // namespace igv::planning
