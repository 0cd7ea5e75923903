#include "vsplan/common.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cmath>
#include <sstream>

namespace vsplan {

const char* version() { return VSPLAN_VERSION; }

namespace check {
namespace {
[[noreturn]] void fail(const std::string& name, const std::string& expected, const std::string& got) {
  throw std::invalid_argument(name + ": expected " + expected + ", got " + got);
}
std::string shape(Eigen::Index r, Eigen::Index c) {
  std::ostringstream s;
  s << "(" << r << ", " << c << ")";
  return s.str();
}
}  // namespace

void finite(const Eigen::Ref<const Mat>& m, const std::string& name) {
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i)
      if (!std::isfinite(m(i, j))) {
        std::ostringstream s;
        s << m(i, j) << " at index (" << i << ", " << j << ")";
        fail(name, "finite values", s.str());
      }
}

void vector(const Eigen::Ref<const Vec>& v, Eigen::Index n, const std::string& name) {
  if (v.size() != n) fail(name, "a vector of length " + std::to_string(n), "length " + std::to_string(v.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i])) {
      std::ostringstream s;
      s << v[i] << " at index " << i;
      fail(name, "finite values", s.str());
    }
}

void matrix(const Eigen::Ref<const Mat>& m, Eigen::Index rows, Eigen::Index cols, const std::string& name) {
  if (m.rows() != rows || m.cols() != cols) fail(name, "shape " + shape(rows, cols), "shape " + shape(m.rows(), m.cols()));
  finite(m, name);
}

void transform(const Eigen::Ref<const Mat>& T, const std::string& name) {
  matrix(T, 4, 4, name);
  const Mat3 R = T.topLeftCorner<3, 3>();
  const double orth = (R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff();
  if (orth > 1e-6 || R.determinant() < 0.0)
    fail(name, "a rigid transform (orthonormal rotation with determinant +1)",
         "a rotation block off by " + std::to_string(orth));
  if (std::abs(T(3, 0)) + std::abs(T(3, 1)) + std::abs(T(3, 2)) + std::abs(T(3, 3) - 1.0) > 1e-9)
    fail(name, "last row [0, 0, 0, 1]", "another last row");
}

void spd(const Eigen::Ref<const Mat>& P, Eigen::Index n, const std::string& name) {
  matrix(P, n, n, name);
  const double scale = std::max(1e-300, P.cwiseAbs().maxCoeff());
  if ((P - P.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    fail(name, "a symmetric matrix", "an asymmetric one");
  Eigen::LLT<Mat> llt(P);
  if (llt.info() != Eigen::Success) fail(name, "a positive-definite matrix", "one that is not");
}

void positive(double value, const std::string& name) {
  if (!(value > 0.0) || !std::isfinite(value)) fail(name, "a finite value > 0", std::to_string(value));
}

void non_negative(double value, const std::string& name) {
  if (!(value >= 0.0) || !std::isfinite(value)) fail(name, "a finite value >= 0", std::to_string(value));
}

}  // namespace check
}  // namespace vsplan
