// Shared helpers of the pybind11 bindings: one bind_<concept> per engine header.
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "vsplan/common.hpp"

namespace vsplan::py_bindings {

namespace py = pybind11;

void bind_robot(py::module_& m);
void bind_camera(py::module_& m);
void bind_point_camera(py::module_& m);
void bind_trajectory(py::module_& m);
void bind_lqg(py::module_& m);
void bind_probability(py::module_& m);
void bind_simulate(py::module_& m);
void bind_pbvs(py::module_& m);
void bind_montecarlo(py::module_& m);
void bind_planner(py::module_& m);
void bind_controller(py::module_& m);
void bind_tracker(py::module_& m);
void bind_detection(py::module_& m);
void bind_scenario_file(py::module_& m);

/// A NumPy view of a contiguous buffer of `count` column-major rows x cols matrices owned by
/// `owner` (kept alive by the array): shape (count, rows, cols), no copy.
inline py::array_t<double> stacked_view(const double* data, py::ssize_t count, py::ssize_t rows, py::ssize_t cols,
                                        py::handle owner) {
  const py::ssize_t s = sizeof(double);
  py::array_t<double> a({count, rows, cols}, {rows * cols * s, s, rows * s}, data, owner);
  // Read-only: the engine owns the buffer.
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

/// Any array-like -> float64 vector of length n (n < 0: any length), finite. Raises
/// ValueError naming `name` with the expected and the actual shape.
inline Vec to_vec(py::handle obj, const std::string& name, Eigen::Index n = -1) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (const py::error_already_set&) {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>();
  }
  if (!a) throw std::invalid_argument(name + ": expected an array of numbers, got " + std::string(py::str(py::type::of(obj).attr("__name__"))));
  if (a.ndim() != 1) {
    throw std::invalid_argument(name + ": expected a 1-D array" + (n >= 0 ? " of length " + std::to_string(n) : std::string()) +
                                ", got " + std::to_string(a.ndim()) + "-D");
  }
  Vec v = Eigen::Map<const Vec>(a.data(), a.shape(0));
  if (n >= 0) check::vector(v, n, name); else check::finite(v, name);
  return v;
}

/// Any array-like -> float64 matrix of the given shape (rows or cols < 0: any), finite.
inline Mat to_mat(py::handle obj, const std::string& name, Eigen::Index rows = -1, Eigen::Index cols = -1) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (const py::error_already_set&) {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>();
  }
  auto want = [&]() {
    return "(" + (rows < 0 ? std::string("n") : std::to_string(rows)) + ", " + (cols < 0 ? std::string("m") : std::to_string(cols)) + ")";
  };
  if (!a) throw std::invalid_argument(name + ": expected an array of numbers of shape " + want());
  if (a.ndim() != 2) throw std::invalid_argument(name + ": expected a 2-D array of shape " + want() + ", got " + std::to_string(a.ndim()) + "-D");
  if ((rows >= 0 && a.shape(0) != rows) || (cols >= 0 && a.shape(1) != cols))
    throw std::invalid_argument(name + ": expected shape " + want() + ", got (" + std::to_string(a.shape(0)) + ", " + std::to_string(a.shape(1)) + ")");
  Mat m = Eigen::Map<const RowMat>(a.data(), a.shape(0), a.shape(1));
  check::finite(m, name);
  return m;
}

/// A 4x4 rigid transform from any array-like.
inline Mat4 to_transform(py::handle obj, const std::string& name) {
  Mat m = to_mat(obj, name, 4, 4);
  check::transform(m, name);
  return m;
}

/// Converts an optional NumPy 4x4 to std::optional<Mat4>, naming the argument in errors.
inline std::optional<Mat4> optional_transform(py::handle obj, const std::string& name) {
  if (obj.is_none()) return std::nullopt;
  return to_transform(obj, name);
}

}  // namespace vsplan::py_bindings
