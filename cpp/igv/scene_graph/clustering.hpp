#pragma once
// Per-frame semantic point cloud -> object instances (paper Sec. II-A: the 3DSG
// is built "from multi-frame semantic observations in a unified world frame").
//
// Pipeline for one frame, run independently per category so that two objects
// of different categories that touch (a cup on a table) never share a cluster:
//   labelled points -> pcl::VoxelGrid (leaf = voxel_size) -> pcl::EuclideanClusterExtraction
//   (KdTree radius search, cluster_tolerance) -> one Instance per cluster.
// Points with a negative label are "no detection" and are ignored.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace igv::scene_graph {

// Nx3 world points, row-major so that a numpy (N, 3) float32 array maps without a copy.
using PointsF = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
using LabelsI = Eigen::Matrix<std::int32_t, Eigen::Dynamic, 1>;
using ScoresF = Eigen::VectorXf;

// Value limits (std::invalid_argument naming the field / point beyond them):
//  * voxel_size >= kMinVoxelSize = 1e-4 m (0.1 mm, far below any depth sensor's noise);
//  * every point coordinate |x|, |y|, |z| <= kMaxPointCoordinate = 1e5 m (100 km from the world origin).
// Together they keep a voxel index |coordinate / voxel_size| <= 1e9 inside PCL VoxelGrid's int32 voxel
// coordinates (+-2.1e9), and the check of the voxel count (below) free of float overflow: a 1e-20 m voxel
// or a +-3e38 outlier used to pass it and shrink or drop instances silently.
inline constexpr float kMinVoxelSize = 1e-4f;
inline constexpr float kMaxPointCoordinate = 1e5f;

// Defaults are tuned for 0.05 m voxels on depth-camera surface points.
struct ClusterParams {
  // VoxelGrid leaf size (m). Each voxel keeps the centroid of its points and their mean score,
  // so instance statistics do not depend on how close the camera was (point density).
  float voxel_size = 0.05f;
  // Two voxel centroids closer than this join one cluster. Centroids of face-adjacent voxels lie
  // 0..2 leaves apart, so 2 leaves (0.10 m) bridges one-voxel holes from depth noise while
  // keeping objects that are a hand-width (>= 0.1 m) apart separate.
  float cluster_tolerance = 0.10f;
  // Clusters with fewer voxels are dropped as speckle (3 voxels ~ a 5 cm patch seen edge-on).
  int min_cluster_size = 3;
  // Clusters with more voxels are dropped (PCL semantics); 1e6 voxels = 125 m^3 of 0.05 m cells,
  // i.e. effectively unlimited for indoor objects.
  int max_cluster_size = 1000000;
  // Also fit a yaw-oriented box (PCA of the cluster's XY points); otherwise the oriented box
  // equals the axis-aligned one with yaw 0.
  bool oriented_boxes = true;
  // Worker threads over categories (0 = std::thread::hardware_concurrency()). The result does
  // not depend on it.
  int num_threads = 0;
};

// A box rotated about +z by `yaw` (rad, CCW from +x, in [-pi/2, pi/2)); extent = full side lengths
// along the box's own x, y and world z.
struct OrientedBox {
  Eigen::Vector3f center = Eigen::Vector3f::Zero();
  Eigen::Vector3f extent = Eigen::Vector3f::Zero();
  float yaw = 0.0f;
};

struct Instance {
  std::int32_t category = -1;
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero();  // mean of the cluster's voxel centroids
  Eigen::Vector3f box_min = Eigen::Vector3f::Zero();   // axis-aligned bounds of the voxel centroids
  Eigen::Vector3f box_max = Eigen::Vector3f::Zero();
  OrientedBox oriented_box;
  int num_points = 0;       // voxels in the cluster (density-independent size measure)
  float mean_score = 0.0f;  // mean over voxels of the voxel's mean detection score
};

// Throws std::invalid_argument naming the field for non-positive / non-finite sizes, a voxel_size below
// kMinVoxelSize or min > max.
void validate(const ClusterParams& params);

// Clusters one frame. points (N,3), labels (N,), scores (N,) in [0, 1].
// Throws std::invalid_argument for mismatched lengths, a non-finite point or one beyond
// kMaxPointCoordinate, a score outside [0, 1] or a category whose extent has more voxels than PCL's
// VoxelGrid can index (int32; PCL would silently skip downsampling). An empty cloud, or one with only
// negative labels, gives no instances.
// Instances are ordered by category, then by decreasing size.
std::vector<Instance> cluster_frame(const Eigen::Ref<const PointsF>& points,
                                    const Eigen::Ref<const LabelsI>& labels,
                                    const Eigen::Ref<const ScoresF>& scores, const ClusterParams& params);

// The voxel-downsampled cloud of one category (exposed for tests and references).
// Returns (M,3) voxel centroids; `voxel_scores` receives their mean scores when not null.
PointsF voxel_downsample(const Eigen::Ref<const PointsF>& points, const Eigen::Ref<const ScoresF>& scores,
                         float voxel_size, Eigen::VectorXf* voxel_scores = nullptr);

}  // namespace igv::scene_graph
