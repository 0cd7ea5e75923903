// Bindings of scenario_file.hpp: the one scenario reader, called by vsplan.scenario, and the
// trajectory CSV reader, the roll-pitch-yaw convention and the shipped model table it uses.
#include "vsplan/scenario_file.hpp"
#include "vsplan/files.hpp"

#include "bindings.hpp"

namespace vsplan::py_bindings {

namespace {

std::string data_dir_or_default(const py::object& data_dir) {
  return data_dir.is_none() ? default_data_dir() : py::str(data_dir).cast<std::string>();
}

// {section: {key: value}}, every section of the schema in its order (empty when nothing is set).
py::dict table_to_dict(const ScenarioTable& t) {
  py::dict out;
  for (const auto& key : scenario_keys()) {
    const std::string sec = key.substr(0, key.find('.'));
    const std::string name = key.substr(key.find('.') + 1);
    if (!out.contains(sec)) out[py::str(sec)] = py::dict();
    auto it = t.values.find(key);
    if (it != t.values.end()) out[py::str(sec)].cast<py::dict>()[py::str(name)] = py::cast(it->second);
  }
  return out;
}

py::dict spec_to_dict(const ScenarioSpec& s) {
  py::dict d;
  d["q_start"] = s.q_start;
  d["q_goal"] = s.q_goal ? py::cast(*s.q_goal) : py::none();
  d["tool"] = s.tool;
  d["hand_eye"] = s.hand_eye;
  d["target"] = s.target;
  py::dict noise;
  noise["k_xy"] = s.noise.k_xy;
  noise["k_z"] = s.noise.k_z;
  noise["k_rxy"] = s.noise.k_rxy;
  noise["k_rz"] = s.noise.k_rz;
  noise["floor_t"] = s.noise.floor_t;
  noise["floor_r"] = s.noise.floor_r;
  d["camera_noise"] = noise;
  // The scenario's camera (EyeInHandCamera or PointCamera), shared with its model.
  d["camera"] = s.model ? py::cast(std::const_pointer_cast<Camera>(s.model->camera_ptr())) : py::none();
  d["joint_noise_std"] = s.joint_noise_std;
  d["tau"] = s.tau;
  d["actuator"] = py::cast(s.actuator);
  d["hold_s"] = s.hold_s >= 0 ? py::cast(s.hold_s) : py::none();
  d["max_joint_speed"] = s.max_joint_speed.size() ? py::cast(s.max_joint_speed) : py::none();
  d["max_joint_accel"] = s.max_joint_accel.size() ? py::cast(s.max_joint_accel) : py::none();
  d["alpha"] = s.alpha;
  d["beta"] = s.beta;
  d["gate_probability"] = s.gate_probability;
  d["abort_deviation"] = s.abort_deviation;
  d["P0"] = s.P0;
  d["box_half_width"] = Vec(s.box_half_width);
  d["box_half_angle"] = s.box_half_angle ? py::cast(Vec(*s.box_half_angle)) : py::none();
  d["box_orientation"] = Mat(s.box_orientation);
  d["target_prior_std"] = Vec(s.target_prior_std);
  d["target_offset"] = s.target_offset ? py::cast(Vec(*s.target_offset)) : py::none();
  d["seed"] = s.seed;
  return d;
}

}  // namespace

void bind_scenario_file(py::module_& m) {
  py::class_<ScenarioTable>(m, "ScenarioTable", "A scenario file checked against the schema, defaults filled in (file units).")
      .def_readonly("source", &ScenarioTable::source, "The file (or name) it came from.")
      .def_readonly("lines", &ScenarioTable::lines, "'section.key' -> line in the file, for the keys it gives.")
      .def("to_dict", &table_to_dict, "{section: {key: value}} in the schema's order, file units.")
      .def("__repr__", [](const ScenarioTable& t) { return "<ScenarioTable " + t.source + ">"; });

  m.def(
      "read_regular_file",
      [](const std::string& path, const std::string& what, std::size_t max_bytes) {
        std::string data;
        {
          py::gil_scoped_release release;
          data = read_regular_file(path, what, max_bytes);
        }
        return py::bytes(data);
      },
      py::arg("path"), py::arg("what"), py::arg("max_bytes"),
      "The bytes of a regular file of at most max_bytes (the engine's bounded reader: a FIFO, a device or a "
      "folder is refused at once); ValueError naming the file and what it should be otherwise.");
  m.def("scenario_schema", &scenario_schema, "The scenario schema (TOML text), as compiled into the engine.");
  m.def("scenario_keys", &scenario_keys, "Every 'section.key' of the scenario schema, in order.");
  m.def("read_scenario_table", &read_scenario_table, py::arg("text"), py::arg("source") = "<string>",
        py::arg("with_lines") = true,
        R"doc(Parse scenario TOML and check it against the schema (keys, types, lengths, ranges).

Raises ValueError "<source>:<line>: <section.key>: <problem>" on the first problem in the file.)doc");
  m.def("load_scenario_table", &load_scenario_table, py::arg("path"),
        "read_scenario_table of a file: only a regular file of at most 1 MiB is read.");
  m.def(
      "scenario_robot",
      [](const ScenarioTable& t, const std::string& base_dir, const py::object& data_dir, std::optional<std::string> urdf_xml) {
        return scenario_robot(t, base_dir, data_dir_or_default(data_dir), urdf_xml);
      },
      py::arg("table"), py::arg("base_dir") = ".", py::arg("data_dir") = py::none(), py::arg("urdf_xml") = py::none(),
      "The scenario's arm with its tool: robot.model (a shipped model) or robot.urdf (relative to base_dir);\n"
      "urdf_xml: the expanded text of a .xacro robot.urdf.");
  m.def(
      "scenario_spec", [](const ScenarioTable& t, const Robot& robot) { return spec_to_dict(scenario_spec(t, robot)); },
      py::arg("table"), py::arg("robot"),
      "The checks that need the arm and the scenario's values in SI units (m, rad, s), as a dict.");
  m.def("default_data_dir", &default_data_dir, "The folder of the shipped data the engine found ('' if none).");
  m.def(
      "shipped_model_names", [](const py::object& d) { return shipped_model_names(data_dir_or_default(d)); },
      py::arg("data_dir") = py::none(), "Every shipped robot model: the compiled-in DH models and <data_dir>/models/*.toml.");
  m.def(
      "shipped_model_urdf", [](const std::string& name, const py::object& d) { return shipped_model_urdf(name, data_dir_or_default(d)); },
      py::arg("name"), py::arg("data_dir") = py::none(), "The URDF file behind a shipped URDF model.");
  m.def(
      "load_shipped_model",
      [](const std::string& name, const py::object& d) { return load_shipped_model(name, data_dir_or_default(d)); },
      py::arg("name"), py::arg("data_dir") = py::none(), "A shipped robot model by name.");
  m.def(
      "rpy_to_matrix", [](py::handle rpy) { return rpy_to_matrix(to_vec(rpy, "rpy", 3)); }, py::arg("rpy"),
      "Rotation (3, 3) from roll, pitch, yaw (rad) about fixed x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll).");
  m.def("read_trajectory_csv", &read_trajectory_csv, py::arg("path"), py::arg("dof"), py::arg("tau"),
        R"doc(A trajectory CSV (t_s,q1_rad,... as vsplan writes it, or dof columns of rad) -> (l+1, dof).

Raises ValueError naming the file and the line.)doc");
}

}  // namespace vsplan::py_bindings
