#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "igv/mapping/explored_mask.hpp"
#include "igv/mapping/grid2d.hpp"
#include "igv/mapping/info_gain_map.hpp"
#include "igv/mapping/occupancy_map.hpp"
#include "igv/mapping/visible_wedge.hpp"
#include "igv/mapping/vlm_score_map.hpp"
#include "numpy_checks.hpp"

namespace py = pybind11;
using igv::bindings::ArrayArg;
using igv::bindings::CArray;
using igv::bindings::owned_array;
using igv::bindings::require_shape;
using igv::bindings::to_array;
using igv::mapping::CameraPose;
using igv::mapping::DepthView;
using igv::mapping::ExploredMask;
using igv::mapping::GaussianAnchor;
using igv::mapping::Grid2D;
using igv::mapping::InfoGainMap;
using igv::mapping::VlmScoreMap;
using igv::mapping::WedgeOptions;

namespace {

void bind_grid(py::module_& m) {
  py::class_<Grid2D>(m, "Grid2D", "Geometry shared by all 2D layers: cell (row, col) <-> world (x, y).")
      .def(py::init<double, double, double, int, int>(), py::arg("origin_x"), py::arg("origin_y"),
           py::arg("resolution"), py::arg("width"), py::arg("height"))
      .def_static("covering", &Grid2D::covering, py::arg("x_min"), py::arg("y_min"), py::arg("size_x"),
                  py::arg("size_y"), py::arg("resolution") = 0.05)
      .def_property_readonly("origin_x", &Grid2D::origin_x)
      .def_property_readonly("origin_y", &Grid2D::origin_y)
      .def_property_readonly("resolution", &Grid2D::resolution)
      .def_property_readonly("width", &Grid2D::width)
      .def_property_readonly("height", &Grid2D::height)
      .def_property_readonly("shape", [](const Grid2D& g) { return py::make_tuple(g.height(), g.width()); })
      .def(
          "world_to_cell",
          [](const Grid2D& g, const ArrayArg<double>& points) {
            const CArray<double> xy = to_array(points, "points");
            require_shape(xy, "points", {-1, 2}, "(N, 2) float64 world coordinates");
            auto in = xy.unchecked<2>();
            py::array_t<int> out({xy.shape(0), py::ssize_t{2}});
            auto o = out.mutable_unchecked<2>();
            for (py::ssize_t i = 0; i < xy.shape(0); ++i) {
              const auto c = g.world_to_cell(in(i, 0), in(i, 1));
              o(i, 0) = c.row;
              o(i, 1) = c.col;
            }
            return out;
          },
          py::arg("points"), "(N, 2) world (x, y) -> (N, 2) int (row, col); may lie outside the grid.")
      .def(
          "cell_to_world",
          [](const Grid2D& g, const ArrayArg<int>& cells) {
            const CArray<int> rc = to_array(cells, "cells");
            require_shape(rc, "cells", {-1, 2}, "(N, 2) int (row, col)");
            auto in = rc.unchecked<2>();
            py::array_t<double> out({rc.shape(0), py::ssize_t{2}});
            auto o = out.mutable_unchecked<2>();
            for (py::ssize_t i = 0; i < rc.shape(0); ++i) {
              const auto p = g.cell_center(in(i, 0), in(i, 1));
              o(i, 0) = p.x();
              o(i, 1) = p.y();
            }
            return out;
          },
          py::arg("cells"), "(N, 2) int (row, col) -> (N, 2) world cell centres.")
      .def("contains_world", &Grid2D::contains_world, py::arg("x"), py::arg("y"))
      .def("__eq__", &Grid2D::operator==)
      .def("__repr__", [](const Grid2D& g) {
        return "Grid2D(origin=(" + std::to_string(g.origin_x()) + ", " + std::to_string(g.origin_y()) +
               "), resolution=" + std::to_string(g.resolution()) + ", width=" + std::to_string(g.width()) +
               ", height=" + std::to_string(g.height()) + ")";
      });
}

// ---- Map layers: ExploredMask, VlmScoreMap, InfoGainMap (the shared VisibleWedge inside) ----

// A camera pose given as (x, y, z, yaw) or (x, y, z, yaw, pitch); non-finite values are rejected in C++.
CameraPose layer_pose(const ArrayArg<double>& pose_arg) {
  const CArray<double> pose = to_array(pose_arg, "pose");
  if (pose.ndim() != 1 || (pose.shape(0) != 4 && pose.shape(0) != 5)) {
    throw std::invalid_argument("pose must be (4,) or (5,) float64 (x, y, z, yaw[, pitch]), got shape " +
                                igv::bindings::shape_string(pose));
  }
  const double* p = pose.data();
  CameraPose out{p[0], p[1], p[2], p[3], pose.shape(0) == 5 ? p[4] : 0.0};
  out.validate();
  return out;
}

DepthView layer_depth(const CArray<float>& depth) {
  require_shape(depth, "depth", {-1, -1}, "(H, W) float32 metres");
  if (depth.shape(0) == 0 || depth.shape(1) == 0) {
    throw std::invalid_argument("depth must be a non-empty (H, W) float32 image, got shape " +
                                igv::bindings::shape_string(depth));
  }
  return DepthView{depth.data(), static_cast<int>(depth.shape(0)), static_cast<int>(depth.shape(1))};
}

// A depth frame for the layers: floating point metres only (an integer image such as uint16 millimetres
// would be off by 1000x after a silent cast), converted to C-contiguous float32; a finite float64 depth
// beyond float32's range is refused (naming the pixel) instead of becoming +inf.
CArray<float> layer_metric_depth(const py::array& depth) {
  igv::bindings::require_kind(depth, "depth", "f", "(H, W) float32 metres");
  return to_array<float>(depth, "depth");
}

WedgeOptions layer_wedge_options(double z_min, double z_max, double empty_column_range) {
  return WedgeOptions{z_min, z_max, empty_column_range};
}

// A read-only (height, width) numpy view of memory owned by `owner` (kept alive as the array's base).
template <typename T>
py::array readonly_grid_view(const py::object& owner, const T* data, const Grid2D& grid) {
  py::array view(py::dtype::of<T>(), {grid.height(), grid.width()},
                 {static_cast<py::ssize_t>(sizeof(T)) * grid.width(), static_cast<py::ssize_t>(sizeof(T))},
                 data, owner);
  view.attr("flags").attr("writeable") = false;
  return view;
}

// A bound method returning a zero-copy read-only view of one of the owner's (H, W) layers.
template <typename Owner, typename T>
auto grid_view_of(const T* (Owner::*data)() const) {
  return [data](py::object self) {
    const auto& owner = self.cast<const Owner&>();
    return readonly_grid_view(self, (owner.*data)(), owner.grid());
  };
}

const double* points_xy(const CArray<double>& points) {
  require_shape(points, "points", {-1, 2}, "(N, 2) float64 world (x, y)");
  return points.data();
}

void bind_explored_mask(py::module_& m) {
  py::class_<ExploredMask>(m, "ExploredMask",
                           "M_exp (eq. 10): cells seen inside the FOV, unoccluded, within explore_range.")
      .def(py::init(
               [](const Grid2D& grid, double explore_range, double z_min, double z_max, double empty_range) {
                 return ExploredMask(grid, explore_range, layer_wedge_options(z_min, z_max, empty_range));
               }),
           py::arg("grid"), py::arg("explore_range") = 3.0, py::arg("obstacle_z_min") = 0.1,
           py::arg("obstacle_z_max") = 2.0,
           py::arg("empty_column_range") = std::numeric_limits<double>::infinity())
      .def_property_readonly("grid", &ExploredMask::grid)
      .def_property_readonly("explore_range", &ExploredMask::explore_range)
      .def(
          "update",
          [](ExploredMask& self, const py::array& depth, const ArrayArg<double>& pose, double hfov) {
            const CArray<float> metres = layer_metric_depth(depth);
            const DepthView view = layer_depth(metres);
            const CameraPose camera = layer_pose(pose);
            py::gil_scoped_release release;
            return self.update(view, camera, hfov);
          },
          py::arg("depth"), py::arg("pose"), py::arg("hfov"),
          "Marks the cells visible in this (H, W) float32 depth frame; returns how many were new.")
      .def(
          "contains",
          [](const ExploredMask& self, const ArrayArg<double>& points_arg) {
            const CArray<double> points = to_array(points_arg, "points");
            const double* xy = points_xy(points);
            const auto n = static_cast<std::size_t>(points.shape(0));
            py::array_t<bool> out(points.shape(0));
            bool* o = out.mutable_data();
            {
              py::gil_scoped_release release;
              for (std::size_t i = 0; i < n; ++i) o[i] = self.contains_world(xy[2 * i], xy[2 * i + 1]);
            }
            return out;
          },
          py::arg("points"),
          "(N, 2) world points -> (N,) bool; points outside the grid or non-finite are False.")
      .def("mask", grid_view_of(&ExploredMask::data), "Zero-copy read-only (H, W) uint8 view, 1 = explored.")
      .def("explored_count", &ExploredMask::explored_count)
      .def("clear", &ExploredMask::clear);
}

void bind_vlm_score_map(py::module_& m) {
  py::class_<VlmScoreMap>(m, "VlmScoreMap",
                          "VLM score map (eqs. 7-9): per-cell confidence C_t and score V_t.")
      .def(py::init([](const Grid2D& grid, double z_min, double z_max, double empty_range) {
             return VlmScoreMap(grid, layer_wedge_options(z_min, z_max, empty_range));
           }),
           py::arg("grid"), py::arg("obstacle_z_min") = 0.1, py::arg("obstacle_z_max") = 2.0,
           py::arg("empty_column_range") = std::numeric_limits<double>::infinity())
      .def_property_readonly("grid", &VlmScoreMap::grid)
      .def(
          "update",
          [](VlmScoreMap& self, const ArrayArg<double>& pose, const py::array& depth, double v_obs,
             double hfov, double max_range) {
            const CArray<float> metres = layer_metric_depth(depth);
            const DepthView view = layer_depth(metres);
            const CameraPose camera = layer_pose(pose);
            py::gil_scoped_release release;
            return self.update(camera, view, v_obs, hfov, max_range);
          },
          py::arg("pose"), py::arg("depth"), py::arg("v_obs"), py::arg("hfov"), py::arg("max_range"),
          "Fuses v_obs (finite, |v_obs| <= 1e6) into the visible wedge up to max_range (eqs. 8-9); returns "
          "the number of cells changed.")
      .def("confidence", grid_view_of(&VlmScoreMap::confidence_data),
           "Zero-copy read-only (H, W) float32 view of C_t.")
      .def("value", grid_view_of(&VlmScoreMap::value_data), "Zero-copy read-only (H, W) float32 view of V_t.")
      .def("clear", &VlmScoreMap::clear);
}

std::vector<GaussianAnchor> anchors_from(const ArrayArg<double>& mu_arg, const ArrayArg<double>& sigma_arg,
                                         const ArrayArg<double>& phi_arg) {
  const CArray<double> mu = to_array(mu_arg, "mu"), sigma = to_array(sigma_arg, "sigma"),
                       phi = to_array(phi_arg, "phi");
  require_shape(mu, "mu", {-1, 2}, "(K, 2) float64 anchor means");
  const py::ssize_t k = mu.shape(0);
  const std::string k_text = std::to_string(k);
  if (sigma.ndim() != 3 || sigma.shape(0) != k || sigma.shape(1) != 2 || sigma.shape(2) != 2) {
    throw std::invalid_argument("sigma must be (K, 2, 2) float64 with K = " + k_text +
                                " from mu, got shape " + igv::bindings::shape_string(sigma));
  }
  if (phi.ndim() != 1 || phi.shape(0) != k) {
    throw std::invalid_argument("phi must be (K,) float64 with K = " + k_text + " from mu, got shape " +
                                igv::bindings::shape_string(phi));
  }
  std::vector<GaussianAnchor> anchors(static_cast<std::size_t>(k));
  const double *m = mu.data(), *s = sigma.data(), *w = phi.data();
  for (py::ssize_t i = 0; i < k; ++i) {
    anchors[i].mean = {m[2 * i], m[2 * i + 1]};
    anchors[i].covariance << s[4 * i], s[4 * i + 1], s[4 * i + 2], s[4 * i + 3];
    anchors[i].weight = w[i];
  }
  return anchors;
}

void bind_info_gain_map(py::module_& m) {
  py::class_<InfoGainMap>(m, "InfoGainMap",
                          "IGM (eqs. 3-5, 11-12): GMM mass per cell, entropy, and E/S disc queries.")
      .def(py::init<const Grid2D&, double, int>(), py::arg("grid"), py::arg("truncation_sigmas") = 4.0,
           py::arg("mode_smoothing_cells") = 1)
      .def_property_readonly("grid", &InfoGainMap::grid)
      .def_property_readonly("truncation_sigmas", &InfoGainMap::truncation_sigmas)
      .def_property_readonly("has_anchors", &InfoGainMap::has_anchors)
      .def(
          "set_anchors",
          [](InfoGainMap& self, const ArrayArg<double>& mu, const ArrayArg<double>& sigma,
             const ArrayArg<double>& phi) {
            const auto anchors = anchors_from(mu, sigma, phi);
            py::gil_scoped_release release;
            self.set_anchors(anchors);
          },
          py::arg("mu"), py::arg("sigma"), py::arg("phi"),
          "mu (K, 2), sigma (K, 2, 2) SPD, phi (K,) >= 0 not all zero: rebuilds mass and entropy (eq. 3).")
      .def("set_uniform", &InfoGainMap::set_uniform,
           "Uniform prior (no anchors): mass 1/N per cell, entropy -(1/N) log2(1/N); has_anchors -> False.")
      .def(
          "refresh",
          [](InfoGainMap& self, const ExploredMask& explored, const VlmScoreMap& vlm) {
            py::gil_scoped_release release;
            self.refresh(explored, vlm);
          },
          py::arg("explored_mask"), py::arg("vlm_map"),
          "Copies M_exp and V_t (same grid) and rebuilds the query sums and the best unexplored mode.")
      .def(
          "query",
          [](const InfoGainMap& self, const ArrayArg<double>& points_arg, double radius) {
            const CArray<double> points = to_array(points_arg, "points");
            const double* xy = points_xy(points);
            const auto n = static_cast<std::size_t>(points.shape(0));
            py::array_t<double> entropy_gain(points.shape(0)), semantic_gain(points.shape(0));
            double *e = entropy_gain.mutable_data(), *s = semantic_gain.mutable_data();
            {
              py::gil_scoped_release release;
              self.query(xy, n, radius, e, s);
            }
            return py::make_tuple(entropy_gain, semantic_gain);
          },
          py::arg("points"), py::arg("radius"),
          "(N, 2) points, disc radius (m) -> (E, S), each (N,) float64 (eqs. 11-12).")
      .def(
          "best_unexplored_mode",
          [](const InfoGainMap& self) -> py::object {
            const auto mode = self.best_unexplored_mode();
            if (!mode) return py::none();
            return py::make_tuple(mode->x(), mode->y());
          },
          "(x, y) of the unexplored cell with the most nearby unexplored mass, or None when there is none.")
      .def("unexplored_mass", &InfoGainMap::unexplored_mass)
      .def("mass", grid_view_of(&InfoGainMap::mass_data),
           "Zero-copy read-only (H, W) float64 view of the probability mass per cell (sums to 1).")
      .def("entropy", grid_view_of(&InfoGainMap::entropy_data),
           "Zero-copy read-only (H, W) float64 view of -P log2 P.");
}

void bind_layers(py::module_& m) {
  bind_explored_mask(m);
  bind_vlm_score_map(m);
  bind_info_gain_map(m);
}

// ---- OccupancyMap (OctoMap occupancy, its 2D projection, navigable mask, frontiers) ----

// File errors (std::runtime_error from the core) surface as OSError, not a generic RuntimeError.
template <typename F>
void as_os_error(F&& io) {
  try {
    io();
  } catch (const std::invalid_argument&) {
    throw;
  } catch (const std::runtime_error& e) {
    PyErr_SetString(PyExc_OSError, e.what());
    throw py::error_already_set();
  }
}

void bind_occupancy(py::module_& m) {
  using igv::mapping::InsertStats;
  using igv::mapping::OccupancyMap;
  py::class_<InsertStats>(m, "OccupancyInsertStats", "Pixel counts of one OccupancyMap.insert_depth call.")
      .def_readonly("hits", &InsertStats::hits)
      .def_readonly("truncated", &InsertStats::truncated)
      .def_readonly("no_return", &InsertStats::no_return)
      .def_readonly("invalid", &InsertStats::invalid)
      .def("__repr__", [](const InsertStats& s) {
        return "OccupancyInsertStats(hits=" + std::to_string(s.hits) +
               ", truncated=" + std::to_string(s.truncated) + ", no_return=" + std::to_string(s.no_return) +
               ", invalid=" + std::to_string(s.invalid) + ")";
      });

  const double z_lo = igv::mapping::kDefaultBandMin, z_hi = igv::mapping::kDefaultBandMax;
  py::class_<OccupancyMap> occupancy(
      m, "OccupancyMap", "OctoMap occupancy from depth frames, projected over a height band onto a Grid2D.");
  occupancy.attr("DEFAULT_BAND") = py::make_tuple(z_lo, z_hi);
  occupancy
      .def(py::init<const Grid2D&, double>(), py::arg("grid"), py::arg("octree_resolution") = 0.1,
           "octree_resolution (m) in [0.01, 1] (ValueError otherwise); the grid must lie in the octree's key "
           "range, +-32768 * octree_resolution m.")
      .def_property_readonly("grid", &OccupancyMap::grid)
      .def_property_readonly("octree_resolution", &OccupancyMap::octree_resolution)
      .def_property_readonly("num_nodes", [](const OccupancyMap& self) { return self.octree().size(); })
      .def(
          "insert_depth",
          [](OccupancyMap& self, const py::array& depth, const ArrayArg<double>& pose, double hfov,
             double max_range, double min_range, bool clear_no_return) {
            const CArray<float> metres = layer_metric_depth(depth);
            const DepthView view = layer_depth(metres);
            const CameraPose camera = layer_pose(pose);
            py::gil_scoped_release release;
            return self.insert_depth(view, camera, {hfov, max_range, min_range, clear_no_return});
          },
          py::arg("depth"), py::arg("pose"), py::arg("hfov"), py::arg("max_range"),
          py::arg("min_range") = 0.0, py::arg("clear_no_return") = false,
          "Inserts an (H, W) float depth frame (z-buffer metres) seen from pose (x, y, z, yaw[, pitch]); "
          "ValueError, inserting nothing, when origin +- max_range leaves the octree key range.")
      .def(
          "project",
          [](OccupancyMap& self, double z_min, double z_max) {
            const std::vector<std::int8_t>* grid_values = nullptr;
            {
              py::gil_scoped_release release;
              grid_values = &self.project(z_min, z_max);
            }
            py::array_t<std::int8_t> out({self.grid().height(), self.grid().width()});
            std::copy(grid_values->begin(), grid_values->end(), out.mutable_data());
            return out;
          },
          py::arg("z_min") = z_lo, py::arg("z_max") = z_hi,
          "(H, W) int8 copy of the projection: -1 unknown, 0 free, 1 occupied (incrementally updated).")
      .def(
          "project_full",
          [](const OccupancyMap& self, double z_min, double z_max) {
            std::vector<std::int8_t> values;
            {
              py::gil_scoped_release release;
              values = self.project_full(z_min, z_max);
            }
            return owned_array(std::move(values), {self.grid().height(), self.grid().width()});
          },
          py::arg("z_min") = z_lo, py::arg("z_max") = z_hi,
          "The same projection recomputed from the whole octree (reference for project()).")
      .def(
          "navigable",
          [](OccupancyMap& self, double robot_radius, double z_min, double z_max) {
            std::vector<std::uint8_t> values;
            {
              py::gil_scoped_release release;
              values = self.navigable(robot_radius, z_min, z_max);
            }
            return owned_array(std::move(values), {self.grid().height(), self.grid().width()});
          },
          py::arg("robot_radius"), py::arg("z_min") = z_lo, py::arg("z_max") = z_hi,
          "(H, W) uint8: free cells farther than robot_radius from every occupied cell; unknown is not "
          "navigable.")
      .def(
          "frontier_mask",
          [](OccupancyMap& self, double z_min, double z_max) {
            std::vector<std::uint8_t> values;
            {
              py::gil_scoped_release release;
              values = self.frontier_mask(z_min, z_max);
            }
            return owned_array(std::move(values), {self.grid().height(), self.grid().width()});
          },
          py::arg("z_min") = z_lo, py::arg("z_max") = z_hi,
          "(H, W) uint8: free cells with an unknown 4-neighbour.")
      .def(
          "frontiers",
          [](OccupancyMap& self, double z_min, double z_max) {
            std::vector<igv::mapping::Cell> cells;
            {
              py::gil_scoped_release release;
              cells = self.frontiers(z_min, z_max);
            }
            std::vector<std::int32_t> rc;
            rc.reserve(2 * cells.size());
            for (const auto& c : cells) {
              rc.push_back(c.row);
              rc.push_back(c.col);
            }
            return owned_array(std::move(rc), {static_cast<py::ssize_t>(cells.size()), 2});
          },
          py::arg("z_min") = z_lo, py::arg("z_max") = z_hi,
          "(N, 2) int32 (row, col) frontier cells, row-major.")
      .def(
          "save",
          [](const OccupancyMap& self, const std::filesystem::path& path) {
            as_os_error([&] { self.save(path.string()); });
          },
          py::arg("path"), "Writes the octree as an OctoMap .bt file (OSError when it cannot be written).")
      .def(
          "load",
          [](OccupancyMap& self, const std::filesystem::path& path) {
            as_os_error([&] { self.load(path.string()); });
          },
          py::arg("path"),
          "Replaces the octree by a .bt file's (OSError when unreadable, ValueError when not a valid .bt).");
}

}  // namespace

void init_mapping(py::module_& m) {
  bind_grid(m);
  bind_layers(m);
  bind_occupancy(m);
}
