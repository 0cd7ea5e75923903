// The LQG-MP forward pass (detail/propagator.hpp) for every state size the engine picks: 6 and 7
// joints of a known target (fixed-size types), 12 (six joints with a lagged actuator) and any
// other size (dynamic). One file: the four share most of Eigen's instantiations (the dynamic
// products and decompositions every size uses), so together they compile in about half the
// time they took as three files (docs/benchmarks.md, the build).
#include "detail/propagator.hpp"

namespace vsplan::detail {
template VSPLAN_PROPAGATOR(6);
template VSPLAN_PROPAGATOR(7);
template VSPLAN_PROPAGATOR(12);
template VSPLAN_PROPAGATOR(Eigen::Dynamic);
}  // namespace vsplan::detail
