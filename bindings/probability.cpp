#include "vsplan/probability.hpp"

#include "bindings.hpp"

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

}  // namespace

void bind_probability(py::module_& m) {
  py::class_<ToleranceBox>(m, "ToleranceBox", "Axis-aligned tolerance box center +- half_width in the base frame, m.")
      .def(py::init([](py::object center, py::object half_width) {
             return ToleranceBox(to_vec(center, "center", 3), to_half_width(half_width));
           }),
           py::arg("center"), py::arg("half_width"),
           "center (3,) m; half_width (3,) m or one number for all axes, each > 0.")
      .def_property_readonly("center", [](const ToleranceBox& b) { return Vec3(b.center); }, "(3,) m.")
      .def_property_readonly("half_width", [](const ToleranceBox& b) { return Vec3(b.half_width); }, "(3,) m.")
      .def_property_readonly("lower", &ToleranceBox::lower, "center - half_width, (3,) m.")
      .def_property_readonly("upper", &ToleranceBox::upper, "center + half_width, (3,) m.")
      .def("contains", [](const ToleranceBox& b, py::object p) { return b.contains(to_vec(p, "p", 3)); }, py::arg("p"),
           "True if the point p (3,) m lies inside the box (faces included).")
      .def(py::pickle([](const ToleranceBox& b) { return py::make_tuple(Vec3(b.center), Vec3(b.half_width)); },
                      [](py::tuple t) {
                        if (t.size() != 2) throw std::invalid_argument("ToleranceBox state: expected (center, half_width)");
                        return ToleranceBox(to_vec(t[0], "center", 3), to_vec(t[1], "half_width", 3));
                      }))
      .def("__repr__", [](const ToleranceBox& b) {
        auto v = [](const Vec3& x) {
          return "[" + std::to_string(x[0]) + ", " + std::to_string(x[1]) + ", " + std::to_string(x[2]) + "]";
        };
        return "ToleranceBox(center=" + v(b.center) + ", half_width=" + v(b.half_width) + ")";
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

  m.def(
      "success_probability",
      [](py::object mean, py::object cov, const ToleranceBox& box, const std::string& method, std::uint64_t seed) {
        const Vec3 mu = to_vec(mean, "mean", 3);
        const Mat3 P = to_mat(cov, "cov", 3, 3);
        const ProbabilityMethod mt = method_of(method);
        py::gil_scoped_release release;
        return success_probability(mu, P, box, mt, seed);
      },
      py::arg("mean"), py::arg("cov"), py::arg("box"), py::arg("method") = "exact", py::arg("seed") = 0,
      R"doc(Probability that y ~ N(mean, cov) lies in the box.

mean (3,) m, cov (3, 3) m^2 symmetric positive semi-definite. method: "exact" (the default everywhere;
Genz, abs. error 1e-4), "truncation" (docs/method.md
s.6, planes x<=, x>=, y<=, y>=, z<=, z>=) or "montecarlo"
(1e6 draws). seed: for the randomized methods.)doc");

  m.def(
      "truncation_steps",
      [](py::object mean, py::object cov, const ToleranceBox& box) {
        return truncation_steps(to_vec(mean, "mean", 3), to_mat(cov, "cov", 3, 3), box);
      },
      py::arg("mean"), py::arg("cov"), py::arg("box"),
      "The six planes of the sequential truncation (docs/method.md s.6) in the order x<=, x>=, y<=, y>=, z<=, z>=:\n"
      "a list of TruncationStep (probability, mean (3,), cov (3, 3); axis, side). Their probabilities multiply\n"
      "to success_probability(..., method=\"truncation\").");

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
