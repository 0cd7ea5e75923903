// Eigen <-> ViSP conversions, private to the engine's sources (ViSP stays out of the public headers).
#pragma once

#include <visp3/core/vpHomogeneousMatrix.h>

#include "vsplan/common.hpp"

namespace vsplan::detail {

inline vpHomogeneousMatrix to_visp(const Mat4& T) {
  vpHomogeneousMatrix M;
  for (unsigned i = 0; i < 4; ++i)
    for (unsigned j = 0; j < 4; ++j) M[i][j] = T(i, j);
  return M;
}

inline Mat4 to_eigen(const vpHomogeneousMatrix& M) {
  Mat4 T;
  for (unsigned i = 0; i < 4; ++i)
    for (unsigned j = 0; j < 4; ++j) T(i, j) = M[i][j];
  return T;
}

}  // namespace vsplan::detail
