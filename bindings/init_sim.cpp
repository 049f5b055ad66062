// igv._core.sim: the box-world camera and line of sight.
// Conversion and forwarding only; the logic lives in cpp/igv/sim/.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "igv/sim/box_camera.hpp"
#include "igv/sim/box_world.hpp"
#include "igv/sim/frame_rgb.hpp"
#include "igv/sim/frame_stats.hpp"
#include "numpy_checks.hpp"

namespace py = pybind11;
using igv::bindings::ArrayArg;
using igv::bindings::CArray;
using igv::bindings::owned_array;
using igv::bindings::require_shape;
using igv::bindings::to_array;
using igv::mapping::CameraPose;
using igv::sim::BoxCamera;
using igv::sim::BoxWorld;

namespace {

CameraPose to_pose(const ArrayArg<double>& arg) {
  const CArray<double> a = to_array(arg, "camera_pose");
  require_shape(a, "camera_pose", {5}, "(5,) float64 (x, y, z, yaw, pitch)");
  const double* p = a.data();
  CameraPose pose{p[0], p[1], p[2], p[3], p[4]};
  pose.validate();
  return pose;
}

Eigen::Vector3d to_point(const ArrayArg<double>& arg, const char* name) {
  const CArray<double> a = to_array(arg, name);
  require_shape(a, name, {3}, "(3,) float64 (x, y, z)");
  return {a.data()[0], a.data()[1], a.data()[2]};
}

// An output buffer must already be C-contiguous, writeable, (H, W) and of the exact dtype: a converted
// copy would silently swallow the render.
template <typename T>
T* output_buffer(py::array& a, const char* name, const char* dtype, py::ssize_t h, py::ssize_t w) {
  if (!py::isinstance<py::array_t<T>>(a) || !(a.flags() & py::array::c_style) || !a.writeable()) {
    throw std::invalid_argument(std::string(name) + " must be a writeable C-contiguous " + dtype + " array");
  }
  require_shape(a, name, {h, w}, "(H, W) like depth");
  return static_cast<T*>(a.mutable_data());
}

BoxWorld make_world(const ArrayArg<double>& boxes_arg, const ArrayArg<int>& instance_ids_arg,
                    const ArrayArg<int>& category_ids_arg, double cell_size) {
  const CArray<double> boxes = to_array(boxes_arg, "boxes");
  const CArray<int> instance_ids = to_array(instance_ids_arg, "instance_ids");
  const CArray<int> category_ids = to_array(category_ids_arg, "category_ids");
  require_shape(boxes, "boxes", {-1, 7}, "(N, 7) float64 [cx, cy, cz, sx, sy, sz, yaw]");
  require_shape(instance_ids, "instance_ids", {-1}, "(N,) int32");
  require_shape(category_ids, "category_ids", {-1}, "(N,) int32");
  std::vector<igv::sim::BoxSpec> specs(static_cast<std::size_t>(boxes.shape(0)));
  auto b = boxes.unchecked<2>();
  for (py::ssize_t i = 0; i < boxes.shape(0); ++i)
    for (int k = 0; k < 7; ++k) specs[i][k] = b(i, k);
  std::vector<int> inst(instance_ids.data(), instance_ids.data() + instance_ids.size());
  std::vector<int> cat(category_ids.data(), category_ids.data() + category_ids.size());
  return BoxWorld(specs, std::move(inst), std::move(cat), cell_size);
}

py::tuple render(const BoxWorld& world, const ArrayArg<double>& camera_pose, int width, int height,
                 double hfov, double min_depth, double max_depth, bool accelerated) {
  const CameraPose pose = to_pose(camera_pose);
  const BoxCamera camera(width, height, hfov, {min_depth, max_depth});
  py::array_t<float> depth({height, width});
  py::array_t<std::int32_t> instance({height, width});
  py::array_t<std::int32_t> category({height, width});
  const igv::sim::FrameBuffers out{depth.mutable_data(), instance.mutable_data(), category.mutable_data()};
  {
    py::gil_scoped_release release;
    camera.render(world, pose, out, accelerated);
  }
  return py::make_tuple(depth, instance, category);
}

void render_into(const BoxWorld& world, const ArrayArg<double>& camera_pose, double hfov, double min_depth,
                 double max_depth, py::array depth, py::array instance, py::array category,
                 bool accelerated) {
  const CameraPose pose = to_pose(camera_pose);
  require_shape(depth, "depth", {-1, -1}, "(H, W) float32");
  const py::ssize_t h = depth.shape(0), w = depth.shape(1);
  const igv::sim::FrameBuffers out{output_buffer<float>(depth, "depth", "float32", h, w),
                                   output_buffer<std::int32_t>(instance, "instance", "int32", h, w),
                                   output_buffer<std::int32_t>(category, "category", "int32", h, w)};
  const BoxCamera camera(static_cast<int>(w), static_cast<int>(h), hfov, {min_depth, max_depth});
  py::gil_scoped_release release;
  camera.render(world, pose, out, accelerated);
}

py::tuple raycast(const BoxWorld& world, const ArrayArg<double>& origins_arg,
                  const ArrayArg<double>& directions_arg, double t_max, bool accelerated) {
  const CArray<double> origins = to_array(origins_arg, "origins");
  const CArray<double> directions = to_array(directions_arg, "directions");
  require_shape(origins, "origins", {-1, 3}, "(N, 3) float64");
  require_shape(directions, "directions", {origins.shape(0), 3}, "(N, 3) float64 like origins");
  if (!(t_max >= 0.0)) throw std::invalid_argument("t_max must be >= 0, got " + std::to_string(t_max));
  const auto n = static_cast<std::size_t>(origins.shape(0));
  std::vector<double> t(n);
  std::vector<std::int32_t> box(n);
  {
    py::gil_scoped_release release;
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> o(origins.data(), n, 3);
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> d(directions.data(), n,
                                                                                        3);
    for (std::size_t i = 0; i < n; ++i) {
      const auto hit = world.raycast(o.row(i).transpose(), d.row(i).transpose(), t_max, accelerated);
      t[i] = hit.t;
      box[i] = hit.box;
    }
  }
  const auto sn = static_cast<py::ssize_t>(n);
  return py::make_tuple(owned_array(std::move(t), {sn}), owned_array(std::move(box), {sn}));
}

py::array_t<bool> line_of_sight_many(const BoxWorld& world, const ArrayArg<double>& a_arg,
                                     const ArrayArg<double>& b_arg,
                                     const std::optional<ArrayArg<int>>& ignore_arg) {
  const CArray<double> a = to_array(a_arg, "a"), b = to_array(b_arg, "b");
  std::optional<CArray<int>> ignore_instances;
  if (ignore_arg) ignore_instances = to_array(*ignore_arg, "ignore_instances");
  require_shape(a, "a", {-1, 3}, "(N, 3) float64");
  require_shape(b, "b", {a.shape(0), 3}, "(N, 3) float64 like a");
  if (ignore_instances)
    require_shape(*ignore_instances, "ignore_instances", {a.shape(0)}, "(N,) int32 like a");
  const auto n = static_cast<std::size_t>(a.shape(0));
  py::array_t<bool> out(static_cast<py::ssize_t>(n));
  bool* o = out.mutable_data();
  const int* ignore = ignore_instances ? ignore_instances->data() : nullptr;
  py::gil_scoped_release release;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d pa(a.data() + 3 * i), pb(b.data() + 3 * i);
    o[i] = world.line_of_sight(pa, pb, ignore ? ignore[i] : -1);
  }
  return out;
}

py::tuple instance_stats(const ArrayArg<std::int32_t>& instance_arg,
                         const ArrayArg<std::int32_t>& category_arg, const ArrayArg<float>& depth_arg) {
  const CArray<std::int32_t> instance = to_array(instance_arg, "instance");
  const CArray<std::int32_t> category = to_array(category_arg, "category");
  const CArray<float> depth = to_array(depth_arg, "depth");
  require_shape(instance, "instance", {-1, -1}, "(H, W) int32");
  require_shape(category, "category", {instance.shape(0), instance.shape(1)}, "(H, W) int32 like instance");
  require_shape(depth, "depth", {instance.shape(0), instance.shape(1)}, "(H, W) float32 like instance");
  igv::sim::InstanceStats s;
  {
    py::gil_scoped_release release;
    s = igv::sim::instance_stats(instance.data(), category.data(), depth.data(),
                                 static_cast<std::size_t>(instance.size()));
  }
  const auto k = static_cast<py::ssize_t>(s.ids.size());
  return py::make_tuple(owned_array(std::move(s.ids), {k}), owned_array(std::move(s.categories), {k}),
                        owned_array(std::move(s.pixels), {k}), owned_array(std::move(s.median_depth), {k}));
}

py::array_t<std::uint8_t> shade_by_category(const ArrayArg<std::int32_t>& category_arg,
                                            const ArrayArg<float>& depth_arg,
                                            const ArrayArg<float>& table_arg, double max_depth) {
  const CArray<std::int32_t> category = to_array(category_arg, "category");
  const CArray<float> depth = to_array(depth_arg, "depth");
  const CArray<float> table = to_array(table_arg, "table");
  require_shape(category, "category", {-1, -1}, "(H, W) int32");
  require_shape(depth, "depth", {category.shape(0), category.shape(1)}, "(H, W) float32 like category");
  require_shape(table, "table", {-1, 3}, "(K + 1, 3) float32: K category colours, then the background");
  if (table.shape(0) < 1) throw std::invalid_argument("table needs at least the background row");
  py::array_t<std::uint8_t> rgb({category.shape(0), category.shape(1), py::ssize_t{3}});
  std::uint8_t* out = rgb.mutable_data();
  {
    py::gil_scoped_release release;
    igv::sim::shade_by_category(category.data(), depth.data(), static_cast<std::size_t>(category.size()),
                                table.data(), static_cast<std::int32_t>(table.shape(0) - 1), max_depth, out);
  }
  return rgb;
}

void bind_world(py::module_& m) {
  py::class_<BoxWorld>(m, "BoxWorld",
                       "Oriented boxes (z-up world, floor z = 0) with a 2D grid for fast ray casting.")
      .def(py::init(&make_world), py::arg("boxes"), py::arg("instance_ids"), py::arg("category_ids"),
           py::arg("cell_size") = 0.0,
           "boxes: (N, 7) [cx, cy, cz, sx, sy, sz, yaw] (centre, full extents, yaw about +z in radians); "
           "cell_size <= 0 chooses the acceleration grid's cell size automatically. |centre| and sizes "
           "<= 1e5 m, |yaw| <= 1e3 rad (ValueError naming boxes[i].field otherwise).")
      .def("__len__", &BoxWorld::size)
      .def_property_readonly("boxes",
                             [](const BoxWorld& w) {
                               std::vector<double> flat;
                               for (const auto& s : w.specs()) flat.insert(flat.end(), s.begin(), s.end());
                               return owned_array(std::move(flat), {static_cast<py::ssize_t>(w.size()), 7});
                             })
      .def_property_readonly("instance_ids",
                             [](const BoxWorld& w) {
                               return owned_array(std::vector<int>(w.instance_ids()),
                                                  {static_cast<py::ssize_t>(w.size())});
                             })
      .def_property_readonly("category_ids",
                             [](const BoxWorld& w) {
                               return owned_array(std::vector<int>(w.category_ids()),
                                                  {static_cast<py::ssize_t>(w.size())});
                             })
      .def_property_readonly("cell_size", &BoxWorld::cell_size)
      .def_property_readonly(
          "grid_shape", [](const BoxWorld& w) { return py::make_tuple(w.grid_height(), w.grid_width()); })
      .def("render", &render, py::arg("camera_pose"), py::arg("width"), py::arg("height"), py::arg("hfov"),
           py::arg("min_depth"), py::arg("max_depth"), py::arg("accelerated") = true,
           "camera_pose (x, y, z, yaw, pitch) -> (depth float32 (H, W) z-buffer metres, NaN = no return; "
           "instance int32 (H, W), -1 = none; category int32 (H, W), -1 = none).")
      .def("render_into", &render_into, py::arg("camera_pose"), py::arg("hfov"), py::arg("min_depth"),
           py::arg("max_depth"), py::arg("depth"), py::arg("instance"), py::arg("category"),
           py::arg("accelerated") = true,
           "Like render, writing into preallocated C-contiguous (H, W) float32/int32/int32 arrays.")
      .def("raycast", &raycast, py::arg("origins"), py::arg("directions"), py::arg("t_max"),
           py::arg("accelerated") = true,
           "(N, 3) origins and directions -> (t float64 (N,), box index int32 (N,)); t = inf, box = -1 "
           "when nothing is hit in [0, t_max).")
      .def(
          "line_of_sight",
          [](const BoxWorld& w, const ArrayArg<double>& a, const ArrayArg<double>& b, int ignore_instance) {
            return w.line_of_sight(to_point(a, "a"), to_point(b, "b"), ignore_instance);
          },
          py::arg("a"), py::arg("b"), py::arg("ignore_instance") = -1,
          "True when no box (except instance ignore_instance) has interior points on segment a-b.")
      .def("line_of_sight_many", &line_of_sight_many, py::arg("a"), py::arg("b"),
           py::arg("ignore_instances") = py::none(),
           "Batched line_of_sight: (N, 3), (N, 3), (N,) -> bool (N,).");
}

}  // namespace

void init_sim(py::module_& m) {
  bind_world(m);
  m.def("instance_stats", &instance_stats, py::arg("instance"), py::arg("category"), py::arg("depth"),
        "(H, W) instance int32 (-1 = none), category int32, depth float32 -> (ids int32 (K,) ascending, "
        "category at each id's first pixel int32 (K,), pixel counts int64 (K,), median finite depth "
        "float32 (K,), NaN when none), one entry per id >= 0 present.");
  m.def("shade_by_category", &shade_by_category, py::arg("category"), py::arg("depth"), py::arg("table"),
        py::arg("max_depth"),
        "(H, W) category int32 and depth float32, a (K + 1, 3) float32 colour table (background last) -> "
        "(H, W, 3) uint8: each pixel its category's colour times 1 - 0.6 * clip(depth, 0, max_depth) / "
        "max_depth; background colour where the category is < 0 or the depth is not finite.");
}
