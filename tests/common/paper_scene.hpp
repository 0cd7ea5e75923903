// The paper's capture set-up (docs/method.md s.8) on the PUMA 560, shared by the C++ tests and
// benchmark programs: goal configuration, joint noise, the hand-eye transform of the shipped
// scenario, a +-half_width box at the target, and a straight joint trajectory to the goal.
#pragma once

#include <cmath>
#include <optional>

#include "vsplan/model.hpp"
#include "vsplan/probability.hpp"
#include "vsplan/robot.hpp"

namespace vsplan::test_support {

struct PaperScene {
  static constexpr double kDeg = M_PI / 180;
  Robot robot = load_model("puma560");
  Vec goal = Vec(6), start = Vec(6), sigma = Vec(6);
  Mat4 eTc = Mat4::Identity();
  Mat4 bTo;
  std::optional<Model> model;
  ToleranceBox box;

  explicit PaperScene(double half_width = 0.0025, double tau = 0.05) {
    goal << 86, 52.17, -158.17, -8, -82, 0;
    start << 85.2, 60.0, -150.0, -12.0, -90.0, 2.0;
    sigma << 0.01, 0.05, 0.03, 0.02, 0.01, 0.02;
    goal *= kDeg;
    start *= kDeg;
    sigma *= kDeg;
    eTc(1, 3) = 0.05;
    eTc(2, 3) = -0.15;
    bTo = robot.fk(goal);
    model.emplace(robot, EyeInHandCamera(eTc), bTo, sigma, tau);
    box = ToleranceBox(bTo.topRightCorner<3, 1>(), Vec3::Constant(half_width));
  }

  Vec3 target() const { return bTo.topRightCorner<3, 1>(); }

  /// Straight joint interpolation start -> goal in `steps` periods, (steps+1) x 6.
  RowMat straight(int steps) const {
    RowMat traj(steps + 1, 6);
    for (int t = 0; t <= steps; ++t) traj.row(t) = (start + (goal - start) * (double(t) / steps)).transpose();
    return traj;
  }
};

}  // namespace vsplan::test_support
