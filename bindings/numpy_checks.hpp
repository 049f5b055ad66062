#pragma once
// numpy inputs and zero-copy outputs, shared by all init_*.cpp files.
//
// Inputs: a binding takes an array argument as ArrayArg<T> (any array-like, not converted yet) and
// converts it with to_array<T>(arg, "name"), which checks the dtype kind and, where a cast could lose
// information, the values, before it converts to a C-contiguous array of T. Errors are
// std::invalid_argument (ValueError) naming the argument, the dtype or the first bad value. The rules:
//   * every target rejects complex (the imaginary part would be dropped), object, string, void and
//     datetime dtypes, and anything numpy cannot turn into an array;
//   * floating targets (float32, float64) accept float, int and uint arrays (bool is refused: a bool is
//     not a coordinate); a float64 value that is finite but beyond float32's range (|v| > 3.4e38) is
//     refused for a float32 target instead of becoming inf;
//   * integer targets (uint8 masks, int8, int32) accept bool, int and uint arrays whose values fit the
//     target's range (int64 2^40 does not wrap to a uint8 0), and float arrays whose values are finite,
//     integral and in range (1.0 is 1; 1.7 is refused, not truncated).
// Values that pass convert exactly as pybind11's forcecast did, so valid input is unchanged.
// require_shape() then checks the dimensions, naming the argument.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace igv::bindings {

namespace py = pybind11;

template <typename T>
using CArray = py::array_t<T, py::array::c_style | py::array::forcecast>;

// An array argument as the caller passed it; convert it with to_array<T>(). Its Python signature is
// CArray<T>'s, e.g. `typing.Annotated[numpy.typing.ArrayLike, numpy.uint8]`.
template <typename T>
struct ArrayArg {
  py::object obj;
};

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

inline std::string dtype_string(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

// Requires a dtype kind ('f' float, 'i' int, 'u' uint, 'b' bool, 'c' complex) among `kinds`.
inline void require_kind(const py::array& a, const char* name, const std::string& kinds,
                         const char* expected) {
  if (kinds.find(a.dtype().kind()) == std::string::npos) {
    throw std::invalid_argument(std::string(name) + " must be " + expected + ", got dtype " +
                                dtype_string(a));
  }
}

namespace detail {

// "[i, j]" of flat C-order index `flat` in an array of a's shape.
inline std::string index_string(const py::array& a, py::ssize_t flat) {
  std::vector<py::ssize_t> idx(static_cast<std::size_t>(a.ndim()));
  for (py::ssize_t d = a.ndim() - 1; d >= 0; --d) {
    idx[static_cast<std::size_t>(d)] = a.shape(d) ? flat % a.shape(d) : 0;
    flat = a.shape(d) ? flat / a.shape(d) : 0;
  }
  std::ostringstream s;
  s << "[";
  for (std::size_t d = 0; d < idx.size(); ++d) s << (d ? ", " : "") << idx[d];
  s << "]";
  return s.str();
}

template <typename T>
const char* type_name() {
  if constexpr (std::is_same_v<T, float>) return "float32";
  if constexpr (std::is_same_v<T, double>) return "float64";
  if constexpr (std::is_same_v<T, std::uint8_t>) return "uint8";
  if constexpr (std::is_same_v<T, std::int8_t>) return "int8";
  if constexpr (std::is_same_v<T, std::int32_t>) return "int32";
  if constexpr (std::is_same_v<T, std::int64_t>) return "int64";
  return "number";
}

template <typename V>
std::string value_string(V v) {
  std::ostringstream s;
  if constexpr (std::is_floating_point_v<V>) {
    // The shortest precision that reads back as the same double (1e+39, 1.7), like Python's repr.
    for (int digits = 6; digits <= 17; ++digits) {
      s.str("");
      s << std::setprecision(digits) << v;
      if (std::isnan(v) || std::strtod(s.str().c_str(), nullptr) == static_cast<double>(v)) break;
    }
  } else {
    s << +v;
  }
  return s.str();
}

template <typename T>
[[noreturn]] void bad_value(const py::array& a, const char* name, const std::string& value,
                            py::ssize_t flat) {
  std::ostringstream msg;
  msg << name << " must hold ";
  if constexpr (std::is_floating_point_v<T>) {
    msg << "values that fit in " << type_name<T>() << " (|v| <= " << std::setprecision(8)
        << static_cast<double>(std::numeric_limits<T>::max()) << ")";
  } else {
    msg << "integers in [" << +std::numeric_limits<T>::min() << ", " << +std::numeric_limits<T>::max()
        << "] (" << type_name<T>() << ")";
  }
  msg << ", got " << value << " at " << index_string(a, flat) << " (dtype " << dtype_string(a) << ")";
  throw std::invalid_argument(msg.str());
}

// Does every value of an integer dtype (kind 'i'/'u', itemsize bytes) fit in T?
template <typename T>
bool integer_dtype_fits(char kind, py::ssize_t itemsize) {
  const auto bytes = static_cast<py::ssize_t>(sizeof(T));
  if constexpr (std::is_floating_point_v<T>) {
    return true;  // int64 -> float32 rounds but stays finite
  } else if constexpr (std::is_signed_v<T>) {
    return kind == 'i' ? itemsize <= bytes : itemsize < bytes;
  } else {
    return kind == 'u' && itemsize <= bytes;
  }
}

// Integer-kind source values against an integer target's range.
template <typename T>
void check_integer_source(const py::array& a, const char* name) {
  const char kind = a.dtype().kind();
  if (integer_dtype_fits<T>(kind, a.dtype().itemsize())) return;
  constexpr auto lo = static_cast<long double>(std::numeric_limits<T>::min());
  constexpr auto hi = static_cast<long double>(std::numeric_limits<T>::max());
  if (kind == 'u') {
    const auto v = py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast>::ensure(a);
    const std::uint64_t* p = v.data();
    for (py::ssize_t i = 0; i < v.size(); ++i)
      if (static_cast<long double>(p[i]) > hi) bad_value<T>(a, name, value_string(p[i]), i);
  } else {
    const auto v = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
    const std::int64_t* p = v.data();
    for (py::ssize_t i = 0; i < v.size(); ++i) {
      const auto x = static_cast<long double>(p[i]);
      if (x < lo || x > hi) bad_value<T>(a, name, value_string(p[i]), i);
    }
  }
}

// Float-kind source values against an integer target: finite, integral, in range.
template <typename T>
void check_float_source_for_integers(const py::array& a, const char* name) {
  const auto v = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  const double* p = v.data();
  const auto lo = static_cast<double>(std::numeric_limits<T>::min());
  const auto hi = static_cast<double>(std::numeric_limits<T>::max());
  for (py::ssize_t i = 0; i < v.size(); ++i) {
    const double x = p[i];
    if (!(x >= lo && x <= hi) || x != std::floor(x)) bad_value<T>(a, name, value_string(x), i);
  }
}

// Float-kind source values against a narrower floating target: finite values must stay finite.
template <typename T>
void check_float_narrowing(const py::array& a, const char* name) {
  if (a.dtype().itemsize() <= static_cast<py::ssize_t>(sizeof(T))) return;
  const auto v = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  const double* p = v.data();
  const auto hi = static_cast<double>(std::numeric_limits<T>::max());
  for (py::ssize_t i = 0; i < v.size(); ++i) {
    if (std::isfinite(p[i]) && std::abs(p[i]) > hi) bad_value<T>(a, name, value_string(p[i]), i);
  }
}

}  // namespace detail

// np.asarray(obj) without a dtype cast (obj itself when it is an array).
inline py::array as_numpy(const py::handle& obj, const char* name) {
  py::array a = py::array::ensure(obj);
  if (!a) {
    throw std::invalid_argument(std::string(name) + " must be a numeric array, got a " +
                                py::str(py::type::handle_of(obj).attr("__name__")).cast<std::string>() +
                                " that numpy cannot convert");
  }
  return a;
}

// Checks dtype kind and values of `a` for a T target (see the header comment), then converts.
template <typename T>
CArray<T> to_array(const py::array& a, const char* name) {
  static_assert(std::is_arithmetic_v<T>, "numeric targets only");
  const char kind = a.dtype().kind();
  if constexpr (std::is_floating_point_v<T>) {
    require_kind(
        a, name, "fiu",
        (std::string("a real (float or int) array, converted to ") + detail::type_name<T>()).c_str());
    if (kind == 'f') detail::check_float_narrowing<T>(a, name);
  } else {
    require_kind(a, name, "biuf",
                 (std::string("an integer (bool, int or uint) array, converted to ") + detail::type_name<T>())
                     .c_str());
    if (kind == 'f') {
      detail::check_float_source_for_integers<T>(a, name);
    } else if (kind != 'b') {
      detail::check_integer_source<T>(a, name);
    }
  }
  CArray<T> out = CArray<T>::ensure(a);
  if (!out) {
    throw std::invalid_argument(std::string(name) + " could not be converted to " + detail::type_name<T>() +
                                " (dtype " + dtype_string(a) + ")");
  }
  return out;
}

template <typename T>
CArray<T> to_array(const ArrayArg<T>& arg, const char* name) {
  return to_array<T>(as_numpy(arg.obj, name), name);
}

// A numpy array owning a C++ vector (moved in, freed with the array): zero-copy results.
template <typename T>
py::array_t<T> owned_array(std::vector<T>&& values, std::vector<py::ssize_t> shape) {
  auto* owner = new std::vector<T>(std::move(values));
  py::capsule free_owner(owner, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(std::move(shape), owner->data(), free_owner);
}

}  // namespace igv::bindings

namespace pybind11::detail {

// ArrayArg<T> takes any object (converted later by to_array, which names the argument in its errors)
// and shows CArray<T>'s type in signatures.
template <typename T>
struct type_caster<igv::bindings::ArrayArg<T>> {
  PYBIND11_TYPE_CASTER(igv::bindings::ArrayArg<T>, handle_type_name<igv::bindings::CArray<T>>::name);
  bool load(handle src, bool /*convert*/) {
    if (!src) return false;
    value.obj = reinterpret_borrow<object>(src);
    return true;
  }
  static handle cast(const igv::bindings::ArrayArg<T>& a, return_value_policy, handle) {
    return a.obj.inc_ref();
  }
};

}  // namespace pybind11::detail
