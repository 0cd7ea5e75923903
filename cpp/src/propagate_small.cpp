// The LQG-MP forward pass for a known target on arms of 6 and 7 joints (fixed-size types): detail/propagator.hpp.
#include "detail/propagator.hpp"

namespace vsplan::detail {

template <int N>
void run_propagator(const Model& model, const Eigen::Ref<const RowMat>& q_traj, double alpha, double beta,
                    const Mat& P0, LqgGains& g, Belief* b) {
  Propagator<N>(model).run(q_traj, alpha, beta, P0, g, b);
}

template void run_propagator<6>(const Model&, const Eigen::Ref<const RowMat>&, double, double, const Mat&,
                                  LqgGains&, Belief*);
template void run_propagator<7>(const Model&, const Eigen::Ref<const RowMat>&, double, double, const Mat&,
                                  LqgGains&, Belief*);

}  // namespace vsplan::detail
