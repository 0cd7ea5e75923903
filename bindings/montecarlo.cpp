#include "vsplan/montecarlo.hpp"

#include "bindings.hpp"

namespace vsplan::py_bindings {

void bind_montecarlo(py::module_& m) {
  py::class_<StopToken>(m, "StopToken", R"doc(A request to stop a long Monte Carlo early.

Pass it as ``stop=`` and call ``request()`` from another thread: the engine checks it between
runs and the call raises KeyboardInterrupt. Ctrl-C in the main thread stops the call too,
without a token.)doc")
      .def(py::init<>())
      .def("request", &StopToken::request, "Ask the computation to stop.")
      .def("clear", &StopToken::clear, "Withdraw the request (to reuse the token).")
      .def_property_readonly("requested", &StopToken::requested, "True once request() was called.")
      .def_property_readonly(
          "progress", [](const StopToken& t) { return py::make_tuple(t.done(), t.total()); },
          "(done, total): the runs the computation given this token has finished, of how many; (0, 0) "
          "before one starts. Read it from another thread for a progress bar.");
  m.attr("MAX_MONTE_CARLO_RUNS") = kMaxMonteCarloRuns;
}

}  // namespace vsplan::py_bindings
