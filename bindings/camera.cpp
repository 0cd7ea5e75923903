#include "vsplan/camera.hpp"

#include "bindings.hpp"

namespace vsplan::py_bindings {

void bind_camera(py::module_& m) {
  py::class_<CameraNoise>(m, "CameraNoise",
                          R"doc(Measurement noise of the camera (METHOD.md s.1), as stds.

With d = |c_t_o| (m) and phi = angle between the camera's z axis and c_t_o (rad):
[k_xy d + floor_t, k_xy d + floor_t, k_z d + floor_t,
 k_rxy phi^2 + floor_r, k_rxy phi^2 + floor_r, k_rz phi^2 + floor_r] (m, rad).
CameraNoise.constant(stds) is a constant model.)doc")
      .def(py::init([](double k_xy, double k_z, double k_rxy, double k_rz, double floor_t, double floor_r) {
             CameraNoise n;
             n.k_xy = k_xy;
             n.k_z = k_z;
             n.k_rxy = k_rxy;
             n.k_rz = k_rz;
             n.floor_t = floor_t;
             n.floor_r = floor_r;
             n.validate();
             return n;
           }),
           py::arg("k_xy") = 0.005, py::arg("k_z") = 0.008, py::arg("k_rxy") = 0.035, py::arg("k_rz") = 0.042,
           py::arg("floor_t") = 1e-4, py::arg("floor_r") = 1e-4,
           "Distance- and angle-dependent noise; every coefficient >= 0, floor_r > 0.")
      .def_static(
          "constant", [](py::object stds) { return CameraNoise::constant_noise(to_vec(stds, "stds", 6)); }, py::arg("stds"),
          "A constant-noise model with six stds > 0: [x, y, z (m), rx, ry, rz (rad)].")
      .def_readonly("k_xy", &CameraNoise::k_xy, "Lateral translation std per metre of distance.")
      .def_readonly("k_z", &CameraNoise::k_z, "Depth std per metre of distance.")
      .def_readonly("k_rxy", &CameraNoise::k_rxy, "Rotation std about x, y per rad^2 of viewing angle.")
      .def_readonly("k_rz", &CameraNoise::k_rz, "Rotation std about z per rad^2 of viewing angle.")
      .def_readonly("floor_t", &CameraNoise::floor_t, "Translation std floor, m.")
      .def_readonly("floor_r", &CameraNoise::floor_r, "Rotation std floor, rad.")
      .def_readonly("is_constant", &CameraNoise::constant, "True for the constant-noise model.")
      .def_readonly("constant_std", &CameraNoise::constant_std, "The six stds of the constant model.")
      .def(
          "stds",
          [](const CameraNoise& n, double d, double phi) {
            check::positive(d, "d");
            check::non_negative(phi, "phi");
            return n.stds(d, phi);
          },
          py::arg("d"), py::arg("phi"), "The six stds (6,) at distance d (m) and viewing angle phi (rad).")
      .def("__repr__", [](const CameraNoise& n) {
        if (n.constant) return std::string("CameraNoise.constant(...)");
        return "CameraNoise(k_xy=" + std::to_string(n.k_xy) + ", k_z=" + std::to_string(n.k_z) + ", k_rxy=" +
               std::to_string(n.k_rxy) + ", k_rz=" + std::to_string(n.k_rz) + ", floor_t=" + std::to_string(n.floor_t) +
               ", floor_r=" + std::to_string(n.floor_r) + ")";
      });

  py::class_<EyeInHandCamera>(m, "EyeInHandCamera", "A camera rigidly mounted on the tool frame (eye-in-hand).")
      .def(py::init([](py::object hand_eye, const CameraNoise& noise) {
             return EyeInHandCamera(to_transform(hand_eye, "hand_eye"), noise);
           }),
           py::arg("hand_eye"), py::arg("noise") = CameraNoise(),
           "hand_eye = eTc (4, 4): tool frame (the flange if no tool) -> camera.")
      .def_property_readonly("hand_eye", &EyeInHandCamera::hand_eye, "eTc (4, 4).")
      .def_property_readonly("noise", &EyeInHandCamera::noise, "The CameraNoise model.")
      .def(
          "camera_to_target",
          [](const EyeInHandCamera& c, py::object bTe, py::object target) {
            return c.camera_to_target(to_transform(bTe, "bTe"), to_transform(target, "target"));
          },
          py::arg("bTe"), py::arg("target"), "cTo = (bTe eTc)^-1 bTo (4, 4).")
      .def(
          "measure",
          [](const EyeInHandCamera& c, const Robot& r, py::object q, py::object target) {
            return c.measure(r, to_vec(q, "q", r.dof()), to_transform(target, "target"));
          },
          py::arg("robot"), py::arg("q"), py::arg("target"),
          "z (6,) = [c_t_o (m); theta-u of c_R_o (rad)] at q for the target bTo; ValueError if it is behind the camera.")
      .def(
          "measurement_jacobian",
          [](const EyeInHandCamera& c, const Robot& r, py::object q, py::object target) {
            return c.measurement_jacobian(r, to_vec(q, "q", r.dof()), to_transform(target, "target"));
          },
          py::arg("robot"), py::arg("q"), py::arg("target"), "H = dz/dq (6, dof), exact.")
      .def(
          "noise_cov",
          [](const EyeInHandCamera& c, const Robot& r, py::object q, py::object target) {
            return c.noise_cov(r, to_vec(q, "q", r.dof()), to_transform(target, "target"));
          },
          py::arg("robot"), py::arg("q"), py::arg("target"), "N(q) (6, 6), diagonal measurement noise covariance.")
      .def("__repr__", [](const EyeInHandCamera&) { return std::string("EyeInHandCamera(...)"); });

  m.attr("MIN_TARGET_DEPTH") = kMinTargetDepth;
  m.def(
      "check_target_in_view",
      [](py::object hand_eye, py::object bTe, py::object bTo, const std::string& what) {
        const EyeInHandCamera camera(to_transform(hand_eye, "hand_eye"));
        check_target_depth(camera.camera_to_target(to_transform(bTe, "bTe"), to_transform(bTo, "bTo")), what);
      },
      py::arg("hand_eye"), py::arg("bTe"), py::arg("bTo"), py::arg("what") = "",
      R"doc(Raise ValueError unless the camera at hand_eye (eTc) on the tool pose bTe sees the target bTo
at least MIN_TARGET_DEPTH m in front of it along its optical axis: the one check the scenario
readers (Python and C) and the engine make. `what` names the configuration in the message.)doc");

  py::class_<Model>(m, "Model", "Robot, camera, target bTo, per-period joint noise stds (rad) and control period tau (s).")
      .def(py::init([](const Robot& robot, const EyeInHandCamera& camera, py::object target, py::object joint_noise_std,
                       double tau) {
             return Model(robot, camera, to_transform(target, "target"), to_vec(joint_noise_std, "joint_noise_std", robot.dof()),
                          tau);
           }),
           py::arg("robot"), py::arg("camera"), py::arg("target"), py::arg("joint_noise_std"), py::arg("tau"),
           "target = bTo (4, 4); joint_noise_std (dof,) stds of one period's joint error, rad; tau > 0, s.")
      .def_property_readonly("robot", &Model::robot)
      .def_property_readonly("camera", &Model::camera)
      .def_property_readonly("target", &Model::target, "bTo (4, 4).")
      .def_property_readonly("joint_noise_std", &Model::joint_noise_std, "(dof,) rad.")
      .def_property_readonly("tau", &Model::tau, "Control period, s.")
      .def_property_readonly("dof", &Model::dof)
      .def_property_readonly("motion_cov", &Model::motion_cov, "M = diag(joint_noise_std^2), (dof, dof).")
      .def("__repr__", [](const Model& md) {
        return "Model(robot='" + md.robot().name() + "', dof=" + std::to_string(md.dof()) + ", tau=" + std::to_string(md.tau()) + ")";
      });
}

}  // namespace vsplan::py_bindings
