// The LQG-MP forward pass for a lagged 6-joint arm, [q; s] (fixed-size types): detail/propagator.hpp.
#include "detail/propagator.hpp"

namespace vsplan::detail {
template VSPLAN_PROPAGATOR(12);
}  // namespace vsplan::detail
