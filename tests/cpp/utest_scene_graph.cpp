#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "igv/scene_graph/clustering.hpp"
#include "igv/scene_graph/instance_merger.hpp"

using igv::scene_graph::cluster_frame;
using igv::scene_graph::ClusterParams;
using igv::scene_graph::InstanceMerger;
using igv::scene_graph::LabelsI;
using igv::scene_graph::MergeParams;
using igv::scene_graph::PointsF;
using igv::scene_graph::ScoresF;

namespace {

// A labelled cloud assembled from blobs, as a detector would produce for one frame.
struct Frame {
  std::vector<Eigen::Vector3f> pts;
  std::vector<int> labels;
  std::vector<float> scores;

  // Uniform points in an axis-aligned box [c - half, c + half].
  void add_box(const Eigen::Vector3f& c, const Eigen::Vector3f& half, int label, float score, int n,
               std::mt19937& rng) {
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    for (int i = 0; i < n; ++i) {
      pts.emplace_back(c + Eigen::Vector3f(u(rng), u(rng), u(rng)).cwiseProduct(half));
      labels.push_back(label);
      scores.push_back(score);
    }
  }
  PointsF points() const {
    PointsF p(static_cast<Eigen::Index>(pts.size()), 3);
    for (std::size_t i = 0; i < pts.size(); ++i) p.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
    return p;
  }
  LabelsI label_vector() const { return Eigen::Map<const LabelsI>(labels.data(), labels.size()); }
  ScoresF score_vector() const { return Eigen::Map<const ScoresF>(scores.data(), scores.size()); }
};

std::vector<igv::scene_graph::Instance> cluster(const Frame& f, const ClusterParams& p = {}) {
  return cluster_frame(f.points(), f.label_vector(), f.score_vector(), p);
}

}  // namespace

TEST(SceneGraphClustering, TwoSeparatedBlobsOfOneCategoryGiveTwoClusters) {
  std::mt19937 rng(1);
  Frame f;
  f.add_box({0, 0, 0.5f}, {0.2f, 0.2f, 0.2f}, 7, 0.8f, 3000, rng);
  f.add_box({2, 0, 0.5f}, {0.1f, 0.1f, 0.1f}, 7, 0.6f, 1000, rng);
  const auto inst = cluster(f);
  ASSERT_EQ(inst.size(), 2u);
  // Sorted by decreasing size: the large box first.
  EXPECT_EQ(inst[0].category, 7);
  EXPECT_NEAR(inst[0].centroid.x(), 0.0f, 0.02f);
  EXPECT_NEAR(inst[1].centroid.x(), 2.0f, 0.02f);
  EXPECT_GT(inst[0].num_points, inst[1].num_points);
  EXPECT_NEAR(inst[0].mean_score, 0.8f, 1e-5f);
  EXPECT_NEAR(inst[1].mean_score, 0.6f, 1e-5f);
  // Voxel centroids stay inside the generating box.
  EXPECT_GE(inst[1].box_min.x(), 1.9f - 1e-5f);
  EXPECT_LE(inst[1].box_max.x(), 2.1f + 1e-5f);
}

TEST(SceneGraphClustering, OverlappingCategoriesStaySeparate) {
  std::mt19937 rng(2);
  Frame f;
  // A "cup" (label 3) interpenetrating a "table" (label 1): one cluster per category.
  f.add_box({0, 0, 0.75f}, {0.5f, 0.3f, 0.05f}, 1, 0.9f, 4000, rng);
  f.add_box({0.1f, 0, 0.8f}, {0.05f, 0.05f, 0.06f}, 3, 0.7f, 500, rng);
  const auto inst = cluster(f);
  ASSERT_EQ(inst.size(), 2u);
  EXPECT_EQ(inst[0].category, 1);
  EXPECT_EQ(inst[1].category, 3);
  EXPECT_NEAR(inst[1].centroid.x(), 0.1f, 0.02f);
  EXPECT_NEAR(inst[1].mean_score, 0.7f, 1e-5f);
}

TEST(SceneGraphClustering, VoxelDownsamplingCountsOccupiedVoxels) {
  // One point at the centre of each cell of a 4 x 3 x 2 lattice with 0.1 m spacing, plus a
  // duplicate of each: VoxelGrid at 0.1 m must keep exactly 24 points at the same places.
  PointsF p(48, 3);
  ScoresF s(48);
  int k = 0;
  for (int rep = 0; rep < 2; ++rep)
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 3; ++j)
        for (int l = 0; l < 2; ++l) {
          p.row(k) << 0.05f + 0.1f * i, 0.05f + 0.1f * j, 0.05f + 0.1f * l;
          s[k] = rep == 0 ? 0.2f : 0.6f;
          ++k;
        }
  Eigen::VectorXf vs;
  const PointsF v = igv::scene_graph::voxel_downsample(p, s, 0.1f, &vs);
  ASSERT_EQ(v.rows(), 24);
  for (Eigen::Index i = 0; i < vs.size(); ++i) EXPECT_NEAR(vs[i], 0.4f, 1e-6f);  // mean score per voxel
  // The whole lattice is one cluster of 24 voxels (spacing 0.1 <= tolerance 0.15).
  ClusterParams params;
  params.voxel_size = 0.1f;
  params.cluster_tolerance = 0.15f;
  const auto inst = cluster_frame(p, LabelsI::Zero(48), s, params);
  ASSERT_EQ(inst.size(), 1u);
  EXPECT_EQ(inst[0].num_points, 24);
  EXPECT_NEAR(inst[0].box_max.x() - inst[0].box_min.x(), 0.3f, 1e-5f);
}

TEST(SceneGraphClustering, MinClusterSizeDropsSpeckleAndNegativeLabelsAreIgnored) {
  std::mt19937 rng(3);
  Frame f;
  f.add_box({0, 0, 0}, {0.2f, 0.2f, 0.2f}, 2, 0.5f, 2000, rng);
  f.add_box({3, 0, 0}, {0.2f, 0.2f, 0.2f}, -1, 0.0f, 2000, rng);  // unlabelled: ignored
  f.pts.emplace_back(5, 5, 5);                                    // a lone speckle voxel
  f.labels.push_back(2);
  f.scores.push_back(0.9f);
  const auto inst = cluster(f);
  ASSERT_EQ(inst.size(), 1u);
  EXPECT_NEAR(inst[0].centroid.x(), 0.0f, 0.02f);
}

TEST(SceneGraphClustering, OrientedBoxRecoversYaw) {
  // A 1.0 x 0.2 m slab rotated by 30 degrees.
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const float yaw = 0.5235988f;
  Frame f;
  for (int i = 0; i < 5000; ++i) {
    const float a = 0.5f * u(rng), b = 0.1f * u(rng);
    f.pts.emplace_back(1.0f + std::cos(yaw) * a - std::sin(yaw) * b, std::sin(yaw) * a + std::cos(yaw) * b,
                       0.4f + 0.05f * u(rng));
    f.labels.push_back(0);
    f.scores.push_back(1.0f);
  }
  const auto inst = cluster(f);
  ASSERT_EQ(inst.size(), 1u);
  EXPECT_NEAR(inst[0].oriented_box.yaw, yaw, 0.05f);
  EXPECT_NEAR(inst[0].oriented_box.extent.x(), 1.0f, 0.08f);
  EXPECT_NEAR(inst[0].oriented_box.extent.y(), 0.2f, 0.08f);
  EXPECT_NEAR(inst[0].oriented_box.center.x(), 1.0f, 0.03f);
}

TEST(SceneGraphClustering, EmptyCloudGivesNoInstances) { EXPECT_TRUE(cluster(Frame{}).empty()); }

TEST(SceneGraphClustering, BadInputThrows) {
  Frame f;
  f.pts.emplace_back(0, std::numeric_limits<float>::quiet_NaN(), 0);
  f.labels.push_back(0);
  f.scores.push_back(0.5f);
  EXPECT_THROW(cluster(f), std::invalid_argument);
  f.pts[0] = {0, 0, 0};
  f.scores[0] = 1.5f;
  EXPECT_THROW(cluster(f), std::invalid_argument);
  f.scores[0] = 0.5f;
  EXPECT_THROW(cluster_frame(f.points(), LabelsI::Zero(2), f.score_vector(), ClusterParams{}),
               std::invalid_argument);
  ClusterParams bad;
  bad.voxel_size = 0.0f;
  EXPECT_THROW(cluster(f, bad), std::invalid_argument);
  // An outlier a million km away would overflow PCL's voxel index: refused, not silently raw.
  f.pts.emplace_back(1e9f, 1e9f, 1e9f);
  f.labels.push_back(0);
  f.scores.push_back(0.5f);
  EXPECT_THROW(cluster(f), std::invalid_argument);
}

TEST(SceneGraphMerger, SameObjectInThreeJitteredFramesIsOneAnchor) {
  std::mt19937 rng(5);
  std::normal_distribution<float> jitter(0.0f, 0.03f);
  InstanceMerger merger;
  const float scores[3] = {0.9f, 0.7f, 0.8f};
  for (int frame = 0; frame < 3; ++frame) {
    Frame f;
    f.add_box({1.0f + jitter(rng), 2.0f + jitter(rng), 0.4f}, {0.3f, 0.3f, 0.4f}, 4, scores[frame], 3000,
              rng);
    const auto ids = merger.add_frame(f.points(), f.label_vector(), f.score_vector());
    ASSERT_EQ(ids.size(), 1u);
    EXPECT_EQ(ids[0], 0);
  }
  ASSERT_EQ(merger.anchors().size(), 1u);
  const auto& a = merger.anchors()[0];
  EXPECT_EQ(a.n_obs, 3);
  EXPECT_EQ(merger.num_frames(), 3);
  EXPECT_NEAR(a.centroid.x(), 1.0, 0.06);
  EXPECT_NEAR(a.mean_score(), 0.8, 1e-5);
  EXPECT_NEAR(a.max_score, 0.9, 1e-5);
  // C_conf = mean_score * (1 - exp(-n_obs / n0)) with the default n0 = 2.
  EXPECT_NEAR(merger.confidence(a), 0.8 * (1.0 - std::exp(-1.5)), 1e-6);
}

TEST(SceneGraphMerger, TwoDifferentObjectsStayTwoAnchors) {
  std::mt19937 rng(6);
  InstanceMerger merger;
  for (int frame = 0; frame < 2; ++frame) {
    Frame f;
    f.add_box({0.0f, 0.0f, 0.4f}, {0.2f, 0.2f, 0.4f}, 4, 0.9f, 2000, rng);  // chair A
    f.add_box({1.5f, 0.0f, 0.4f}, {0.2f, 0.2f, 0.4f}, 4, 0.9f, 2000, rng);  // chair B
    f.add_box({0.0f, 0.0f, 0.4f}, {0.1f, 0.1f, 0.1f}, 9, 0.9f, 500, rng);   // other category, same place
    merger.add_frame(f.points(), f.label_vector(), f.score_vector());
  }
  ASSERT_EQ(merger.anchors().size(), 3u);
  for (const auto& a : merger.anchors()) EXPECT_EQ(a.n_obs, 2);
}

TEST(SceneGraphMerger, PartialViewInsideLargeBoxMergesByOverlap) {
  // A sofa seen whole, then only its left end: centroids 0.8 m apart but the partial box lies
  // inside the full one.
  std::mt19937 rng(7);
  InstanceMerger merger;
  Frame whole, part;
  whole.add_box({0, 0, 0.4f}, {1.0f, 0.4f, 0.4f}, 5, 0.9f, 8000, rng);
  part.add_box({-0.8f, 0, 0.4f}, {0.2f, 0.4f, 0.4f}, 5, 0.9f, 2000, rng);
  merger.add_frame(whole.points(), whole.label_vector(), whole.score_vector());
  merger.add_frame(part.points(), part.label_vector(), part.score_vector());
  ASSERT_EQ(merger.anchors().size(), 1u);
  EXPECT_EQ(merger.anchors()[0].n_obs, 2);
}

TEST(SceneGraphMerger, ConfidenceFormulaAndOverlap) {
  EXPECT_DOUBLE_EQ(igv::scene_graph::observation_confidence(0.5, 0, 2.0), 0.0);
  EXPECT_NEAR(igv::scene_graph::observation_confidence(1.0, 2, 2.0), 1.0 - std::exp(-1.0), 1e-12);
  // Two unit cubes shifted by half a side: intersection 0.5 of either.
  EXPECT_NEAR(igv::scene_graph::box_overlap_fraction({0, 0, 0}, {1, 1, 1}, {0.5, 0, 0}, {1.5, 1, 1}, 0.0),
              0.5, 1e-12);
  EXPECT_DOUBLE_EQ(igv::scene_graph::box_overlap_fraction({0, 0, 0}, {1, 1, 1}, {2, 0, 0}, {3, 1, 1}, 0.0),
                   0.0);
  MergeParams bad;
  bad.n0 = 0.0;
  EXPECT_THROW(InstanceMerger{bad}, std::invalid_argument);
}

namespace {

std::string invalid_argument_message(const std::function<void()>& call) {
  try {
    call();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "accepted";
}

}  // namespace

TEST(SceneGraphClustering, VoxelSizeBelowTheDocumentedMinimumIsRejected) {
  std::mt19937 rng(21);
  Frame f;
  f.add_box({0, 0, 0.5f}, {0.2f, 0.2f, 0.2f}, 1, 0.9f, 500, rng);
  for (float v : {1e-20f, 1e-5f, 0.0f, -0.05f}) {
    ClusterParams p;
    p.voxel_size = v;
    EXPECT_NE(invalid_argument_message([&] {
                cluster(f, p);
              }).find("voxel_size must be a finite value >= 0.0001 m"),
              std::string::npos)
        << v;
    EXPECT_THROW(igv::scene_graph::voxel_downsample(f.points(), f.score_vector(), v), std::invalid_argument);
  }
  // The minimum itself works on a cloud small enough for PCL's int32 voxel index (1 cm: 100^3 voxels).
  Frame small;
  small.add_box({0, 0, 0.5f}, {0.005f, 0.005f, 0.005f}, 1, 0.9f, 500, rng);
  ClusterParams fine;
  fine.voxel_size = igv::scene_graph::kMinVoxelSize;
  fine.cluster_tolerance = 0.05f;
  fine.min_cluster_size = 1;
  EXPECT_EQ(cluster(small, fine).size(), 1u);
}

TEST(SceneGraphClustering, OutliersBeyondTheCoordinateLimitAreRejectedNamingTheRow) {
  std::mt19937 rng(22);
  Frame f;
  f.add_box({1.0f, 2.0f, 0.5f}, {0.2f, 0.2f, 0.2f}, 3, 0.9f, 400, rng);
  const std::size_t n = f.pts.size();
  for (float outlier : {3e38f, -3e38f, 1.0001e5f}) {
    Frame g = f;
    g.pts.emplace_back(0.0f, outlier, 0.0f);
    g.labels.push_back(3);
    g.scores.push_back(0.5f);
    const std::string m = invalid_argument_message([&] { cluster(g); });
    EXPECT_NE(m.find("|x|, |y|, |z| <= 100000 m"), std::string::npos) << m;
    EXPECT_NE(m.find("at row " + std::to_string(n)), std::string::npos) << m;
  }
  // At the limits the voxel arithmetic is exact: a line from -1e5 to 1e5 m at 1e-4 m voxels spans
  // 2e9 + 1 voxels (within int32, voxel indices +-1e9) and is clustered (two lone voxels, no
  // cluster); the diagonal of that square spans 4e18 voxels and is refused as too many for PCL.
  ClusterParams p;
  p.voxel_size = igv::scene_graph::kMinVoxelSize;
  Frame line;
  line.pts = {{-1e5f, 0, 0}, {1e5f, 0, 0}};
  line.labels = {0, 0};
  line.scores = {0.5f, 0.5f};
  EXPECT_TRUE(cluster(line, p).empty());
  EXPECT_EQ(igv::scene_graph::voxel_downsample(line.points(), line.score_vector(), p.voxel_size).rows(), 2);
  Frame wide = line;
  wide.pts = {{-1e5f, -1e5f, 0}, {1e5f, 1e5f, 0}};
  EXPECT_NE(invalid_argument_message([&] { cluster(wide, p); }).find("too many voxels"), std::string::npos);
}

TEST(SceneGraphMerger, ObservationConfidenceValidatesAndMatchesAHandComputedValue) {
  using igv::scene_graph::observation_confidence;
  // 0.8 * (1 - e^-1.5) = 0.8 * (1 - 0.22313016014842982) = 0.62149587188125614.
  EXPECT_NEAR(observation_confidence(0.8, 3, 2.0), 0.62149587188125614, 1e-15);
  EXPECT_EQ(observation_confidence(0.8, 0, 2.0), 0.0);
  EXPECT_LT(observation_confidence(1.0, 1000, 2.0), 1.0 + 1e-15);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(invalid_argument_message([&] { observation_confidence(nan, 3, 2.0); }).find("mean_score"),
            std::string::npos);
  EXPECT_NE(invalid_argument_message([&] { observation_confidence(1.5, 3, 2.0); }).find("mean_score"),
            std::string::npos);
  EXPECT_NE(invalid_argument_message([&] { observation_confidence(-0.1, 3, 2.0); }).find("mean_score"),
            std::string::npos);
  EXPECT_NE(invalid_argument_message([&] { observation_confidence(0.5, -1, 2.0); }).find("n_obs"),
            std::string::npos);
  for (double n0 : {0.0, -1.0, nan, std::numeric_limits<double>::infinity()}) {
    EXPECT_NE(invalid_argument_message([&] { observation_confidence(0.5, 3, n0); }).find("n0"),
              std::string::npos)
        << n0;
  }
}
