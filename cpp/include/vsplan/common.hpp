// Common types of the vsplan engine: Eigen aliases and the input checks that
// every public entry point uses, so that bad input becomes std::invalid_argument
// (ValueError in Python) with a message that names the argument.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "vsplan/export.hpp"

namespace vsplan {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat3 = Eigen::Matrix3d;
using Mat4 = Eigen::Matrix4d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
/// Row-major dynamic matrix: one row per control period, as NumPy hands it over.
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// The library version (from pyproject.toml).
VSPLAN_EXPORT const char* version();

namespace check {

/// Throws std::invalid_argument("<name>: expected ..., got ...") unless every entry is finite.
VSPLAN_EXPORT void finite(const Eigen::Ref<const Mat>& m, const std::string& name);
/// Throws unless v has exactly n entries, all finite.
VSPLAN_EXPORT void vector(const Eigen::Ref<const Vec>& v, Eigen::Index n, const std::string& name);
/// Throws unless m is rows x cols and finite.
VSPLAN_EXPORT void matrix(const Eigen::Ref<const Mat>& m, Eigen::Index rows, Eigen::Index cols,
                          const std::string& name);
/// Throws unless T is a finite 4x4 rigid transform (orthonormal rotation, last row 0 0 0 1).
VSPLAN_EXPORT void transform(const Eigen::Ref<const Mat>& T, const std::string& name);
/// Throws unless P is n x n, finite, symmetric (to a relative 1e-9) and positive definite.
VSPLAN_EXPORT void spd(const Eigen::Ref<const Mat>& P, Eigen::Index n, const std::string& name);
/// Throws unless value > 0 and finite.
VSPLAN_EXPORT void positive(double value, const std::string& name);
/// Throws unless value >= 0 and finite.
VSPLAN_EXPORT void non_negative(double value, const std::string& name);

}  // namespace check
}  // namespace vsplan
