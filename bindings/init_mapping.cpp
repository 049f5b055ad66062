#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "igv/mapping/grid2d.hpp"
#include "numpy_checks.hpp"

namespace py = pybind11;
using igv::bindings::CArray;
using igv::bindings::require_shape;
using igv::mapping::Grid2D;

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
          [](const Grid2D& g, const CArray<double>& xy) {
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
          [](const Grid2D& g, const CArray<int>& rc) {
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

}  // namespace

void init_mapping(py::module_& m) { bind_grid(m); }
