// The LQG-MP forward pass for every other state size (an uncertain target, other arms): detail/propagator.hpp.
#include "detail/propagator.hpp"

namespace vsplan::detail {

template <int N>
void run_propagator(const Model& model, const Eigen::Ref<const RowMat>& q_traj, double alpha, double beta,
                    const Mat& P0, LqgGains& g, Belief* b) {
  Propagator<N>(model).run(q_traj, alpha, beta, P0, g, b);
}

template void run_propagator<Eigen::Dynamic>(const Model&, const Eigen::Ref<const RowMat>&, double, double, const Mat&,
                                  LqgGains&, Belief*);

}  // namespace vsplan::detail
