// Argument conversions shared by the closed-loop bindings (simulate.cpp, pbvs.cpp).
#pragma once

#include <vector>

#include "bindings.hpp"
#include "vsplan/probability.hpp"

namespace vsplan::py_bindings {

/// A ToleranceBox, or a (2, 3) array-like [center; half_width] in m.
inline ToleranceBox to_box(py::handle obj) {
  if (py::isinstance<ToleranceBox>(obj)) return obj.cast<ToleranceBox>();
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (const py::error_already_set&) {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>();
  }
  if (!a || a.ndim() != 2 || a.shape(0) != 2 || a.shape(1) != 3) {
    std::string got = !a ? std::string(py::str(py::type::of(obj).attr("__name__"))) : "an array of shape (";
    if (a) {
      for (py::ssize_t i = 0; i < a.ndim(); ++i) got += (i ? ", " : "") + std::to_string(a.shape(i));
      got += ")";
    }
    throw std::invalid_argument("box: expected a ToleranceBox or a (2, 3) array [center; half_width] in m, got " + got);
  }
  const Mat m = to_mat(obj, "box", 2, 3);
  return ToleranceBox(m.row(0).transpose(), m.row(1).transpose());
}

/// A seed: a Python int in [0, 2^64).
inline std::uint64_t to_seed(py::handle obj) {
  if (!py::isinstance<py::int_>(obj) || py::isinstance<py::bool_>(obj))
    throw std::invalid_argument("seed: expected an integer >= 0, got " + std::string(py::str(py::type::of(obj).attr("__name__"))));
  try {
    return obj.cast<std::uint64_t>();
  } catch (const py::cast_error&) {
    throw std::invalid_argument("seed: expected an integer in [0, 2^64), got " + std::string(py::str(obj)));
  }
}

/// A read-only NumPy view of `data` owned by `owner`, C-ordered with the given shape.
inline py::array_t<double> readonly_view(const double* data, std::vector<py::ssize_t> shape, py::handle owner) {
  std::vector<py::ssize_t> strides(shape.size());
  py::ssize_t s = sizeof(double);
  for (size_t i = shape.size(); i-- > 0;) {
    strides[i] = s;
    s *= shape[i];
  }
  py::array_t<double> a(shape, strides, data, owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

}  // namespace vsplan::py_bindings
