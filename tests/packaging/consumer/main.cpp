// Loads a compiled-in model from the installed libvsplan, evaluates FK, the Jacobian and IK,
// and prints the tool pose. Exit 0 only when the numbers are consistent.
#include <cmath>
#include <cstdio>

#include "vsplan/robot.hpp"

int main(int argc, char** argv) {
  const char* name = argc > 1 ? argv[1] : "ur5";
  try {
    const vsplan::Robot robot = vsplan::load_model(name);
    vsplan::Vec q(robot.dof());
    for (int i = 0; i < robot.dof(); ++i) q[i] = 0.1 * (i + 1);
    const vsplan::Mat4 T = robot.fk(q);
    vsplan::Mat4 T2;
    vsplan::Mat J(6, robot.dof());
    robot.fk_jacobian(q, T2, J);
    const vsplan::IKResult ik = robot.ik(T, vsplan::Vec::Zero(robot.dof()));
    std::printf("vsplan %s model=%s dof=%d tool_position=[%.6f, %.6f, %.6f] ik_success=%d\n", vsplan::version(), name,
                robot.dof(), T(0, 3), T(1, 3), T(2, 3), ik.success ? 1 : 0);
    if ((T - T2).cwiseAbs().maxCoeff() != 0.0 || !J.allFinite() || !ik.success) return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 2;
  }
  return 0;
}
