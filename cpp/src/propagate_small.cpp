// The LQG-MP forward pass for a known target on arms of 6 and 7 joints (fixed-size types): detail/propagator.hpp.
#include "detail/propagator.hpp"

namespace vsplan::detail {
template VSPLAN_PROPAGATOR(6);
template VSPLAN_PROPAGATOR(7);
}  // namespace vsplan::detail
