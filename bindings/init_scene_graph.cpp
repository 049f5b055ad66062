// igv._core.scene_graph: per-frame clustering of labelled point clouds and the cross-frame
// instance merger. Only conversion and validation of numpy inputs happen here.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <iomanip>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "igv/scene_graph/clustering.hpp"
#include "igv/scene_graph/instance_merger.hpp"
#include "numpy_checks.hpp"

namespace py = pybind11;
using igv::bindings::CArray;
using igv::bindings::require_kind;
using igv::bindings::require_shape;
using igv::bindings::to_array;
using namespace igv::scene_graph;

namespace {

// The three per-point arrays of a frame, normalised to contiguous float32/int32.
struct FrameArrays {
  CArray<float> points;
  CArray<std::int32_t> labels;
  CArray<float> scores;
};

CArray<float> convert_points(const py::array& points) {
  require_kind(points, "points", "f", "(N, 3) float32 world coordinates");
  auto p = to_array<float>(points, "points");
  require_shape(p, "points", {-1, 3}, "(N, 3) float32 world coordinates");
  return p;
}

CArray<float> convert_scores(const py::array& scores, py::ssize_t n) {
  require_kind(scores, "scores", "f", "(N,) float32 detection scores");
  auto s = to_array<float>(scores, "scores");
  require_shape(s, "scores", {n}, "(N,) float32 detection scores, N = len(points)");
  return s;
}

FrameArrays convert_frame(const py::array& points, const py::array& labels, const py::array& scores) {
  FrameArrays f;
  f.points = convert_points(points);
  const py::ssize_t n = f.points.shape(0);
  // Float labels are refused (not truncated); int64 ids must fit in int32 (not wrap).
  require_kind(labels, "labels", "iu", "(N,) int32 category ids");
  f.labels = to_array<std::int32_t>(labels, "labels");
  require_shape(f.labels, "labels", {n}, "(N,) int32 category ids, N = len(points)");
  f.scores = convert_scores(scores, n);
  return f;
}

// Runs fn(points, labels, scores) on Eigen maps of the numpy buffers with the GIL released
// (the FrameArrays keep the buffers alive).
template <typename Fn>
auto with_frame(const FrameArrays& f, Fn&& fn) {
  const auto n = static_cast<Eigen::Index>(f.points.shape(0));
  Eigen::Map<const PointsF> p(f.points.data(), n, 3);
  Eigen::Map<const LabelsI> l(f.labels.data(), n);
  Eigen::Map<const ScoresF> s(f.scores.data(), n);
  py::gil_scoped_release release;
  return fn(p, l, s);
}

template <typename T>
py::array_t<T> vec3_array(std::size_t n) {
  return py::array_t<T>({static_cast<py::ssize_t>(n), py::ssize_t{3}});
}

py::dict instances_to_dict(const std::vector<Instance>& inst) {
  const std::size_t n = inst.size();
  py::array_t<std::int32_t> category(static_cast<py::ssize_t>(n));
  py::array_t<std::int32_t> num_points(static_cast<py::ssize_t>(n));
  py::array_t<float> mean_score(static_cast<py::ssize_t>(n)), yaw(static_cast<py::ssize_t>(n));
  auto centroid = vec3_array<float>(n), box_min = vec3_array<float>(n), box_max = vec3_array<float>(n);
  auto obb_center = vec3_array<float>(n), obb_extent = vec3_array<float>(n);
  auto c = category.mutable_unchecked<1>();
  auto np_ = num_points.mutable_unchecked<1>();
  auto ms = mean_score.mutable_unchecked<1>();
  auto yw = yaw.mutable_unchecked<1>();
  auto ce = centroid.mutable_unchecked<2>(), lo = box_min.mutable_unchecked<2>(),
       hi = box_max.mutable_unchecked<2>();
  auto oc = obb_center.mutable_unchecked<2>(), oe = obb_extent.mutable_unchecked<2>();
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<py::ssize_t>(i);
    c(k) = inst[i].category;
    np_(k) = inst[i].num_points;
    ms(k) = inst[i].mean_score;
    yw(k) = inst[i].oriented_box.yaw;
    for (int d = 0; d < 3; ++d) {
      ce(k, d) = inst[i].centroid[d];
      lo(k, d) = inst[i].box_min[d];
      hi(k, d) = inst[i].box_max[d];
      oc(k, d) = inst[i].oriented_box.center[d];
      oe(k, d) = inst[i].oriented_box.extent[d];
    }
  }
  py::dict out;
  out["category"] = category;
  out["centroid"] = centroid;
  out["box_min"] = box_min;
  out["box_max"] = box_max;
  out["obb_center"] = obb_center;
  out["obb_extent"] = obb_extent;
  out["obb_yaw"] = yaw;
  out["num_points"] = num_points;
  out["mean_score"] = mean_score;
  return out;
}

py::dict anchors_to_dict(const InstanceMerger& merger) {
  const auto& anchors = merger.anchors();
  const std::size_t n = anchors.size();
  const auto sn = static_cast<py::ssize_t>(n);
  py::array_t<std::int32_t> id(sn), category(sn), n_obs(sn);
  py::array_t<std::int64_t> num_points(sn);
  py::array_t<double> confidence(sn), mean_score(sn), max_score(sn);
  auto centroid = vec3_array<double>(n), box_min = vec3_array<double>(n), box_max = vec3_array<double>(n);
  auto id_ = id.mutable_unchecked<1>(), ca = category.mutable_unchecked<1>(),
       no = n_obs.mutable_unchecked<1>();
  auto npt = num_points.mutable_unchecked<1>();
  auto cf = confidence.mutable_unchecked<1>(), ms = mean_score.mutable_unchecked<1>(),
       mx = max_score.mutable_unchecked<1>();
  auto ce = centroid.mutable_unchecked<2>(), lo = box_min.mutable_unchecked<2>(),
       hi = box_max.mutable_unchecked<2>();
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<py::ssize_t>(i);
    const Anchor& a = anchors[i];
    id_(k) = a.id;
    ca(k) = a.category;
    no(k) = a.n_obs;
    npt(k) = a.num_points;
    cf(k) = merger.confidence(a);
    ms(k) = a.mean_score();
    mx(k) = a.max_score;
    for (int d = 0; d < 3; ++d) {
      ce(k, d) = a.centroid[d];
      lo(k, d) = a.box_min[d];
      hi(k, d) = a.box_max[d];
    }
  }
  py::dict out;
  out["id"] = id;
  out["category"] = category;
  out["confidence"] = confidence;
  out["centroid"] = centroid;
  out["box_min"] = box_min;
  out["box_max"] = box_max;
  out["num_points"] = num_points;
  out["n_obs"] = n_obs;
  out["mean_score"] = mean_score;
  out["max_score"] = max_score;
  return out;
}

void bind_params(py::module_& m) {
  py::class_<ClusterParams>(m, "ClusterParams",
                            "VoxelGrid + Euclidean clustering settings (defaults for 0.05 m).")
      .def(py::init([](float voxel_size, float cluster_tolerance, int min_cluster_size, int max_cluster_size,
                       bool oriented_boxes, int num_threads) {
             ClusterParams p{voxel_size,       cluster_tolerance, min_cluster_size,
                             max_cluster_size, oriented_boxes,    num_threads};
             validate(p);
             return p;
           }),
           py::arg("voxel_size") = ClusterParams{}.voxel_size,
           py::arg("cluster_tolerance") = ClusterParams{}.cluster_tolerance,
           py::arg("min_cluster_size") = ClusterParams{}.min_cluster_size,
           py::arg("max_cluster_size") = ClusterParams{}.max_cluster_size,
           py::arg("oriented_boxes") = ClusterParams{}.oriented_boxes,
           py::arg("num_threads") = ClusterParams{}.num_threads)
      .def_readwrite("voxel_size", &ClusterParams::voxel_size)
      .def_readwrite("cluster_tolerance", &ClusterParams::cluster_tolerance)
      .def_readwrite("min_cluster_size", &ClusterParams::min_cluster_size)
      .def_readwrite("max_cluster_size", &ClusterParams::max_cluster_size)
      .def_readwrite("oriented_boxes", &ClusterParams::oriented_boxes)
      .def_readwrite("num_threads", &ClusterParams::num_threads)
      .def("__repr__", [](const ClusterParams& p) {
        return "ClusterParams(voxel_size=" + std::to_string(p.voxel_size) +
               ", cluster_tolerance=" + std::to_string(p.cluster_tolerance) +
               ", min_cluster_size=" + std::to_string(p.min_cluster_size) +
               ", max_cluster_size=" + std::to_string(p.max_cluster_size) +
               ", oriented_boxes=" + (p.oriented_boxes ? "True" : "False") +
               ", num_threads=" + std::to_string(p.num_threads) + ")";
      });
  py::class_<MergeParams>(m, "MergeParams", "Cross-frame association and C_conf settings.")
      .def(py::init([](double centroid_distance, double min_box_overlap, double box_padding, double n0) {
             MergeParams p{centroid_distance, min_box_overlap, box_padding, n0};
             validate(p);
             return p;
           }),
           py::arg("centroid_distance") = MergeParams{}.centroid_distance,
           py::arg("min_box_overlap") = MergeParams{}.min_box_overlap,
           py::arg("box_padding") = MergeParams{}.box_padding, py::arg("n0") = MergeParams{}.n0)
      .def_readwrite("centroid_distance", &MergeParams::centroid_distance)
      .def_readwrite("min_box_overlap", &MergeParams::min_box_overlap)
      .def_readwrite("box_padding", &MergeParams::box_padding)
      .def_readwrite("n0", &MergeParams::n0);
}

void bind_functions(py::module_& m) {
  m.def(
      "cluster_frame",
      [](const py::array& points, const py::array& labels, const py::array& scores,
         const ClusterParams& params) {
        const FrameArrays f = convert_frame(points, labels, scores);
        const auto inst = with_frame(
            f, [&](const auto& p, const auto& l, const auto& s) { return cluster_frame(p, l, s, params); });
        return instances_to_dict(inst);
      },
      py::arg("points"), py::arg("labels"), py::arg("scores"), py::arg("params") = ClusterParams{},
      "Cluster one labelled frame: dict of arrays (K instances; K = 0 for an empty cloud or one with\n"
      "only negative labels): category (K,) int32, centroid/box_min/box_max/obb_center/obb_extent (K, 3)\n"
      "float32, obb_yaw (K,), num_points (K,) int32 voxels, mean_score (K,).");
  m.def(
      "voxel_downsample",
      [](const py::array& points, const py::array& scores, float voxel_size) {
        FrameArrays f;
        f.points = convert_points(points);
        f.scores = convert_scores(scores, f.points.shape(0));
        f.labels = CArray<std::int32_t>(f.points.shape(0));  // unused by voxel_downsample
        Eigen::VectorXf vs;
        const PointsF v = with_frame(f, [&](const auto& p, const auto&, const auto& s) {
          return voxel_downsample(p, s, voxel_size, &vs);
        });
        auto out = vec3_array<float>(static_cast<std::size_t>(v.rows()));
        std::copy(v.data(), v.data() + v.size(), out.mutable_data());
        py::array_t<float> out_scores(vs.size());
        std::copy(vs.data(), vs.data() + vs.size(), out_scores.mutable_data());
        return py::make_tuple(out, out_scores);
      },
      py::arg("points"), py::arg("scores"), py::arg("voxel_size") = ClusterParams{}.voxel_size,
      "pcl::VoxelGrid of one cloud: ((M, 3) voxel centroids, (M,) mean scores).");
  m.def(
      "observation_confidence", &observation_confidence, py::arg("mean_score"), py::arg("n_obs"),
      py::arg("n0") = MergeParams{}.n0,
      "C_conf = mean_score * (1 - exp(-n_obs / n0)) in [0, 1) (0 for n_obs = 0); ValueError for mean_score\n"
      "outside [0, 1] or NaN, n_obs < 0, or n0 not finite and > 0.");
}

void bind_merger(py::module_& m) {
  py::class_<InstanceMerger>(m, "InstanceMerger", "Accumulates per-frame instances into anchors.")
      .def(py::init<const MergeParams&, const ClusterParams&>(), py::arg("merge") = MergeParams{},
           py::arg("cluster") = ClusterParams{})
      .def(
          "add_frame",
          [](InstanceMerger& self, const py::array& points, const py::array& labels,
             const py::array& scores) {
            const FrameArrays f = convert_frame(points, labels, scores);
            const auto ids = with_frame(
                f, [&](const auto& p, const auto& l, const auto& s) { return self.add_frame(p, l, s); });
            py::array_t<std::int32_t> out(static_cast<py::ssize_t>(ids.size()));
            std::copy(ids.begin(), ids.end(), out.mutable_data());
            return out;
          },
          py::arg("points"), py::arg("labels"), py::arg("scores"),
          "Cluster and merge one frame; returns the anchor id of each of its instances (int32).\n"
          "Runs without the GIL: do not call it on the same merger from two threads at once.")
      .def("anchors", &anchors_to_dict,
           "Dict of arrays over anchors: id, category, confidence (C_conf), centroid/box_min/box_max (K, 3)\n"
           "float64, num_points, n_obs, mean_score, max_score.")
      .def_property_readonly("num_frames", &InstanceMerger::num_frames)
      .def_property_readonly("merge_params", &InstanceMerger::merge_params)
      .def_property_readonly("cluster_params", &InstanceMerger::cluster_params)
      .def("__len__", [](const InstanceMerger& self) { return self.anchors().size(); });
}

}  // namespace

void init_scene_graph(py::module_& m) {
  bind_params(m);
  bind_functions(m);
  bind_merger(m);
}
