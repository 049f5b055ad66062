#pragma once
// Shape/dtype checks for numpy inputs and zero-copy outputs, shared by all init_*.cpp files.
// Arrays arrive as array_t<T, c_style | forcecast> (so dtype and strides are
// normalised by pybind11); here we check the dimensions and name the argument.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace igv::bindings {

namespace py = pybind11;

template <typename T>
using CArray = py::array_t<T, py::array::c_style | py::array::forcecast>;

inline std::string shape_string(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

// Requires a.ndim() == ndim and, for every entry of `dims` that is >= 0, an exact size.
inline void require_shape(const py::array& a, const char* name, std::initializer_list<py::ssize_t> dims,
                          const char* expected) {
  bool ok = a.ndim() == static_cast<py::ssize_t>(dims.size());
  py::ssize_t i = 0;
  for (auto d : dims) {
    if (ok && d >= 0 && a.shape(i) != d) ok = false;
    ++i;
  }
  if (!ok) {
    throw std::invalid_argument(std::string(name) + " must be " + expected + ", got shape " +
                                shape_string(a));
  }
}

// A numpy array owning a C++ vector (moved in, freed with the array): zero-copy results.
template <typename T>
py::array_t<T> owned_array(std::vector<T>&& values, std::vector<py::ssize_t> shape) {
  auto* owner = new std::vector<T>(std::move(values));
  py::capsule free_owner(owner, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(std::move(shape), owner->data(), free_owner);
}

}  // namespace igv::bindings
