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
#include "igv/mapping/navigable_map.hpp"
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
using igv::mapping::CellBox;
using igv::mapping::DepthView;
using igv::mapping::ExploredMask;
using igv::mapping::GaussianAnchor;
using igv::mapping::Grid2D;
using igv::mapping::InfoGainMap;
using igv::mapping::VisibleWedge;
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

// ---- Map layers: VisibleWedge, ExploredMask, VlmScoreMap, InfoGainMap ----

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

// Visibility model by name: "rays" (the default: cells the camera's rays reach) or "sector" (the previous
// model, kept for the prior-building tour); empty_column_range applies to "sector" only.
WedgeOptions layer_wedge_options(double z_min, double z_max, const std::string& visibility = "rays",
                                 double empty_column_range = std::numeric_limits<double>::infinity(),
                                 double probe_height = 0.0) {
  WedgeOptions options{z_min, z_max};
  options.probe_height = probe_height;
  if (visibility == "sector") {
    options.visibility = igv::mapping::Visibility::Sector;
  } else if (visibility != "rays") {
    throw std::invalid_argument("visibility must be 'rays' or 'sector', got '" + visibility + "'");
  }
  options.empty_column_range = empty_column_range;
  options.validate();
  return options;
}

py::tuple box_tuple(const CellBox& box) {
  return py::make_tuple(box.row_min, box.row_max, box.col_min, box.col_max);
}

CellBox box_from(const py::sequence& window) {
  if (py::len(window) != 4) {
    throw std::invalid_argument("window must be (row_min, row_max, col_min, col_max), got " +
                                std::to_string(py::len(window)) + " values");
  }
  return CellBox{window[0].cast<int>(), window[1].cast<int>(), window[2].cast<int>(), window[3].cast<int>()};
}

// A (height, width) numpy view of memory owned by `owner` (kept alive as the array's base); read-only
// unless `writeable`.
template <typename T>
py::array grid_view(const py::object& owner, const T* data, const Grid2D& grid, bool writeable = false,
                    const py::dtype& dtype = py::dtype::of<T>()) {
  py::array view(dtype, {grid.height(), grid.width()},
                 {static_cast<py::ssize_t>(sizeof(T)) * grid.width(), static_cast<py::ssize_t>(sizeof(T))},
                 data, owner);
  if (!writeable) view.attr("flags").attr("writeable") = false;
  return view;
}

template <typename T>
py::array readonly_grid_view(const py::object& owner, const T* data, const Grid2D& grid) {
  return grid_view(owner, data, grid);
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
      .def(py::init([](const Grid2D& grid, double explore_range, double z_min, double z_max,
                       const std::string& visibility, double empty_range, double probe_height) {
             return ExploredMask(grid, explore_range,
                                 layer_wedge_options(z_min, z_max, visibility, empty_range, probe_height));
           }),
           py::arg("grid"), py::arg("explore_range") = 3.0, py::arg("obstacle_z_min") = 0.1,
           py::arg("obstacle_z_max") = 2.0, py::arg("visibility") = "rays",
           py::arg("empty_column_range") = std::numeric_limits<double>::infinity(),
           py::arg("probe_height") = 0.0,
           "visibility: 'rays' (cells the camera's rays reach) or 'sector' (the previous FOV-sector model; "
           "empty_column_range: the reach of an image column without returns); see visible_wedge.hpp.")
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
          "Marks the cells this (H, W) float32 depth frame has seen (visible_wedge.hpp); returns how many "
          "were new.")
      .def(
          "update_from",
          [](ExploredMask& self, const VisibleWedge& wedge) {
            py::gil_scoped_release release;
            return self.update(wedge);
          },
          py::arg("wedge"),
          "The same from a VisibleWedge shared with other layers (range_limit >= explore_range).")
      .def(
          "close_enclosed",
          [](ExploredMask& self, const ArrayArg<std::int8_t>& projection_arg, const py::sequence& window,
             int max_gap_cells) {
            const CArray<std::int8_t> projection = to_array(projection_arg, "projection");
            const Grid2D& g = self.grid();
            require_shape(projection, "projection", {g.height(), g.width()},
                          "(H, W) int8 of the mask's grid: -1 unknown, 0 free, 1 occupied");
            const CellBox box = box_from(window);
            py::gil_scoped_release release;
            return self.close_enclosed(projection.data(), box, max_gap_cells);
          },
          py::arg("projection"), py::arg("window"), py::arg("max_gap_cells"),
          "Marks explored the unknown cells of window (row_min, row_max, col_min, col_max) in a run of at "
          "most max_gap_cells unknown cells along a grid axis between two occupied cells, one of them "
          "explored (explored_mask.hpp); returns how many were new.")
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
      .def(py::init([](const Grid2D& grid, double z_min, double z_max, const std::string& visibility,
                       double empty_range, double probe_height) {
             return VlmScoreMap(grid,
                                layer_wedge_options(z_min, z_max, visibility, empty_range, probe_height));
           }),
           py::arg("grid"), py::arg("obstacle_z_min") = 0.1, py::arg("obstacle_z_max") = 2.0,
           py::arg("visibility") = "rays",
           py::arg("empty_column_range") = std::numeric_limits<double>::infinity(),
           py::arg("probe_height") = 0.0)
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
          "Fuses v_obs (finite, |v_obs| <= 1e6) into the cells the frame has seen up to max_range (eqs. "
          "8-9); "
          "returns the number of cells changed.")
      .def(
          "update_from",
          [](VlmScoreMap& self, const VisibleWedge& wedge, double v_obs, double max_range) {
            py::gil_scoped_release release;
            return self.update(wedge, v_obs, max_range);
          },
          py::arg("wedge"), py::arg("v_obs"), py::arg("max_range"),
          "The same from a VisibleWedge shared with other layers (range_limit >= max_range).")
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
          [](InfoGainMap& self, const ExploredMask& explored, const VlmScoreMap& vlm,
             const py::object& window) {
            if (window.is_none()) {
              py::gil_scoped_release release;
              self.refresh(explored, vlm);
              return;
            }
            if (!py::isinstance<py::sequence>(window) || py::isinstance<py::str>(window)) {
              throw std::invalid_argument("window must be None or (row_min, row_max, col_min, col_max)");
            }
            const CellBox box = box_from(window.cast<py::sequence>());
            py::gil_scoped_release release;
            self.refresh(explored, vlm, box);
          },
          py::arg("explored_mask"), py::arg("vlm_map"), py::arg("window") = py::none(),
          "Copies M_exp and V_t (same grid) and updates the query sums and the best unexplored mode; with "
          "window = (row_min, row_max, col_min, col_max) (inclusive, clipped) only over it: exact when the "
          "layers changed nowhere else since the previous refresh, O(window).")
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

void bind_visible_wedge(py::module_& m) {
  py::class_<VisibleWedge>(
      m, "VisibleWedge",
      "The cells one depth frame has seen (reached by its rays; visible_wedge.hpp), shared "
      "by ExploredMask and VlmScoreMap.")
      .def(py::init([](const Grid2D& grid, const py::array& depth, const ArrayArg<double>& pose, double hfov,
                       double range_limit, double z_min, double z_max, const std::string& visibility,
                       double empty_range, double probe_height) {
             const CArray<float> metres = layer_metric_depth(depth);
             const DepthView view = layer_depth(metres);
             const CameraPose camera = layer_pose(pose);
             const WedgeOptions options =
                 layer_wedge_options(z_min, z_max, visibility, empty_range, probe_height);
             py::gil_scoped_release release;
             return VisibleWedge(grid, view, camera, hfov, range_limit, options);
           }),
           py::arg("grid"), py::arg("depth"), py::arg("pose"), py::arg("hfov"), py::arg("range_limit"),
           py::arg("obstacle_z_min") = 0.1, py::arg("obstacle_z_max") = 2.0, py::arg("visibility") = "rays",
           py::arg("empty_column_range") = std::numeric_limits<double>::infinity(),
           py::arg("probe_height") = 0.0,
           "probe_height > 0 ('rays' only): a cell is seen when a target that tall standing in it would have "
           "been in view (visible_wedge.hpp).")
      .def_property_readonly("grid", &VisibleWedge::grid)
      .def_property_readonly("range_limit", &VisibleWedge::range_limit)
      .def_property_readonly(
          "bounding_box", [](const VisibleWedge& w) { return box_tuple(w.bounding_box()); },
          "(row_min, row_max, col_min, col_max), inclusive: the FOV sector's box at range_limit (the only "
          "cells "
          "the frame can change).")
      .def(
          "mask",
          [](const VisibleWedge& w) {
            const Grid2D& g = w.grid();
            py::array_t<std::uint8_t> out({g.height(), g.width()});
            std::uint8_t* o = out.mutable_data();
            for (int r = 0; r < g.height(); ++r) {
              for (int c = 0; c < g.width(); ++c) o[g.index(r, c)] = w.seen(r, c) ? 1 : 0;
            }
            return out;
          },
          "(H, W) uint8 copy, 1 = seen within range_limit (O(map): for tests and figures).");
}

void bind_layers(py::module_& m) {
  bind_visible_wedge(m);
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
  py::class_<InsertStats>(m, "OccupancyInsertStats",
                          "Pixel counts and ray-casting work of one OccupancyMap.insert_depth call.")
      .def_readonly("hits", &InsertStats::hits)
      .def_readonly("truncated", &InsertStats::truncated)
      .def_readonly("no_return", &InsertStats::no_return)
      .def_readonly("invalid", &InsertStats::invalid)
      .def_readonly("rays", &InsertStats::rays, "rays cast, one per distinct endpoint voxel (batched method)")
      .def_readonly("ray_voxels", &InsertStats::ray_voxels,
                    "voxel steps of those rays, a voxel crossed twice counted twice (batched method)")
      .def("__repr__", [](const InsertStats& s) {
        return "OccupancyInsertStats(hits=" + std::to_string(s.hits) +
               ", truncated=" + std::to_string(s.truncated) + ", no_return=" + std::to_string(s.no_return) +
               ", invalid=" + std::to_string(s.invalid) + ", rays=" + std::to_string(s.rays) +
               ", ray_voxels=" + std::to_string(s.ray_voxels) + ")";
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
             double max_range, double min_range, bool clear_no_return, const std::string& method) {
            igv::mapping::InsertMethod how = igv::mapping::InsertMethod::Batched;
            if (method == "octomap") {
              how = igv::mapping::InsertMethod::OctomapReference;
            } else if (method != "batched") {
              throw std::invalid_argument("method must be 'batched' or 'octomap', got '" + method + "'");
            }
            const CArray<float> metres = layer_metric_depth(depth);
            const DepthView view = layer_depth(metres);
            const CameraPose camera = layer_pose(pose);
            py::gil_scoped_release release;
            return self.insert_depth(view, camera, {hfov, max_range, min_range, clear_no_return, how});
          },
          py::arg("depth"), py::arg("pose"), py::arg("hfov"), py::arg("max_range"),
          py::arg("min_range") = 0.0, py::arg("clear_no_return") = false, py::arg("method") = "batched",
          "Inserts an (H, W) float depth frame (z-buffer metres) seen from pose (x, y, z, yaw[, pitch]); "
          "ValueError, inserting nothing, when origin +- max_range leaves the octree key range. method: "
          "'batched' (default) or 'octomap' (the library's insertPointCloud, the same octree, ~5x slower).")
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

void bind_navigable(py::module_& m) {
  using igv::mapping::NavigableMap;
  using igv::mapping::OccupancyMap;
  py::class_<NavigableMap>(m, "NavigableMap",
                           "The robot's navigable mask kept up to date from each frame's changed cells, with "
                           "bumps and the robot's footprint (navigable_map.hpp).")
      .def(py::init<const Grid2D&, double, double, double>(), py::arg("grid"), py::arg("robot_radius"),
           py::arg("z_min") = igv::mapping::kDefaultBandMin, py::arg("z_max") = igv::mapping::kDefaultBandMax)
      .def_property_readonly("grid", &NavigableMap::grid)
      .def_property_readonly("robot_radius", &NavigableMap::robot_radius)
      .def(
          "update",
          [](NavigableMap& self, OccupancyMap& occupancy, double x, double y) {
            py::gil_scoped_release release;
            self.update(occupancy, x, y);
          },
          py::arg("occupancy"), py::arg("robot_x"), py::arg("robot_y"),
          "Takes the band's changed cells from occupancy and forces the footprint at (robot_x, robot_y).")
      .def("add_bump", &NavigableMap::add_bump, py::arg("x"), py::arg("y"), py::arg("radius"),
           py::arg("keep_x"), py::arg("keep_y"),
           "Cells within radius of (x, y) become bumped, except the robot's disc at (keep_x, keep_y).")
      .def(
          "recompute",
          [](const NavigableMap& self) {
            return owned_array(self.recompute(), {self.grid().height(), self.grid().width()});
          },
          "(H, W) uint8: the rule recomputed over the whole map (the reference for the incremental mask).")
      .def(
          "navigable",
          [](py::object self) {
            auto& nav = self.cast<NavigableMap&>();
            return grid_view(self, static_cast<const std::uint8_t*>(nav.navigable_data()), nav.grid(), true);
          },
          "Zero-copy writable (H, W) uint8 view, 1 = navigable (writes are for hand-built states in tests).")
      .def(
          "projection",
          [](py::object self) {
            auto& nav = self.cast<NavigableMap&>();
            return grid_view(self, static_cast<const std::int8_t*>(nav.projection_data()), nav.grid(), true);
          },
          "Zero-copy writable (H, W) int8 view of the band's projection as of the last update.")
      .def(
          "bumped",
          [](py::object self) {
            const auto& nav = self.cast<const NavigableMap&>();
            return grid_view(self, nav.bumped_data(), nav.grid(), false, py::dtype::of<bool>());
          },
          "Zero-copy read-only (H, W) bool view of the bumped cells.");
}

}  // namespace

void init_mapping(py::module_& m) {
  bind_grid(m);
  bind_layers(m);
  bind_occupancy(m);
  bind_navigable(m);
}
