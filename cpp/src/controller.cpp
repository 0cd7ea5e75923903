#include "vsplan/controller.hpp"

#include <stdexcept>

namespace vsplan {

CaptureController::CaptureController(const Model& model, const Eigen::Ref<const RowMat>& q_traj,
                                     const TrackerSettings& settings)
    : CaptureController(std::make_shared<const Tracker>(model, q_traj, settings)) {}

CaptureController::CaptureController(const Model& model, const Belief& belief, const TrackerSettings& settings)
    : CaptureController(std::make_shared<const Tracker>(model, belief, settings)) {}

CaptureController::CaptureController(std::shared_ptr<const Tracker> tracker) : tracker_(std::move(tracker)) {
  if (!tracker_) throw std::invalid_argument("tracker: expected a tracker, got none");
  state_ = tracker_->make_state();
}

}  // namespace vsplan
