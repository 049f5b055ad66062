// igv._core.mapping geodesic distances and paths on a navigability grid.
// Conversion and forwarding only; the logic lives in cpp/igv/mapping/geodesic.cpp.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <utility>
#include <vector>

#include "igv/mapping/geodesic.hpp"
#include "numpy_checks.hpp"

namespace py = pybind11;
using igv::bindings::ArrayArg;
using igv::bindings::CArray;
using igv::bindings::owned_array;
using igv::bindings::require_shape;
using igv::bindings::to_array;
using igv::mapping::Cell;

namespace {

Cell to_cell(const ArrayArg<int>& arg, const char* name) {
  const CArray<int> a = to_array(arg, name);
  require_shape(a, name, {2}, "(2,) int (row, col)");
  return {a.data()[0], a.data()[1]};
}

// The mask converted to uint8, and the NavGrid viewing it (valid while `mask` lives). The size limit is
// checked on the caller's array before any conversion copies it.
struct FreeMask {
  CArray<std::uint8_t> mask;
  igv::mapping::NavGrid grid;
};

FreeMask nav_grid(const ArrayArg<std::uint8_t>& free_arg, double resolution) {
  const py::array raw = igv::bindings::as_numpy(free_arg.obj, "free");
  require_shape(raw, "free", {-1, -1}, "(H, W) uint8/bool navigability mask");
  igv::mapping::check_geodesic_grid_size(raw.shape(0), raw.shape(1));
  FreeMask f{to_array<std::uint8_t>(raw, "free"), {}};
  f.grid = {f.mask.data(), static_cast<int>(f.mask.shape(0)), static_cast<int>(f.mask.shape(1)), resolution};
  return f;
}

std::vector<Cell> to_cells(const ArrayArg<int>& sources_arg) {
  const CArray<int> sources = to_array(sources_arg, "sources");
  require_shape(sources, "sources", {-1, 2}, "(N, 2) int (row, col)");
  std::vector<Cell> cells(static_cast<std::size_t>(sources.shape(0)));
  for (std::size_t i = 0; i < cells.size(); ++i)
    cells[i] = {sources.data()[2 * i], sources.data()[2 * i + 1]};
  return cells;
}

py::array_t<float> geodesic_distance(const ArrayArg<std::uint8_t>& free, const ArrayArg<int>& sources_arg,
                                     double resolution) {
  const FreeMask f = nav_grid(free, resolution);
  const std::vector<Cell> cells = to_cells(sources_arg);
  std::vector<float> dist;
  {
    py::gil_scoped_release release;
    dist = igv::mapping::geodesic_distance(f.grid, cells);
  }
  return owned_array(std::move(dist), {f.mask.shape(0), f.mask.shape(1)});
}

py::array_t<float> geodesic_distance_until(const ArrayArg<std::uint8_t>& free,
                                           const ArrayArg<int>& sources_arg, double resolution,
                                           const ArrayArg<int>& until, double margin) {
  const FreeMask f = nav_grid(free, resolution);
  const std::vector<Cell> cells = to_cells(sources_arg);
  const Cell u = to_cell(until, "until");
  std::vector<float> dist;
  {
    py::gil_scoped_release release;
    dist = igv::mapping::geodesic_distance_until(f.grid, cells, u, margin);
  }
  return owned_array(std::move(dist), {f.mask.shape(0), f.mask.shape(1)});
}

py::array_t<std::int32_t> geodesic_path(const ArrayArg<std::uint8_t>& free, const ArrayArg<int>& start,
                                        const ArrayArg<int>& goal, double resolution) {
  const FreeMask f = nav_grid(free, resolution);
  const Cell s = to_cell(start, "start"), g = to_cell(goal, "goal");
  std::vector<Cell> path;
  {
    py::gil_scoped_release release;
    path = igv::mapping::geodesic_path(f.grid, s, g);
  }
  std::vector<std::int32_t> flat;
  flat.reserve(2 * path.size());
  for (const Cell& c : path) {
    flat.push_back(c.row);
    flat.push_back(c.col);
  }
  return owned_array(std::move(flat), {static_cast<py::ssize_t>(path.size()), 2});
}

}  // namespace

void init_geodesic(py::module_& m) {
  m.def("geodesic_distance", &geodesic_distance, py::arg("free"), py::arg("sources"), py::arg("resolution"),
        "free (H, W) navigability, sources (N, 2) (row, col) -> float32 (H, W) metres to the nearest source, "
        "inf = unreachable (32-connected Dijkstra, <= 1.31 % above Euclidean in open space). At most "
        "igv::mapping::kMaxGeodesicCells = 2**24 cells (e.g. 4096 x 4096), else ValueError.");
  m.def(
      "geodesic_distance_until", &geodesic_distance_until, py::arg("free"), py::arg("sources"),
      py::arg("resolution"), py::arg("until"), py::arg("margin"),
      "geodesic_distance settled only to d(until) + margin (metres): cells within that distance exactly as "
      "geodesic_distance gives them, all others inf (the whole reachable region when until is unreachable).");
  m.def("geodesic_path", &geodesic_path, py::arg("free"), py::arg("start"), py::arg("goal"),
        py::arg("resolution"),
        "Shortest path start -> goal as (M, 2) int32 waypoint cells (consecutive ones <= 3 cells apart); "
        "(0, 2) when unreachable. The same 2**24-cell limit as geodesic_distance.");
}
