#include "igv/scene_graph/clustering.hpp"

#include <pcl/common/common.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <exception>
#include <functional>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

namespace igv::scene_graph {

namespace {

// The detection score rides in the intensity field: VoxelGrid (downsample_all_data) averages it
// per voxel together with the coordinates.
using Cloud = pcl::PointCloud<pcl::PointXYZI>;
constexpr double kPi = 3.14159265358979323846;

std::string vec3_string(const Eigen::Vector3f& p) {
  std::ostringstream s;
  s << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return s.str();
}

void validate_inputs(const Eigen::Ref<const PointsF>& points, const Eigen::Ref<const LabelsI>& labels,
                     const Eigen::Ref<const ScoresF>& scores) {
  const auto n = points.rows();
  if (labels.size() != n || scores.size() != n) {
    throw std::invalid_argument("labels and scores must have one entry per point (" + std::to_string(n) +
                                "), got labels " + std::to_string(labels.size()) + " and scores " +
                                std::to_string(scores.size()));
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!points.row(i).allFinite()) {
      throw std::invalid_argument("points must be finite, got a non-finite value at row " +
                                  std::to_string(i));
    }
    for (int axis = 0; axis < 3; ++axis) {
      if (std::abs(points(i, axis)) > kMaxPointCoordinate) {
        std::ostringstream msg;
        msg << "points must have |x|, |y|, |z| <= " << kMaxPointCoordinate << " m (kMaxPointCoordinate), got "
            << vec3_string(points.row(i).transpose()) << " at row " << i;
        throw std::invalid_argument(msg.str());
      }
    }
    const float s = scores[i];
    if (!(s >= 0.0f && s <= 1.0f)) {  // also rejects NaN
      throw std::invalid_argument("scores must lie in [0, 1], got " + std::to_string(s) + " at index " +
                                  std::to_string(i));
    }
  }
}

// PCL's VoxelGrid indexes voxels with 32-bit integers; when the box of the cloud has more voxels
// than that it prints a warning and returns the cloud unfiltered. We refuse instead of silently
// clustering raw points. The point and voxel-size limits (kMaxPointCoordinate, kMinVoxelSize) keep
// every product below finite and every voxel index within int32, so the count here is exact.
void check_voxel_index_range(const Cloud& cloud, float voxel_size, std::int32_t category) {
  Eigen::Vector4f lo, hi;
  pcl::getMinMax3D(cloud, lo, hi);
  const float inv = 1.0f / voxel_size;
  std::int64_t cells = 1;
  for (int axis = 0; axis < 3; ++axis) {
    const auto b0 = static_cast<std::int64_t>(std::floor(lo[axis] * inv));
    const auto b1 = static_cast<std::int64_t>(std::floor(hi[axis] * inv));
    cells *= (b1 - b0 + 1);
    if (cells > std::numeric_limits<std::int32_t>::max()) {
      throw std::invalid_argument("points of category " + std::to_string(category) + " span " +
                                  vec3_string(lo.head<3>()) + " to " + vec3_string(hi.head<3>()) +
                                  ": too many voxels of size " + std::to_string(voxel_size) +
                                  " m for PCL's VoxelGrid (int32 index); check for outlier points");
    }
  }
}

Cloud::Ptr make_cloud(const Eigen::Ref<const PointsF>& points, const Eigen::Ref<const ScoresF>& scores,
                      const std::vector<Eigen::Index>& rows) {
  Cloud::Ptr cloud(new Cloud);
  cloud->points.resize(rows.size());
  for (std::size_t k = 0; k < rows.size(); ++k) {
    auto& p = cloud->points[k];
    p.x = points(rows[k], 0);
    p.y = points(rows[k], 1);
    p.z = points(rows[k], 2);
    p.intensity = scores[rows[k]];
  }
  cloud->width = static_cast<std::uint32_t>(rows.size());
  cloud->height = 1;
  cloud->is_dense = true;  // validated finite
  return cloud;
}

Cloud::Ptr downsample(const Cloud::Ptr& cloud, float voxel_size, std::int32_t category) {
  check_voxel_index_range(*cloud, voxel_size, category);
  pcl::VoxelGrid<pcl::PointXYZI> grid;
  grid.setLeafSize(voxel_size, voxel_size, voxel_size);
  grid.setDownsampleAllData(true);  // average the score field too
  grid.setInputCloud(cloud);
  Cloud::Ptr out(new Cloud);
  grid.filter(*out);
  return out;
}

// Yaw of the principal XY axis: for the 2x2 covariance [a b; b c] the major axis is at
// 0.5 * atan2(2b, a - c). The box is then the min/max of the points in that rotated frame.
OrientedBox fit_oriented_box(const Cloud& cloud, const pcl::Indices& idx, const Eigen::Vector3f& centroid,
                             float z_min, float z_max) {
  double a = 0.0, b = 0.0, c = 0.0;
  for (const auto i : idx) {
    const double dx = cloud.points[i].x - centroid.x();
    const double dy = cloud.points[i].y - centroid.y();
    a += dx * dx;
    b += dx * dy;
    c += dy * dy;
  }
  double yaw = 0.5 * std::atan2(2.0 * b, a - c);
  if (yaw >= kPi / 2) yaw -= kPi;  // keep yaw in [-pi/2, pi/2): a box is symmetric under 180 deg
  const double cy = std::cos(yaw), sy = std::sin(yaw);
  double u0 = std::numeric_limits<double>::max(), u1 = std::numeric_limits<double>::lowest();
  double v0 = u0, v1 = u1;
  for (const auto i : idx) {
    const double x = cloud.points[i].x, y = cloud.points[i].y;
    const double u = cy * x + sy * y;  // coordinates in the box frame
    const double v = -sy * x + cy * y;
    u0 = std::min(u0, u);
    u1 = std::max(u1, u);
    v0 = std::min(v0, v);
    v1 = std::max(v1, v);
  }
  const double uc = 0.5 * (u0 + u1), vc = 0.5 * (v0 + v1);
  OrientedBox box;
  box.center = Eigen::Vector3f(static_cast<float>(cy * uc - sy * vc), static_cast<float>(sy * uc + cy * vc),
                               0.5f * (z_min + z_max));
  box.extent = Eigen::Vector3f(static_cast<float>(u1 - u0), static_cast<float>(v1 - v0), z_max - z_min);
  box.yaw = static_cast<float>(yaw);
  return box;
}

Instance make_instance(const Cloud& cloud, const pcl::Indices& idx, std::int32_t category, bool oriented) {
  Instance inst;
  inst.category = category;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double score_sum = 0.0;
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
  Eigen::Vector3f hi = Eigen::Vector3f::Constant(std::numeric_limits<float>::lowest());
  for (const auto i : idx) {
    const Eigen::Vector3f p = cloud.points[i].getVector3fMap();
    sum += p.cast<double>();
    score_sum += cloud.points[i].intensity;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double n = static_cast<double>(idx.size());
  inst.centroid = (sum / n).cast<float>();
  inst.box_min = lo;
  inst.box_max = hi;
  inst.num_points = static_cast<int>(idx.size());
  inst.mean_score = static_cast<float>(score_sum / n);
  if (oriented) {
    inst.oriented_box = fit_oriented_box(cloud, idx, inst.centroid, lo.z(), hi.z());
  } else {
    inst.oriented_box.center = 0.5f * (lo + hi);
    inst.oriented_box.extent = hi - lo;
    inst.oriented_box.yaw = 0.0f;
  }
  return inst;
}

void cluster_category(const Cloud::Ptr& voxels, std::int32_t category, const ClusterParams& params,
                      std::vector<Instance>& out) {
  if (voxels->empty()) return;
  // Unsorted radius results: clustering only needs the neighbour set, and sorting each query
  // by distance is a large share of PCL's clustering time.
  pcl::search::KdTree<pcl::PointXYZI>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZI>(/*sorted=*/false));
  tree->setInputCloud(voxels);
  pcl::EuclideanClusterExtraction<pcl::PointXYZI> ece;
  ece.setClusterTolerance(params.cluster_tolerance);
  ece.setMinClusterSize(params.min_cluster_size);
  ece.setMaxClusterSize(params.max_cluster_size);
  ece.setSearchMethod(tree);
  ece.setInputCloud(voxels);
  std::vector<pcl::PointIndices> clusters;
  ece.extract(clusters);  // sorted by decreasing size
  for (const auto& c : clusters)
    out.push_back(make_instance(*voxels, c.indices, category, params.oriented_boxes));
}

std::size_t resolve_threads(int requested) {
  if (requested > 0) return static_cast<std::size_t>(requested);
  return std::max(1u, std::thread::hardware_concurrency());
}

// Calls task(k) for k in [0, count) on up to n_threads threads (the caller's included); the first
// exception (in k order) is rethrown after all threads joined.
void run_parallel(std::size_t count, std::size_t n_threads, const std::function<void(std::size_t)>& task) {
  std::vector<std::exception_ptr> errors(count);
  std::atomic<std::size_t> next{0};
  auto worker = [&]() {
    for (std::size_t k = next++; k < count; k = next++) {
      try {
        task(k);
      } catch (...) {
        errors[k] = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < std::min(n_threads, count); ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  for (const auto& e : errors) {
    if (e) std::rethrow_exception(e);
  }
}

}  // namespace

void validate(const ClusterParams& p) {
  if (!(p.voxel_size >= kMinVoxelSize) || !std::isfinite(p.voxel_size)) {
    std::ostringstream msg;
    msg << "voxel_size must be a finite value >= " << kMinVoxelSize << " m (kMinVoxelSize), got "
        << p.voxel_size;
    throw std::invalid_argument(msg.str());
  }
  if (!(p.cluster_tolerance > 0.0f) || !std::isfinite(p.cluster_tolerance)) {
    throw std::invalid_argument("cluster_tolerance must be a finite value > 0, got " +
                                std::to_string(p.cluster_tolerance));
  }
  if (p.min_cluster_size < 1 || p.max_cluster_size < p.min_cluster_size) {
    throw std::invalid_argument("need 1 <= min_cluster_size <= max_cluster_size, got " +
                                std::to_string(p.min_cluster_size) + " and " +
                                std::to_string(p.max_cluster_size));
  }
  if (p.num_threads < 0) {
    throw std::invalid_argument("num_threads must be >= 0 (0 = all cores), got " +
                                std::to_string(p.num_threads));
  }
}

PointsF voxel_downsample(const Eigen::Ref<const PointsF>& points, const Eigen::Ref<const ScoresF>& scores,
                         float voxel_size, Eigen::VectorXf* voxel_scores) {
  ClusterParams p;
  p.voxel_size = voxel_size;
  validate(p);
  validate_inputs(points, LabelsI::Zero(points.rows()), scores);
  std::vector<Eigen::Index> rows(static_cast<std::size_t>(points.rows()));
  for (Eigen::Index i = 0; i < points.rows(); ++i) rows[static_cast<std::size_t>(i)] = i;
  PointsF out(0, 3);
  if (rows.empty()) {
    if (voxel_scores) voxel_scores->resize(0);
    return out;
  }
  const auto voxels = downsample(make_cloud(points, scores, rows), voxel_size, 0);
  out.resize(static_cast<Eigen::Index>(voxels->size()), 3);
  if (voxel_scores) voxel_scores->resize(out.rows());
  for (Eigen::Index i = 0; i < out.rows(); ++i) {
    out.row(i) = voxels->points[static_cast<std::size_t>(i)].getVector3fMap().transpose();
    if (voxel_scores) (*voxel_scores)[i] = voxels->points[static_cast<std::size_t>(i)].intensity;
  }
  return out;
}

std::vector<Instance> cluster_frame(const Eigen::Ref<const PointsF>& points,
                                    const Eigen::Ref<const LabelsI>& labels,
                                    const Eigen::Ref<const ScoresF>& scores, const ClusterParams& params) {
  validate(params);
  validate_inputs(points, labels, scores);
  // Row indices per category; std::map gives a deterministic category order.
  std::map<std::int32_t, std::vector<Eigen::Index>> rows_by_category;
  for (Eigen::Index i = 0; i < labels.size(); ++i) {
    if (labels[i] >= 0) rows_by_category[labels[i]].push_back(i);
  }
  // Categories are independent, so they are clustered in parallel; each worker writes only its
  // own slots and the concatenation keeps the category order (results do not depend on threads).
  std::vector<std::pair<std::int32_t, const std::vector<Eigen::Index>*>> work;
  for (const auto& [category, rows] : rows_by_category) work.emplace_back(category, &rows);
  std::vector<std::vector<Instance>> per_category(work.size());
  run_parallel(work.size(), resolve_threads(params.num_threads), [&](std::size_t k) {
    const auto voxels =
        downsample(make_cloud(points, scores, *work[k].second), params.voxel_size, work[k].first);
    cluster_category(voxels, work[k].first, params, per_category[k]);
  });
  std::vector<Instance> instances;
  for (std::size_t k = 0; k < work.size(); ++k) {
    instances.insert(instances.end(), per_category[k].begin(), per_category[k].end());
  }
  return instances;
}

}  // namespace igv::scene_graph
