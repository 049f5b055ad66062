// igv._core: the private native extension. Bindings only convert types and
// forward calls; the logic lives in cpp/igv/.
#include <pybind11/pybind11.h>

namespace py = pybind11;

void init_mapping(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "IGV native core (private; use the igv package)";
  m.attr("__version__") = IGV_VERSION;
  auto mapping = m.def_submodule("mapping", "2D map layers: occupancy, explored mask, VLM-SM, IGM");
  init_mapping(mapping);
}
