#pragma once
// Accumulates per-frame instances into scene-graph anchors l_k (paper Sec. II-A): each anchor
// stores its category, observation confidence C_conf^(k) (used in eq. 2) and geometric centre
// (projected to mu_k for eq. 3 downstream).
//
// Association: an instance joins an existing anchor of the same category when their boxes
// overlap enough OR their centroids are close; among several candidates the one with the
// largest overlap (then the nearest centroid) wins. Otherwise it starts a new anchor.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "igv/scene_graph/clustering.hpp"

namespace igv::scene_graph {

struct MergeParams {
  // Same-category instances whose centroids are closer than this (m) are the same object.
  double centroid_distance = 0.3;
  // ... or whose boxes overlap by at least this fraction of the smaller box's volume. The smaller
  // volume (not IoU) is used because a partial view of a bed is a small box inside the bed's box.
  double min_box_overlap = 0.3;
  // Added on every side of a box before computing overlaps, so that flat clusters (one voxel
  // layer, zero thickness) have a volume; half of a 0.05 m voxel.
  double box_padding = 0.025;
  // n0 of C_conf = mean_score * (1 - exp(-n_obs / n0)): with n0 = 2 one sighting gives 0.39 of
  // the mean score, three give 0.78, five 0.92.
  double n0 = 2.0;
};

struct Anchor {
  int id = -1;
  std::int32_t category = -1;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // running mean weighted by voxel count
  Eigen::Vector3d box_min = Eigen::Vector3d::Zero();   // union of the observed boxes
  Eigen::Vector3d box_max = Eigen::Vector3d::Zero();
  long num_points = 0;  // voxels summed over all observations (the centroid weights)
  int n_obs = 0;        // frames in which the anchor was seen (a frame counts once)
  int num_instances = 0;
  double score_sum = 0.0;  // over instances
  double max_score = 0.0;
  int last_frame = -1;

  double mean_score() const { return num_instances > 0 ? score_sum / num_instances : 0.0; }
};

// C_conf = mean_score * (1 - exp(-n_obs / n0)): the detector's mean confidence, discounted when an object
// was seen only in a few frames (a single sighting is more likely a false positive). With mean_score in
// [0, 1] the result lies in [0, mean_score), so in [0, 1); n_obs = 0 gives 0. Throws std::invalid_argument
// naming the argument for mean_score outside [0, 1] (or NaN), n_obs < 0, or n0 not finite and > 0 (the
// MergeParams rule: n0 = 0 would make every sighting count fully).
double observation_confidence(double mean_score, int n_obs, double n0);

// Fraction of the smaller (padded) box's volume covered by the intersection of two boxes.
double box_overlap_fraction(const Eigen::Vector3d& a_min, const Eigen::Vector3d& a_max,
                            const Eigen::Vector3d& b_min, const Eigen::Vector3d& b_max, double padding);

void validate(const MergeParams& params);

class InstanceMerger {
 public:
  explicit InstanceMerger(const MergeParams& merge = {}, const ClusterParams& cluster = {});

  // Merges the instances of one new frame; returns, per instance, the id of its anchor.
  std::vector<int> add_instances(const std::vector<Instance>& instances);
  // Clusters a labelled cloud with the cluster params, then add_instances. An empty cloud is a
  // frame with no sightings (it still counts in num_frames()).
  std::vector<int> add_frame(const Eigen::Ref<const PointsF>& points, const Eigen::Ref<const LabelsI>& labels,
                             const Eigen::Ref<const ScoresF>& scores);

  const std::vector<Anchor>& anchors() const { return anchors_; }
  double confidence(const Anchor& a) const {
    return observation_confidence(a.mean_score(), a.n_obs, merge_.n0);
  }
  int num_frames() const { return frames_; }
  const MergeParams& merge_params() const { return merge_; }
  const ClusterParams& cluster_params() const { return cluster_; }

 private:
  int find_match(const Instance& inst) const;  // -1 when none
  void absorb(Anchor& a, const Instance& inst);

  MergeParams merge_;
  ClusterParams cluster_;
  std::vector<Anchor> anchors_;
  int frames_ = 0;
};

}  // namespace igv::scene_graph
