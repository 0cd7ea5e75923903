#include "vsplan/tracker.hpp"

#include <cmath>
#include <limits>

#include "bindings.hpp"
#include "tracker_settings.hpp"
#include "vsplan/montecarlo.hpp"
#include "vsplan/plant.hpp"

namespace vsplan::py_bindings {

namespace {

// A number (every joint) or a vector of joint limits; None = no limit.
Vec limit_from_python(py::handle obj, const char* name) {
  if (obj.is_none()) return Vec();
  if (py::isinstance<py::float_>(obj) || py::isinstance<py::int_>(obj)) return Vec::Constant(1, obj.cast<double>());
  return to_vec(obj, name);
}

py::object optional_vec(const Vec& v) {
  if (v.size() == 0) return py::none();
  return py::cast(v);
}

double gate_from_probability(double p) {
  if (!(p > 0 && p <= 1))
    throw std::invalid_argument("gate_probability: expected a probability in (0, 1], got " + std::to_string(p));
  return p == 1.0 ? std::numeric_limits<double>::infinity() : chi_square6_quantile(p);
}

void set_field(TrackerSettings& s, const std::string& key, py::handle v) {
  if (key == "alpha") s.alpha = v.cast<double>();
  else if (key == "beta") s.beta = v.cast<double>();
  else if (key == "P0") s.P0 = v.is_none() ? std::optional<Mat>() : std::optional<Mat>(to_mat(v, "P0"));
  else if (key == "max_joint_speed") s.max_joint_speed = limit_from_python(v, "max_joint_speed");
  else if (key == "max_joint_accel") s.max_joint_accel = limit_from_python(v, "max_joint_accel");
  else if (key == "gate_probability") s.gate_threshold = gate_from_probability(v.cast<double>());
  else if (key == "gate_threshold") s.gate_threshold = v.cast<double>();
  else if (key == "abort_deviation") s.abort_deviation = v.cast<double>();
  else if (key == "initial_command") s.initial_command = v.is_none() ? Vec() : to_vec(v, "initial_command");
  else if (key == "check_limits") s.check_limits = v.cast<bool>();
  else
    throw std::invalid_argument(key + ": not a tracker setting; expected one of " + kTrackerSettingsDoc);
}

}  // namespace

const char* const kTrackerSettingsDoc =
    "alpha, beta, P0, max_joint_speed, max_joint_accel, gate_probability, gate_threshold, abort_deviation, "
    "initial_command, check_limits";

TrackerSettings settings_from_python(py::handle settings, const py::dict& kw) {
  TrackerSettings s;
  if (!settings.is_none()) {
    if (!py::isinstance<TrackerSettings>(settings))
      throw std::invalid_argument("settings: expected a vsplan.TrackerSettings or None, got " +
                                  std::string(py::str(py::type::of(settings).attr("__name__"))));
    s = settings.cast<TrackerSettings>();
  }
  if (kw.contains("gate_probability") && kw.contains("gate_threshold") && !kw["gate_probability"].is_none() &&
      !kw["gate_threshold"].is_none())
    throw std::invalid_argument("gate_threshold: give the gate as gate_probability or as gate_threshold, not both");
  for (auto item : kw) {
    const std::string key = py::str(item.first);
    // None keeps the setting (the P0 / limit defaults are None as well).
    if (item.second.is_none() && key != "P0" && key != "max_joint_speed" && key != "max_joint_accel" &&
        key != "initial_command")
      continue;
    try {
      set_field(s, key, item.second);
    } catch (const py::cast_error&) {
      throw std::invalid_argument(key + ": expected a number, got " +
                                  std::string(py::str(py::type::of(item.second).attr("__name__"))));
    }
  }
  return s;
}

void bind_tracker(py::module_& m) {
  m.def("chi_square6_quantile", &chi_square6_quantile, py::arg("p"),
        "The p-quantile of the chi-square distribution with 6 degrees of freedom (the gate).");
  m.def("chi_square6_cdf", &chi_square6_cdf, py::arg("x"), "P(X <= x) for X ~ chi-square(6).");
  m.attr("DEFAULT_GATE_PROBABILITY") = kDefaultGateProbability;
  m.attr("DEFAULT_ABORT_DEVIATION") = kDefaultAbortDeviation;

  py::class_<TrackerSettings>(m, "TrackerSettings", R"doc(Everything that defines the tracker (the closed loop of
CaptureController, vsplan.simulate and vsplan.execute) besides the model and the trajectory.

alpha, beta : LQR weights, C = alpha I, D = beta I
P0 : (dof, dof) initial estimate covariance, rad^2 (None: diag(joint_noise_std^2))
max_joint_speed : joint speed limits of the command, rad/s, a number or (dof,) (None: none)
max_joint_accel : joint acceleration limits of the command, rad/s^2, a number or (dof,) (None: none)
gate_probability : the gate is the chi-square(6) quantile of this (1.0: no gate); sets gate_threshold
gate_threshold : the gate as a squared Mahalanobis distance of the innovation
abort_deviation : abort when max |estimated deviation| exceeds this, rad (inf: never); the
    command is then ramped to zero within max_joint_accel
initial_command : (dof,) the command before the first step, rad/s (None: zeros, at rest)
check_limits : refuse a trajectory outside the joint limits or faster than the speed and
    acceleration limits (False only to analyse such a trajectory))doc")
      .def(py::init([](py::kwargs kw) { return settings_from_python(py::none(), kw); }),
           "TrackerSettings(**fields): the defaults with the given fields.")
      .def_readwrite("alpha", &TrackerSettings::alpha)
      .def_readwrite("beta", &TrackerSettings::beta)
      .def_property(
          "P0", [](const TrackerSettings& s) -> py::object { return s.P0 ? py::cast(*s.P0) : py::none(); },
          [](TrackerSettings& s, py::handle v) { set_field(s, "P0", v); })
      .def_property(
          "max_joint_speed", [](const TrackerSettings& s) { return optional_vec(s.max_joint_speed); },
          [](TrackerSettings& s, py::handle v) { set_field(s, "max_joint_speed", v); })
      .def_property(
          "max_joint_accel", [](const TrackerSettings& s) { return optional_vec(s.max_joint_accel); },
          [](TrackerSettings& s, py::handle v) { set_field(s, "max_joint_accel", v); })
      .def_readwrite("gate_threshold", &TrackerSettings::gate_threshold)
      .def_property(
          "gate_probability", [](const TrackerSettings& s) { return chi_square6_cdf(s.gate_threshold); },
          [](TrackerSettings& s, double p) { s.gate_threshold = gate_from_probability(p); })
      .def_readwrite("abort_deviation", &TrackerSettings::abort_deviation)
      .def_property(
          "initial_command", [](const TrackerSettings& s) { return optional_vec(s.initial_command); },
          [](TrackerSettings& s, py::handle v) { set_field(s, "initial_command", v); })
      .def_readwrite("check_limits", &TrackerSettings::check_limits)
      .def("replace", [](const TrackerSettings& s, py::kwargs kw) { return settings_from_python(py::cast(s), kw); },
           "A copy with the given fields changed.")
      .def("validate", &TrackerSettings::validate, py::arg("dof"),
           "Raises ValueError naming the field unless consistent with dof joints.")
      .def("__repr__", [](const TrackerSettings& s) {
        auto lim = [](const Vec& v) {
          if (v.size() == 0) return std::string("None");
          std::string out = "[";
          for (Eigen::Index i = 0; i < v.size(); ++i) out += (i ? ", " : "") + std::to_string(v[i]);
          return out + "]";
        };
        return "TrackerSettings(alpha=" + std::to_string(s.alpha) + ", beta=" + std::to_string(s.beta) +
               ", P0=" + (s.P0 ? "(given)" : "None") + ", max_joint_speed=" + lim(s.max_joint_speed) +
               ", max_joint_accel=" + lim(s.max_joint_accel) + ", gate_threshold=" + std::to_string(s.gate_threshold) +
               ", abort_deviation=" + std::to_string(s.abort_deviation) + ", check_limits=" +
               (s.check_limits ? "True" : "False") + ")";
      });

  py::class_<GaussianPlant>(m, "GaussianPlant", R"doc(The simulated world of docs/method.md s.1 (the engine behind
vsplan.arm.SimulatedArm and the Monte Carlo): true joints x_t = x_{t-1} + tau u + m_t, and the
camera's measurement at the true state (none where it does not see the target), with faults to
inject. Every draw of run `run` comes from the stream (seed, run), as in vsplan.simulate.)doc")
      .def(py::init([](const Model& model, bool motion_noise, bool measurement_noise, double dropout_rate,
                       double outlier_rate, double outlier_size, std::vector<int> dropout_steps,
                       std::vector<int> outlier_steps, int stale_from, py::object target_offset) {
             PlantFaults f;
             f.dropout_rate = dropout_rate;
             f.outlier_rate = outlier_rate;
             f.outlier_size = outlier_size;
             f.dropout_steps = std::move(dropout_steps);
             f.outlier_steps = std::move(outlier_steps);
             f.stale_from = stale_from;
             auto p = std::make_unique<GaussianPlant>(model, motion_noise, measurement_noise, f);
             p->set_recording(true);
             if (!target_offset.is_none()) p->set_target_offset(to_transform(target_offset, "target_offset"));
             return p;
           }),
           py::arg("model"), py::arg("motion_noise") = true, py::arg("measurement_noise") = true,
           py::arg("dropout_rate") = 0.0, py::arg("outlier_rate") = 0.0, py::arg("outlier_size") = 0.2,
           py::arg("dropout_steps") = std::vector<int>(), py::arg("outlier_steps") = std::vector<int>(),
           py::arg("stale_from") = -1, py::arg("target_offset") = py::none())
      .def(
          "start",
          [](GaussianPlant& p, py::handle q_start, py::handle P0, std::uint64_t seed, std::uint64_t run) {
            const Vec q = to_vec(q_start, "q_start", p.dof());
            Mat S;
            if (!P0.is_none()) {
              const Mat P = to_mat(P0, "P0", p.dof(), p.dof());
              check::spd(P, p.dof(), "P0");
              S = symmetric_sqrt(P);
            }
            p.start(q, S, seed, run);
          },
          py::arg("q_start"), py::arg("P0") = py::none(), py::arg("seed") = 0, py::arg("run") = 0,
          "Start run `run` of `seed` at q_start + a draw from N(0, P0) (None: exactly q_start).")
      .def(
          "measure",
          [](GaussianPlant& p) -> py::object {
            Vec6 z;
            if (!p.measure(z)) return py::none();
            return py::cast(Vec(z));
          },
          "The camera's pose6 of the target at the true state (6,), or None when there is none.")
      .def(
          "apply", [](GaussianPlant& p, py::handle u) { p.apply(to_vec(u, "qd", p.dof())); }, py::arg("qd"),
          "Hold joint velocities qd (dof,) rad/s for one period.")
      .def("set_joints", [](GaussianPlant& p, py::handle q) { p.set_joints(to_vec(q, "q", p.dof())); }, py::arg("q"))
      .def_property_readonly("joints", [](const GaussianPlant& p) { return Vec(p.joints()); }, "True joints (dof,), rad.")
      .def_property_readonly(
          "actuator_state", [](const GaussianPlant& p) { return Vec(p.actuator_state()); },
          "A lagged actuator's second states (dof,): a servo's position targets (rad) or a drive's velocities\n"
          "(rad/s); empty for the integrator (docs/method.md s.20).")
      .def_property_readonly("tool_pose", [](const GaussianPlant& p) { return Mat4(p.tool_pose()); },
                             "True tool pose bTe (4, 4).")
      .def_property_readonly("target", [](const GaussianPlant& p) { return Mat4(p.target()); },
                             "The true target bTo of this run (4, 4): the model's moved by target_offset, or by a\n"
                             "draw from the model's target prior at start() (docs/method.md s.12).")
      .def_property_readonly("finite", &GaussianPlant::finite)
      .def_property_readonly("frames", &GaussianPlant::frames, "Frames measured since start.")
      .def_property_readonly("dof", &GaussianPlant::dof)
      .def_property_readonly("tau", &GaussianPlant::tau)
      .def_property_readonly(
          "events",
          [](const GaussianPlant& p) {
            py::list out;
            for (const auto& e : p.events()) out.append(py::make_tuple(e.first, frame_event_name(e.second)));
            return out;
          },
          "(frame, 'dropout' | 'outlier' | 'stale' | 'lost') since start.");
}

}  // namespace vsplan::py_bindings
