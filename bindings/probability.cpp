#include "vsplan/probability.hpp"

#include "bindings.hpp"
#include "vsplan/lqg.hpp"

namespace vsplan::py_bindings {

namespace {

// A bound may be +-inf (an open side of the box), so it does not go through to_vec's
// finiteness check; NaN and lower > upper are rejected by the engine, naming the argument.
Vec to_bound(py::handle obj, const std::string& name, Eigen::Index n) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (const py::error_already_set&) {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>();
  }
  if (!a) throw std::invalid_argument(name + ": expected an array of numbers of length " + std::to_string(n));
  if (a.ndim() != 1)
    throw std::invalid_argument(name + ": expected a 1-D array of length " + std::to_string(n) + ", got " + std::to_string(a.ndim()) + "-D");
  if (a.shape(0) != n)
    throw std::invalid_argument(name + ": expected length " + std::to_string(n) + " like mean, got length " + std::to_string(a.shape(0)));
  return Eigen::Map<const Vec>(a.data(), n);
}

// A half width may be one number for all three axes.
Vec3 to_half_width(py::handle obj) {
  if (py::isinstance<py::float_>(obj) || py::isinstance<py::int_>(obj)) return Vec3::Constant(obj.cast<double>());
  return to_vec(obj, "half_width", 3);
}

ProbabilityMethod method_of(const std::string& name) { return parse_probability_method(name); }

// half_angle: None, one number for all three axes, or (3,) rad.
std::optional<Vec3> to_half_angle(py::handle obj) {
  if (obj.is_none()) return std::nullopt;
  if (py::isinstance<py::float_>(obj) || py::isinstance<py::int_>(obj)) return Vec3::Constant(obj.cast<double>());
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (const py::error_already_set&) {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>();
  }
  // NaN is checked by the engine (naming half_angle), not by to_vec's finiteness check.
  if (!a || a.ndim() != 1 || a.shape(0) != 3)
    throw std::invalid_argument("half_angle: expected None, one number or an array of length 3 (rad, each > 0)");
  return Vec3(Eigen::Map<const Vec3>(a.data()));
}

Mat3 to_orientation(py::handle obj) {
  if (obj.is_none()) return Mat3::Identity();
  return to_mat(obj, "orientation", 3, 3);
}

ToleranceBox make_box(py::handle center, py::handle half_width, py::handle half_angle, py::handle orientation) {
  return ToleranceBox(to_vec(center, "center", 3), to_half_width(half_width), to_half_angle(half_angle),
                      to_orientation(orientation));
}

py::object half_angle_of(const ToleranceBox& b) { return b.half_angle ? py::cast(Vec3(*b.half_angle)) : py::none(); }

}  // namespace

void bind_probability(py::module_& m) {
  py::class_<ToleranceBox>(m, "ToleranceBox", "Axis-aligned tolerance box center +- half_width in the base frame, m.")
      .def(py::init(&make_box), py::arg("center"), py::arg("half_width"), py::arg("half_angle") = py::none(),
           py::arg("orientation") = py::none(),
           R"doc(center (3,) m; half_width (3,) m or one number for all axes, each > 0.

half_angle: None (position only), or limits (3,) rad (or one number for all axes), each > 0, on
the rotation vector e of orientation' R_tool, |e_i| <= half_angle_i (docs/method.md s.11).
orientation (3, 3): the rotation whose axes e is taken about (the target frame's; default identity).)doc")
      .def_property_readonly("center", [](const ToleranceBox& b) { return Vec3(b.center); }, "(3,) m.")
      .def_property_readonly("half_width", [](const ToleranceBox& b) { return Vec3(b.half_width); }, "(3,) m.")
      .def_property_readonly("half_angle", &half_angle_of, "(3,) rad, or None for a position-only box.")
      .def_property_readonly("orientation", [](const ToleranceBox& b) { return Mat3(b.orientation); },
                             "(3, 3): the axes of the rotation error.")
      .def_property_readonly("has_angles", &ToleranceBox::has_angles, "Whether the box limits the rotation error.")
      .def_property_readonly("dimension", &ToleranceBox::dimension, "3 (position) or 6 (position and rotation error).")
      .def_property_readonly("lower", &ToleranceBox::lower, "center - half_width, (3,) m.")
      .def_property_readonly("upper", &ToleranceBox::upper, "center + half_width, (3,) m.")
      .def_property_readonly("lower_bounds", &ToleranceBox::lower_bounds,
                             "The test's lower bounds, (dimension,): [center - half_width; -half_angle].")
      .def_property_readonly("upper_bounds", &ToleranceBox::upper_bounds,
                             "The test's upper bounds, (dimension,): [center + half_width; half_angle].")
      .def(
          "contains",
          [](const ToleranceBox& b, py::object p) {
            py::array a = py::array::ensure(p);
            if (a && a.ndim() == 2) return b.contains(Mat4(to_transform(p, "p")));
            return b.contains(Vec3(to_vec(p, "p", 3)));
          },
          py::arg("p"),
          "True if p lies inside the box (faces included): a point (3,) m (the position test), or a tool pose\n"
          "(4, 4) (the position and, when the box has angles, the rotation error within half_angle).")
      .def(
          "rotation_error",
          [](const ToleranceBox& b, py::object R) {
            const Mat m = to_mat(R, "R", -1, -1);
            if (m.rows() == 4 && m.cols() == 4) return b.rotation_error(Mat4(to_transform(R, "R")).topLeftCorner<3, 3>());
            if (m.rows() != 3 || m.cols() != 3) throw std::invalid_argument("R: expected a (3, 3) rotation or a (4, 4) pose");
            return b.rotation_error(Mat3(m));
          },
          py::arg("R"), "The rotation vector of orientation' R (3,) rad, for a rotation (3, 3) or a pose (4, 4).")
      .def(py::pickle(
          [](const ToleranceBox& b) {
            return py::make_tuple(Vec3(b.center), Vec3(b.half_width), half_angle_of(b), Mat3(b.orientation));
          },
          [](py::tuple t) {
            if (t.size() != 2 && t.size() != 4)
              throw std::invalid_argument("ToleranceBox state: expected (center, half_width[, half_angle, orientation])");
            if (t.size() == 2) return ToleranceBox(to_vec(t[0], "center", 3), to_vec(t[1], "half_width", 3));
            return make_box(t[0], t[1], t[2], t[3]);
          }))
      .def("__repr__", [](const ToleranceBox& b) {
        auto v = [](const Vec3& x) {
          return "[" + std::to_string(x[0]) + ", " + std::to_string(x[1]) + ", " + std::to_string(x[2]) + "]";
        };
        std::string r = "ToleranceBox(center=" + v(b.center) + ", half_width=" + v(b.half_width);
        if (b.half_angle) r += ", half_angle=" + v(*b.half_angle);
        if (!b.orientation.isIdentity(0.0)) r += ", orientation=<rotation>";
        return r + ")";
      });

  py::class_<TruncationStep>(m, "TruncationStep",
                             "One plane of the sequential truncation (docs/method.md s.6). Unpacks as (probability, mean, cov).")
      .def_readonly("axis", &TruncationStep::axis, "0, 1, 2 = x, y, z.")
      .def_readonly("side", &TruncationStep::side, "+1: y[axis] <= upper; -1: y[axis] >= lower.")
      .def_readonly("probability", &TruncationStep::probability, "Probability of this plane given the earlier ones.")
      .def_property_readonly("mean", [](const TruncationStep& s) { return Vec3(s.mean); }, "Truncated mean after the plane, (3,) m.")
      .def_property_readonly("cov", [](const TruncationStep& s) { return Mat3(s.cov); }, "Truncated covariance after the plane, (3, 3) m^2.")
      .def("__iter__", [](const TruncationStep& s) {
        return py::iter(py::make_tuple(s.probability, Vec3(s.mean), Mat3(s.cov)));
      })
      .def("__repr__", [](const TruncationStep& s) {
        return std::string("TruncationStep(axis=") + "xyz"[s.axis] + ", side=" + (s.side > 0 ? "'<= upper'" : "'>= lower'") +
               ", probability=" + std::to_string(s.probability) + ")";
      });

  py::class_<BoxProbability>(m, "BoxProbability", "Result of mvn_box_probability.")
      .def_readonly("value", &BoxProbability::value, "The probability.")
      .def_readonly("error", &BoxProbability::error, "About 3 standard errors of the randomized rule (0 when exact).")
      .def_readonly("evaluations", &BoxProbability::evaluations, "Integrand evaluations used.")
      .def("__float__", [](const BoxProbability& r) { return r.value; })
      .def("__repr__", [](const BoxProbability& r) {
        return "BoxProbability(value=" + std::to_string(r.value) + ", error=" + std::to_string(r.error) +
               ", evaluations=" + std::to_string(r.evaluations) + ")";
      });

  py::class_<TruncationStepN>(m, "TruncationStepN",
                              "One plane of the sequential truncation in n dimensions (docs/method.md s.6, s.11). "
                              "Unpacks as (probability, mean, cov).")
      .def_readonly("axis", &TruncationStepN::axis, "0..n-1 (a pose box: x, y, z, rx, ry, rz).")
      .def_readonly("side", &TruncationStepN::side, "+1: y[axis] <= upper; -1: y[axis] >= lower.")
      .def_readonly("probability", &TruncationStepN::probability, "Probability of this plane given the earlier ones.")
      .def_readonly("mean", &TruncationStepN::mean, "Truncated mean after the plane, (n,).")
      .def_readonly("cov", &TruncationStepN::cov, "Truncated covariance after the plane, (n, n).")
      .def("__iter__", [](const TruncationStepN& s) { return py::iter(py::make_tuple(s.probability, s.mean, s.cov)); })
      .def("__repr__", [](const TruncationStepN& s) {
        return "TruncationStepN(axis=" + std::to_string(s.axis) + ", side=" + (s.side > 0 ? "'<= upper'" : "'>= lower'") +
               ", probability=" + std::to_string(s.probability) + ")";
      });

  // The belief form first: pybind11 tries overloads in order and the (mean, cov) form takes any object.
  m.def(
      "success_probability",
      [](const Belief& belief, const ToleranceBox& box, const std::string& method, int t, std::uint64_t seed) {
        const ProbabilityMethod mt = method_of(method);
        py::gil_scoped_release release;
        return success_probability(belief, box, mt, t, seed);
      },
      py::arg("belief"), py::arg("box"), py::arg("method") = "exact", py::arg("t") = -1, py::arg("seed") = 0,
      R"doc(Probability that the tool ends in the box at step t (default -1: the end) of a Belief.

3-D (the position, ee_mean and ee_cov) for a box without half_angle; 6-D ([position; rotation
error about box.orientation], the belief's pose statistics, docs/method.md s.11) for a box with
half_angle. method and seed as below.)doc");

  m.def(
      "success_probability",
      [](py::object mean, py::object cov, const ToleranceBox& box, const std::string& method, std::uint64_t seed) {
        const int n = box.dimension();
        const Vec mu = to_vec(mean, "mean");
        if (mu.size() != n)
          throw std::invalid_argument("mean: expected length " + std::to_string(n) +
                                      (n == 6 ? " ([position; rotation error]) for a box with half_angle"
                                              : " (a position) for a box without half_angle") +
                                      ", got length " + std::to_string(mu.size()));
        const Mat P = to_mat(cov, "cov", n, n);
        const ProbabilityMethod mt = method_of(method);
        py::gil_scoped_release release;
        if (n == 3) return success_probability(Vec3(mu), Mat3(P), box, mt, seed);
        return pose_success_probability(Vec6(mu), Mat6(P), box, mt, seed);
      },
      py::arg("mean"), py::arg("cov"), py::arg("box"), py::arg("method") = "exact", py::arg("seed") = 0,
      R"doc(Probability that y ~ N(mean, cov) lies in the box.

mean (3,) m, cov (3, 3) m^2 symmetric positive semi-definite for a position box; mean (6,) and
cov (6, 6) of [position; rotation error] for a box with half_angle (docs/method.md s.11).
method: "exact" (the default everywhere; Genz, abs. error 1e-4), "truncation" (docs/method.md
s.6, planes x<=, x>=, y<=, y>=, z<=, z>= (then rx, ry, rz)) or "montecarlo"
(1e6 draws). seed: for the randomized methods.)doc");

  m.def(
      "truncation_steps",
      [](py::object mean, py::object cov, const ToleranceBox& box) -> py::object {
        if (box.has_angles()) {
          const Vec mu = to_vec(mean, "mean", 6);
          return py::cast(truncation_steps(mu, to_mat(cov, "cov", 6, 6), box.lower_bounds(), box.upper_bounds()));
        }
        return py::cast(truncation_steps(Vec3(to_vec(mean, "mean", 3)), Mat3(to_mat(cov, "cov", 3, 3)), box));
      },
      py::arg("mean"), py::arg("cov"), py::arg("box"),
      "The six planes of the sequential truncation (docs/method.md s.6) in the order x<=, x>=, y<=, y>=, z<=, z>=:\n"
      "a list of TruncationStep (probability, mean (3,), cov (3, 3); axis, side). Their probabilities multiply\n"
      "to success_probability(..., method=\"truncation\"). For a box with half_angle: mean (6,), cov (6, 6) and the\n"
      "twelve planes (then rx, ry, rz), a list of TruncationStepN (docs/method.md s.11).");

  m.def(
      "mvn_box_probability",
      [](py::object mean, py::object cov, py::object lower, py::object upper, double abs_tol, std::uint64_t seed,
         long max_evaluations) {
        const Vec mu = to_vec(mean, "mean");
        const Eigen::Index n = mu.size();
        const Mat P = to_mat(cov, "cov", n, n);
        const Vec lo = to_bound(lower, "lower", n), hi = to_bound(upper, "upper", n);
        py::gil_scoped_release release;
        return mvn_box_probability(mu, P, lo, hi, abs_tol, seed, max_evaluations);
      },
      py::arg("mean"), py::arg("cov"), py::arg("lower"), py::arg("upper"), py::arg("abs_tol") = 1e-4, py::arg("seed") = 0,
      py::arg("max_evaluations") = 2000000,
      R"doc(P(lower <= y <= upper) for y ~ N(mean, cov) in any dimension n.

Genz's separation of variables (with Genz-Bretz variable ordering) integrated by 8 random
shifts of a Fibonacci lattice (3-D) or a Richtmyer rule (other dimensions), the points
increased until 3 standard errors <= abs_tol or
max_evaluations are spent. Bounds may be +-inf; cov may be semi-definite. Seeded.
Returns BoxProbability (.value, .error, .evaluations).)doc");

  m.def(
      "mvn_box_probability_mc",
      [](py::object mean, py::object cov, py::object lower, py::object upper, long samples, std::uint64_t seed) {
        const Vec mu = to_vec(mean, "mean");
        const Eigen::Index n = mu.size();
        const Mat P = to_mat(cov, "cov", n, n);
        const Vec lo = to_bound(lower, "lower", n), hi = to_bound(upper, "upper", n);
        py::gil_scoped_release release;
        return mvn_box_probability_mc(mu, P, lo, hi, samples, seed);
      },
      py::arg("mean"), py::arg("cov"), py::arg("lower"), py::arg("upper"), py::arg("samples") = 1000000, py::arg("seed") = 0,
      "Monte Carlo of the Gaussian: the fraction of `samples` seeded draws inside [lower, upper].");
}

}  // namespace vsplan::py_bindings
