#include "igv/scene_graph/instance_merger.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace igv::scene_graph {

double observation_confidence(double mean_score, int n_obs, double n0) {
  if (!(mean_score >= 0.0 && mean_score <= 1.0)) {
    throw std::invalid_argument("mean_score must lie in [0, 1], got " + std::to_string(mean_score));
  }
  if (n_obs < 0) throw std::invalid_argument("n_obs must be >= 0, got " + std::to_string(n_obs));
  if (!(n0 > 0.0) || !std::isfinite(n0)) {
    throw std::invalid_argument("n0 must be a finite value > 0, got " + std::to_string(n0));
  }
  if (n_obs == 0) return 0.0;
  const double c = mean_score * (1.0 - std::exp(-static_cast<double>(n_obs) / n0));
  return std::clamp(c, 0.0, 1.0);
}

double box_overlap_fraction(const Eigen::Vector3d& a_min, const Eigen::Vector3d& a_max,
                            const Eigen::Vector3d& b_min, const Eigen::Vector3d& b_max, double padding) {
  const Eigen::Vector3d pad = Eigen::Vector3d::Constant(padding);
  const Eigen::Vector3d a0 = a_min - pad, a1 = a_max + pad, b0 = b_min - pad, b1 = b_max + pad;
  const Eigen::Vector3d side = (a1.cwiseMin(b1) - a0.cwiseMax(b0)).cwiseMax(0.0);
  const double inter = side.prod();
  const double smaller = std::min((a1 - a0).prod(), (b1 - b0).prod());
  return smaller > 0.0 ? inter / smaller : 0.0;
}

void validate(const MergeParams& p) {
  if (!(p.centroid_distance >= 0.0) || !std::isfinite(p.centroid_distance)) {
    throw std::invalid_argument("centroid_distance must be a finite value >= 0, got " +
                                std::to_string(p.centroid_distance));
  }
  if (!(p.min_box_overlap > 0.0 && p.min_box_overlap <= 1.0)) {
    throw std::invalid_argument("min_box_overlap must lie in (0, 1], got " +
                                std::to_string(p.min_box_overlap));
  }
  if (!(p.box_padding >= 0.0) || !std::isfinite(p.box_padding)) {
    throw std::invalid_argument("box_padding must be a finite value >= 0, got " +
                                std::to_string(p.box_padding));
  }
  if (!(p.n0 > 0.0) || !std::isfinite(p.n0)) {
    throw std::invalid_argument("n0 must be a finite value > 0, got " + std::to_string(p.n0));
  }
}

InstanceMerger::InstanceMerger(const MergeParams& merge, const ClusterParams& cluster)
    : merge_(merge), cluster_(cluster) {
  validate(merge_);
  validate(cluster_);
}

int InstanceMerger::find_match(const Instance& inst) const {
  const Eigen::Vector3d c = inst.centroid.cast<double>();
  const Eigen::Vector3d lo = inst.box_min.cast<double>(), hi = inst.box_max.cast<double>();
  int best = -1;
  double best_overlap = -1.0, best_distance = 0.0;
  for (const auto& a : anchors_) {
    if (a.category != inst.category) continue;
    const double overlap = box_overlap_fraction(a.box_min, a.box_max, lo, hi, merge_.box_padding);
    const double distance = (a.centroid - c).norm();
    if (overlap < merge_.min_box_overlap && distance >= merge_.centroid_distance) continue;
    if (overlap > best_overlap || (overlap == best_overlap && distance < best_distance)) {
      best = a.id;
      best_overlap = overlap;
      best_distance = distance;
    }
  }
  return best;
}

void InstanceMerger::absorb(Anchor& a, const Instance& inst) {
  const double w_old = static_cast<double>(a.num_points), w_new = inst.num_points;
  a.centroid = (a.centroid * w_old + inst.centroid.cast<double>() * w_new) / (w_old + w_new);
  a.box_min = a.box_min.cwiseMin(inst.box_min.cast<double>());
  a.box_max = a.box_max.cwiseMax(inst.box_max.cast<double>());
  a.num_points += inst.num_points;
  a.num_instances += 1;
  a.score_sum += inst.mean_score;
  a.max_score = std::max(a.max_score, static_cast<double>(inst.mean_score));
  if (a.last_frame != frames_) {  // two fragments in one frame are one sighting
    a.n_obs += 1;
    a.last_frame = frames_;
  }
}

std::vector<int> InstanceMerger::add_instances(const std::vector<Instance>& instances) {
  std::vector<int> ids;
  ids.reserve(instances.size());
  for (const auto& inst : instances) {
    if (inst.num_points <= 0) {
      throw std::invalid_argument("instance num_points must be > 0, got " + std::to_string(inst.num_points));
    }
    int id = find_match(inst);
    if (id < 0) {
      Anchor a;
      a.id = static_cast<int>(anchors_.size());
      a.category = inst.category;
      a.centroid = inst.centroid.cast<double>();
      a.box_min = inst.box_min.cast<double>();
      a.box_max = inst.box_max.cast<double>();
      anchors_.push_back(a);  // zero weight: absorb() below adds the first observation
      id = a.id;
    }
    absorb(anchors_[static_cast<std::size_t>(id)], inst);
    ids.push_back(id);
  }
  ++frames_;
  return ids;
}

std::vector<int> InstanceMerger::add_frame(const Eigen::Ref<const PointsF>& points,
                                           const Eigen::Ref<const LabelsI>& labels,
                                           const Eigen::Ref<const ScoresF>& scores) {
  return add_instances(cluster_frame(points, labels, scores, cluster_));
}

}  // namespace igv::scene_graph
