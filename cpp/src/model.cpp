// The model of one capture (vsplan/model.hpp).
#include "vsplan/model.hpp"

#include "detail/format.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace vsplan {

using detail::num;

Model::Model(const Robot& robot, const Camera& camera, const Mat4& target, const Vec& joint_noise_std, double tau,
             const Vec6& target_prior_std, const Actuator& actuator)
    : Model(robot, std::shared_ptr<const Camera>(camera.clone()), target, joint_noise_std, tau, target_prior_std,
            actuator) {}

Model::Model(const Robot& robot, std::shared_ptr<const Camera> camera, const Mat4& target, const Vec& joint_noise_std,
             double tau, const Vec6& target_prior_std, const Actuator& actuator)
    : robot_(robot), camera_(std::move(camera)) {
  if (!camera_) throw std::invalid_argument("camera: expected a camera, got null");
  check::transform(target, "target");
  check::vector(joint_noise_std, robot.dof(), "joint_noise_std");
  for (Eigen::Index i = 0; i < joint_noise_std.size(); ++i)
    if (!(joint_noise_std[i] >= 0))
      throw std::invalid_argument("joint_noise_std: expected stds >= 0 (rad), got " + num(joint_noise_std[i]) +
                                  " at index " + std::to_string(i));
  check::positive(tau, "tau");
  for (int i = 0; i < 6; ++i)
    if (!(std::isfinite(target_prior_std[i]) && target_prior_std[i] >= 0))
      throw std::invalid_argument("target_prior_std: expected 6 finite stds >= 0 ([m, m, m, rad, rad, rad]), got " +
                                  num(target_prior_std[i]) + " at index " + std::to_string(i));
  target_ = target;
  sigma_ = joint_noise_std;
  tau_ = tau;
  prior_std_ = target_prior_std;
  actuator_ = actuator.resolved(robot.dof());
}

Model Model::with_target_prior(const Vec6& target_prior_std) const {
  return Model(robot_, camera_, target_, sigma_, tau_, target_prior_std, actuator_);
}

Model Model::with_actuator(const Actuator& actuator) const {
  return Model(robot_, camera_, target_, sigma_, tau_, prior_std_, actuator);
}

Mat Model::motion_cov() const { return sigma_.array().square().matrix().asDiagonal(); }

}  // namespace vsplan
