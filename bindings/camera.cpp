#include "vsplan/model.hpp"

#include "bindings.hpp"

#include <pybind11/operators.h>

namespace vsplan::py_bindings {

void bind_camera(py::module_& m) {
  py::class_<CameraNoise>(m, "CameraNoise",
                          R"doc(Measurement noise of the camera (docs/method.md s.1), as stds.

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

  py::class_<Camera, std::shared_ptr<Camera>>(
      m, "Camera",
      R"doc(A camera on the tool frame: the measured pose6 of the target, its Jacobian, the noise
covariance and visibility (docs/method.md s.1-2, s.9). Abstract: use EyeInHandCamera (or
another subclass).)doc")
      .def_property_readonly("hand_eye", &Camera::hand_eye, "eTc (4, 4): tool frame (the flange if no tool) -> camera.")
      .def(
          "camera_to_target",
          [](const Camera& c, py::object bTe, py::object target) {
            return c.camera_to_target(to_transform(bTe, "bTe"), to_transform(target, "target"));
          },
          py::arg("bTe"), py::arg("target"), "cTo = (bTe eTc)^-1 bTo (4, 4).")
      .def(
          "measure",
          [](const Camera& c, const Robot& r, py::object q, py::object target) {
            return c.measure(r, to_vec(q, "q", r.dof()), to_transform(target, "target"));
          },
          py::arg("robot"), py::arg("q"), py::arg("target"),
          "z (6,) = [c_t_o (m); theta-u of c_R_o (rad)] at q for the target bTo; ValueError if it is not visible.")
      .def(
          "measurement_jacobian",
          [](const Camera& c, const Robot& r, py::object q, py::object target) {
            return c.measurement_jacobian(r, to_vec(q, "q", r.dof()), to_transform(target, "target"));
          },
          py::arg("robot"), py::arg("q"), py::arg("target"), "H = dz/dq (6, dof), exact.")
      .def(
          "noise_cov",
          [](const Camera& c, const Robot& r, py::object q, py::object target) {
            return c.noise_cov(r, to_vec(q, "q", r.dof()), to_transform(target, "target"));
          },
          py::arg("robot"), py::arg("q"), py::arg("target"), "N(q) (6, 6), the measurement noise covariance.")
      .def(
          "measurement_bias",
          [](const Camera& c, const Robot& r, py::object q, py::object target) {
            return c.measurement_bias(r, to_vec(q, "q", r.dof()), to_transform(target, "target"));
          },
          py::arg("robot"), py::arg("q"), py::arg("target"),
          "b(q) (6,), the measurement's mean error (m, rad; docs/method.md s.9.1): zero for EyeInHandCamera, the\n"
          "second-order bias of the estimated pose for PointCamera.")
      .def(
          "visible",
          [](const Camera& c, const Robot& r, py::object q, py::object target) {
            return c.visible(r, to_vec(q, "q", r.dof()), to_transform(target, "target"));
          },
          py::arg("robot"), py::arg("q"), py::arg("target"), "Whether the camera sees the target at q.")
      .def_property_readonly("kind", &Camera::kind, "The class name.");

  py::class_<EyeInHandCamera, Camera, std::shared_ptr<EyeInHandCamera>>(
      m, "EyeInHandCamera", "The paper's camera rigidly mounted on the tool frame (eye-in-hand): pose noise N(x) diagonal.")
      .def(py::init([](py::object hand_eye, const CameraNoise& noise) {
             return std::make_shared<EyeInHandCamera>(to_transform(hand_eye, "hand_eye"), noise);
           }),
           py::arg("hand_eye"), py::arg("noise") = CameraNoise(),
           "hand_eye = eTc (4, 4): tool frame (the flange if no tool) -> camera.")
      .def_property_readonly("noise", &EyeInHandCamera::noise, "The CameraNoise model.")
      .def("__repr__", [](const EyeInHandCamera&) { return std::string("EyeInHandCamera(...)"); });

  m.attr("MIN_TARGET_DEPTH") = kMinTargetDepth;

  m.def(
      "target_offset_transform", [](py::object d) { return target_offset_transform(Vec6(to_vec(d, "d", 6))); },
      py::arg("d"),
      "T(d) (4, 4) for a target error d = [position (3), m; rotation vector (3), rad] in the target frame:\n"
      "the true target is target @ T(d) (docs/method.md s.12).");
  m.def(
      "target_motion_jacobian",
      [](py::object bTe, py::object bTo) {
        return target_motion_jacobian(to_transform(bTe, "bTe"), to_transform(bTo, "bTo"));
      },
      py::arg("bTe"), py::arg("bTo"),
      "E (6, 6): the tool's motion relative to the target [v; w] (base frame, at the tool point) per unit target\n"
      "error d (docs/method.md s.12).");
  py::class_<Actuator>(m, "Actuator",
                       "How the joints answer the velocity commands (docs/method.md s.20): \"integrator\" (the paper),\n"
                       "\"position_servo\" (the commanded position streamed to a servo that follows it with a first-order\n"
                       "lag) or \"velocity_lag\" (a velocity drive with a first-order lag); time_constant_s per joint.")
      .def(py::init([](const std::string& kind, py::object time_constant_s) {
             Actuator a;
             a.kind = parse_actuator_kind(kind, "kind");
             if (!time_constant_s.is_none()) {
               const Vec T = py::isinstance<py::float_>(time_constant_s) || py::isinstance<py::int_>(time_constant_s)
                                 ? Vec::Constant(1, time_constant_s.cast<double>())
                                 : to_vec(time_constant_s, "time_constant_s");
               a.time_constant = T;
             }
             a.validate(a.time_constant.size() > 1 ? static_cast<int>(a.time_constant.size()) : 1, "time_constant_s");
             return a;
           }),
           py::arg("kind") = "integrator", py::arg("time_constant_s") = py::none(),
           "kind: \"integrator\", \"position_servo\" or \"velocity_lag\"; time_constant_s: one T (s) for every joint\n"
           "or one per joint (lagged kinds only).")
      .def_property_readonly("kind", [](const Actuator& a) { return a.name(); })
      .def_property_readonly("time_constant_s", [](const Actuator& a) { return a.time_constant; },
                             "(dof,) s (one per joint once in a Model); empty for the integrator.")
      .def_property_readonly("lagged", &Actuator::lagged)
      .def_property_readonly("states_per_joint", &Actuator::states_per_joint)
      .def_property_readonly("default_hold_s", &Actuator::default_hold,
                             "The hold at the goal the planner adds by default: 5 T_max (0 for the integrator).")
      .def(
          "step",
          [](const Actuator& a, int dof, double tau) {
            const ActuatorStep c = a.step(dof, tau);
            py::dict d;
            d["a11"] = c.a11;
            d["a12"] = c.a12;
            d["a22"] = c.a22;
            d["b1"] = c.b1;
            d["b2"] = c.b2;
            return d;
          },
          py::arg("dof"), py::arg("tau"),
          "One period's per-joint coefficients {a11, a12, a22, b1, b2}: q' = a11 q + a12 s + b1 u + m,\n"
          "s' = a22 s + b2 u (docs/method.md s.20).")
      .def(
          "nominal",
          [](const Actuator& a, double tau, const RowMat& q_cmd) { return actuator_nominal(a, tau, q_cmd); },
          py::arg("tau"), py::arg("q_cmd"),
          "The nominal states [q*, s*] ((l+1), states_per_joint dof) along a commanded trajectory, at rest at its start.")
      .def(py::self == py::self)
      .def("__repr__", [](const Actuator& a) {
        std::string r = "Actuator('" + a.name() + "'";
        if (a.lagged()) {
          r += ", time_constant_s=[";
          for (Eigen::Index j = 0; j < a.time_constant.size(); ++j)
            r += (j ? ", " : "") + std::to_string(a.time_constant[j]);
          r += "]";
        }
        return r + ")";
      });

  py::class_<Model>(m, "Model", "Robot, camera, target bTo, per-period joint noise stds (rad) and control period tau (s).")
      .def(py::init([](const Robot& robot, std::shared_ptr<Camera> camera, py::object target, py::object joint_noise_std,
                       double tau, py::object target_prior_std, py::object actuator) {
             const Vec6 prior = target_prior_std.is_none() ? Vec6::Zero()
                                                           : Vec6(to_vec(target_prior_std, "target_prior_std", 6));
             Actuator act;
             if (py::isinstance<py::str>(actuator))
               act.kind = parse_actuator_kind(actuator.cast<std::string>());
             else if (py::isinstance<Actuator>(actuator))
               act = actuator.cast<Actuator>();
             else if (!actuator.is_none())
               throw std::invalid_argument("actuator: expected a vsplan.Actuator, a kind name or None, got " +
                                           std::string(py::str(py::type::of(actuator).attr("__name__"))));
             if (act.lagged() && act.time_constant.size() == 0)
               throw std::invalid_argument("actuator: \"" + act.name() +
                                           "\" needs its time constants: vsplan.Actuator(kind, time_constant_s)");
             return Model(robot, std::shared_ptr<const Camera>(std::move(camera)), to_transform(target, "target"),
                          to_vec(joint_noise_std, "joint_noise_std", robot.dof()), tau, prior, act);
           }),
           py::arg("robot"), py::arg("camera"), py::arg("target"), py::arg("joint_noise_std"), py::arg("tau"),
           py::arg("target_prior_std") = py::none(), py::arg("actuator") = py::none(),
           "target = bTo (4, 4); joint_noise_std (dof,) stds of one period's joint error, rad; tau > 0, s;\n"
           "target_prior_std (6,): stds of the target's pose error [m, m, m, rad, rad, rad] about the target\n"
           "frame's axes (docs/method.md s.12); None or 0: the target is known. actuator: a vsplan.Actuator\n"
           "or \"integrator\" (None: the paper's integrator; docs/method.md s.20).")
      .def_property_readonly("actuator", &Model::actuator, "The actuator model (vsplan.Actuator).")
      .def("with_actuator", &Model::with_actuator, py::arg("actuator"), "The same model with another actuator.")
      .def_property_readonly("joint_state_size", &Model::joint_state_size,
                             "The arm's states: dof, or 2 dof with a lagged actuator ([q; s]).")
      .def_property_readonly("robot", &Model::robot)
      .def_property_readonly(
          "camera", [](const Model& md) { return std::const_pointer_cast<Camera>(md.camera_ptr()); },
          "The camera (shared with the model; cameras are immutable).")
      .def_property_readonly("target", &Model::target, "bTo (4, 4).")
      .def_property_readonly("joint_noise_std", &Model::joint_noise_std, "(dof,) rad.")
      .def_property_readonly("tau", &Model::tau, "Control period, s.")
      .def_property_readonly("dof", &Model::dof)
      .def_property_readonly("motion_cov", &Model::motion_cov, "M = diag(joint_noise_std^2), (dof, dof).")
      .def_property_readonly("target_prior_std", [](const Model& md) { return Vec(md.target_prior_std()); },
                             "(6,) stds of the target's pose error, [m, m, m, rad, rad, rad]; zero when it is known.")
      .def_property_readonly("has_target_prior", &Model::has_target_prior,
                             "Whether the target is uncertain (some target_prior_std > 0).")
      .def_property_readonly("state_size", &Model::state_size,
                             "The estimated state's size: joint_state_size, + 6 with an uncertain target.")
      .def("__repr__", [](const Model& md) {
        return "Model(robot='" + md.robot().name() + "', dof=" + std::to_string(md.dof()) + ", tau=" + std::to_string(md.tau()) + ")";
      });
}

}  // namespace vsplan::py_bindings
