#include "bindings.hpp"

PYBIND11_MODULE(_core, m) {
  using namespace vsplan::py_bindings;
  m.doc() = "vsplan engine: kinematics, camera model, LQG-MP, success probability, planning";
  m.attr("__version__") = vsplan::version();
  bind_robot(m);
  bind_camera(m);
  bind_point_camera(m);
  bind_lqg(m);
  bind_trajectory(m);
  bind_probability(m);
  bind_montecarlo(m);
  bind_simulate(m);
  bind_pbvs(m);
  bind_tracker(m);
  bind_controller(m);
  bind_planner(m);
  bind_detection(m);
  bind_scenario_file(m);
}
