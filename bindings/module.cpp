// igv._core: the private native extension. Bindings only convert types and
// forward calls; the logic lives in cpp/igv/.
#include <pybind11/pybind11.h>

namespace py = pybind11;

void init_mapping(py::module_& m);
void init_geodesic(py::module_& m);
void init_planning(py::module_& m);
void init_sim(py::module_& m);
void init_scene_graph(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "IGV native core (private; use the igv package)";
  m.attr("__version__") = IGV_VERSION;
  auto mapping =
      m.def_submodule("mapping", "2D map layers: occupancy, explored mask, VLM-SM, IGM; geodesic distances");
  init_mapping(mapping);
  init_geodesic(mapping);
  auto sim = m.def_submodule("sim", "Simulator core: box-world camera, line of sight");
  init_sim(sim);
  auto scene_graph = m.def_submodule("scene_graph", "PCL clustering of labelled clouds into anchors");
  init_scene_graph(scene_graph);
  auto planning =
      m.def_submodule("planning", "IGV-RRT planner: tree, utility (eq. 10), global graph, escape");
  init_planning(planning);
}
