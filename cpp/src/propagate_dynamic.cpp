// The LQG-MP forward pass for every other state size (an uncertain target, other arms): detail/propagator.hpp.
#include "detail/propagator.hpp"

namespace vsplan::detail {
template VSPLAN_PROPAGATOR(Eigen::Dynamic);
}  // namespace vsplan::detail
