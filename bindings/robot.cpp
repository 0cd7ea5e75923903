#include "vsplan/robot.hpp"

#include "bindings.hpp"

namespace vsplan::py_bindings {

void bind_robot(py::module_& m) {
  py::enum_<JointType>(m, "JointType").value("revolute", JointType::Revolute).value("prismatic", JointType::Prismatic);

  py::class_<IKResult>(m, "IKResult", "Result of Robot.ik.")
      .def_readonly("q", &IKResult::q, "Joint configuration (dof,), rad or m.")
      .def_readonly("success", &IKResult::success, "The whole pose reached within tolerance, inside the joint limits.")
      .def_readonly("position_reached", &IKResult::position_reached,
                    "The position reached within tolerance inside the limits (the orientation as close as found).")
      .def_readonly("orientation_residual", &IKResult::orientation_residual,
                    "Rotation vector (3,) of R_target R(q)^T in the base frame, rad: the rotation not reached.")
      .def_readonly("message", &IKResult::message, "What was not reached, in words; '' on success.")
      .def_readonly("position_error", &IKResult::position_error, "Tool position error, m.")
      .def_readonly("orientation_error", &IKResult::orientation_error, "Tool orientation error, rad.")
      .def_readonly("iterations", &IKResult::iterations, "LMA iterations over all restarts.")
      .def_readonly("restarts", &IKResult::restarts)
      .def("__repr__", [](const IKResult& r) {
        return "IKResult(success=" + std::string(r.success ? "True" : "False") +
               ", position_reached=" + std::string(r.position_reached ? "True" : "False") +
               ", position_error=" + std::to_string(r.position_error) + ", orientation_error=" +
               std::to_string(r.orientation_error) + ", iterations=" + std::to_string(r.iterations) + ")";
      });

  py::class_<Robot>(m, "Robot", "A serial chain (KDL) from a DH table or a URDF file.")
      .def_static(
          "from_dh",
          [](py::object a, py::object alpha, py::object d, py::object offset, bool modified, py::object tool,
             py::object joint_limits, py::object joint_types, const std::string& name) {
            const Vec av = to_vec(a, "a"), alv = to_vec(alpha, "alpha"), dv = to_vec(d, "d");
            const Eigen::Index n = av.size();
            if (alv.size() != n || dv.size() != n)
              throw std::invalid_argument("dh: expected a, alpha and d of the same length, got lengths " + std::to_string(n) + ", " +
                                          std::to_string(alv.size()) + ", " + std::to_string(dv.size()));
            Vec ov = offset.is_none() ? Vec::Zero(n) : to_vec(offset, "offset");
            if (ov.size() != n)
              throw std::invalid_argument("offset: expected length " + std::to_string(n) + " like a, got " + std::to_string(ov.size()));
            std::vector<JointType> types(n, JointType::Revolute);
            if (!joint_types.is_none()) {
              std::string codes;
              if (py::isinstance<py::str>(joint_types)) {
                codes = joint_types.cast<std::string>();
              } else {
                for (auto item : joint_types) codes += std::string(py::str(item)).substr(0, 1);
              }
              if (static_cast<Eigen::Index>(codes.size()) != n)
                throw std::invalid_argument("joint_types: expected " + std::to_string(n) + " entries ('R' or 'P'), got " + std::to_string(codes.size()));
              for (Eigen::Index i = 0; i < n; ++i) {
                const char c = static_cast<char>(std::toupper(codes[i]));
                if (c == 'R') types[i] = JointType::Revolute;
                else if (c == 'P') types[i] = JointType::Prismatic;
                else throw std::invalid_argument("joint_types: expected 'R' (revolute) or 'P' (prismatic), got '" + std::string(1, codes[i]) + "'");
              }
            }
            std::vector<DHRow> rows(n);
            for (Eigen::Index i = 0; i < n; ++i) rows[i] = DHRow{av[i], alv[i], dv[i], ov[i], types[i]};
            std::optional<Mat> lim;
            if (!joint_limits.is_none()) lim = to_mat(joint_limits, "joint_limits", n, 2);
            return Robot::from_dh(rows, modified, optional_transform(tool, "tool"), lim, name);
          },
          py::arg("a"), py::arg("alpha"), py::arg("d"), py::arg("offset") = py::none(), py::arg("modified") = false,
          py::arg("tool") = py::none(), py::arg("joint_limits") = py::none(), py::arg("joint_types") = py::none(),
          py::arg("name") = "dh",
          R"doc(Robot from a DH table (m, rad).

Standard: T_i = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i); modified=True is Craig's
T_i = Rx(alpha_i) Tx(a_i) Rz(q_i + offset_i) Tz(d_i). A prismatic joint ("P" in joint_types)
moves along z: Rz(offset_i) Tz(q_i + d_i) ... . tool: fixed 4x4 after the last joint.
joint_limits: (dof, 2), default [-pi, pi] (revolute) and [-1, 1] m (prismatic).)doc")
      .def_static(
          "from_urdf",
          [](py::object path_obj, const std::string& base_link, const std::string& tip_link, py::object tool,
             py::object xacro_args, py::object package_path, py::object trust_xacro) {
            const std::string path = py::str(py::module_::import("os").attr("fspath")(path_obj));
            const auto tool_m = optional_transform(tool, "tool");
            const bool xacro = path.size() >= 6 && path.compare(path.size() - 6, 6, ".xacro") == 0;
            if (!xacro && xacro_args.is_none()) return Robot::from_urdf(path, base_link, tip_link, tool_m);
            // xacro runs in Python (the xacro package from PyPI): vsplan.urdf.read expands it.
            const py::object desc =
                py::module_::import("vsplan.urdf").attr("read")(path, xacro_args, package_path, trust_xacro);
            return Robot::from_urdf_string(desc.attr("xml").cast<std::string>(), base_link, tip_link, tool_m,
                                           desc.attr("source").cast<std::string>());
          },
          py::arg("path"), py::arg("base_link"), py::arg("tip_link"), py::arg("tool") = py::none(),
          py::arg("xacro_args") = py::none(), py::arg("package_path") = py::none(), py::arg("trust_xacro") = py::none(),
          R"doc(Robot from the chain base_link -> tip_link of a URDF file (urdfdom). Limits from the URDF.

A path ending in .xacro is expanded first with the xacro package (pip install 'vsplan[xacro]'):
xacro_args {name: value} sets its <xacro:arg> values; $(find pkg) and package://pkg/ resolve
through package_path (a path, a list, or an os.pathsep-separated string), else the environment's
VSPLAN_PACKAGE_PATH, else ROS_PACKAGE_PATH. The expansion is safe (no code, no environment, no
file outside the file's folder and the package path) unless trust_xacro=True (docs/security.md).
Mesh files are not needed (missing ones are noted in
the 'vsplan.urdf' log). A link name not in the file is answered with the closest names.)doc")
      .def_static(
          "from_urdf_string",
          [](const std::string& xml, const std::string& base_link, const std::string& tip_link, py::object tool) {
            return Robot::from_urdf_string(xml, base_link, tip_link, optional_transform(tool, "tool"));
          },
          py::arg("xml"), py::arg("base_link"), py::arg("tip_link"), py::arg("tool") = py::none(),
          "Robot from URDF text.")
      .def_property_readonly("dof", &Robot::dof, "Number of movable joints.")
      .def_property_readonly("name", &Robot::name)
      .def_property_readonly("joint_limits", &Robot::joint_limits, "(dof, 2) lower and upper limits, rad or m.")
      .def_property_readonly(
          "joint_speed_limits",
          [](const Robot& r) -> py::object {
            if (r.joint_speed_limits().size() == 0) return py::none();
            return py::cast(Vec(r.joint_speed_limits()));
          },
          "(dof,) the speed limits the robot description gives (a URDF's <limit velocity>), rad/s or m/s; "
          "None when it gives none for some joint (DH chains). The online controllers use them when "
          "their settings name no limit.")
      .def_property_readonly("joint_names", &Robot::joint_names)
      .def_property_readonly("joint_types", [](const Robot& r) {
        std::string s;
        for (auto t : r.joint_types()) s += t == JointType::Revolute ? 'R' : 'P';
        return s;
      }, "One letter a joint, base to tip: 'R' revolute (URDF revolute or continuous), 'P' prismatic.")
      .def_property_readonly("tool", &Robot::tool, "Fixed 4x4 tool transform after the last joint.")
      .def("with_tool", [](const Robot& r, py::object tool) { return r.with_tool(to_transform(tool, "tool")); }, py::arg("tool"),
           "A copy of this robot with another tool transform.")
      .def("with_joint_limits", [](const Robot& r, py::object lim) { return r.with_joint_limits(to_mat(lim, "joint_limits", r.dof(), 2)); },
           py::arg("joint_limits"), "A copy with other joint limits (dof, 2).")
      .def("fk", [](const Robot& r, py::object q) { return r.fk(to_vec(q, "q", r.dof())); }, py::arg("q"),
           "Base -> tool transform (4, 4) at q (dof,).")
      .def("jacobian", [](const Robot& r, py::object q) { return r.jacobian(to_vec(q, "q", r.dof())); }, py::arg("q"),
           "Geometric Jacobian (6, dof) in the base frame at the tool point, rows [v; w].")
      .def(
          "joint_frames",
          [](const Robot& r, py::object q) {
            const std::vector<Mat4> frames = r.joint_frames(to_vec(q, "q", r.dof()));
            py::array_t<double> out({static_cast<py::ssize_t>(frames.size()), py::ssize_t(4), py::ssize_t(4)});
            auto v = out.mutable_unchecked<3>();
            for (size_t k = 0; k < frames.size(); ++k)
              for (int i = 0; i < 4; ++i)
                for (int j = 0; j < 4; ++j) v(k, i, j) = frames[k](i, j);
            return out;
          },
          py::arg("q"),
          R"doc(Base-frame pose of each joint's frame at q: (dof, 4, 4).

Frame i is placed by q_1..q_i (its own motion included). Its z axis is joint i's unit axis
(positive q turns right-handed about it, or slides along it) and its origin lies on the axis.
fk(q) == joint_frames(q)[-1] @ flange_from_last_joint @ tool.)doc")
      .def_property_readonly("flange_from_last_joint", &Robot::flange_from_last_joint,
                             "Fixed (4, 4) transform from the last joint's frame (see joint_frames) to the flange.")
      .def(
          "ik",
          [](const Robot& r, py::object T, py::object q_seed, std::uint64_t seed, int max_restarts, double tolerance) {
            Mat4 Tm = to_transform(T, "T");
            Vec qs = to_vec(q_seed, "q_seed", r.dof());
            py::gil_scoped_release release;
            return r.ik(Tm, qs, seed, max_restarts, tolerance);
          },
          py::arg("T"), py::arg("q_seed"), py::arg("seed") = 0, py::arg("max_restarts") = 50, py::arg("tolerance") = 1e-7,
          "Inverse kinematics of the pose T (KDL LMA) from q_seed, then seeded random restarts inside the limits.")
      .def("within_limits", [](const Robot& r, py::object q) { return r.within_limits(to_vec(q, "q", r.dof())); }, py::arg("q"))
      .def("recipe", &Robot::recipe,
           "The robot as text Robot.from_recipe rebuilds bit for bit (how it was built, its tool and limits).")
      .def_static("from_recipe", &Robot::from_recipe, py::arg("recipe"), "The robot Robot.recipe() described.")
      .def(py::pickle([](const Robot& r) { return py::make_tuple(r.recipe()); },
                      [](const py::tuple& t) {
                        if (t.size() != 1) throw std::invalid_argument("Robot pickle: expected (recipe,)");
                        return Robot::from_recipe(t[0].cast<std::string>());
                      }))
      .def("__repr__", [](const Robot& r) { return "Robot('" + r.name() + "', dof=" + std::to_string(r.dof()) + ")"; });

  m.def(
      "urdf_links",
      [](const std::string& xml, const std::string& source) {
        py::list out;
        for (const auto& l : urdf_links(xml, source))
          out.append(py::make_tuple(l.name, l.parent, l.joint, l.joint_type, l.problem));
        return out;
      },
      py::arg("xml"), py::arg("source") = "<string>",
      "The links of URDF text, depth first from the root: list of (link, parent, joint, joint_type, problem),\n"
      "parent, joint and joint_type '' for the root; problem: why Robot.from_urdf refuses a chain through\n"
      "the joint ('' when it can model it). Errors (not a tree: several parents, a closed loop) name\n"
      "`source` and the line.");
  m.def("model_names", &model_names, "Names of the robot models compiled into the engine.");
  m.def("load_model", &load_model, py::arg("name"), "A compiled-in robot model by name.");
}

}  // namespace vsplan::py_bindings
