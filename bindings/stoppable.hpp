// Long engine calls that Ctrl-C can stop: the call runs in a worker thread with the GIL
// released while the calling thread polls for Python signals (and an optional StopToken
// passed from Python); on KeyboardInterrupt it requests the engine's stop, waits for the
// worker (the engine checks between runs) and re-raises.
#pragma once

#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>

#include "bindings.hpp"
#include "vsplan/montecarlo.hpp"

namespace vsplan::py_bindings {

/// The StopToken passed from Python (or None).
inline const StopToken* to_stop_token(py::handle obj) {
  if (obj.is_none()) return nullptr;
  if (!py::isinstance<StopToken>(obj))
    throw std::invalid_argument("stop: expected a vsplan.StopToken or None, got " +
                                std::string(py::str(py::type::of(obj).attr("__name__"))));
  return obj.cast<const StopToken*>();
}

/// Runs f(const StopToken*) -> R without the GIL. Must be called with the GIL held. A
/// signal handler that raises in the calling thread (Ctrl-C) or a request on `outer`
/// stops the engine; the Python exception (KeyboardInterrupt) is then raised here, and a
/// Stopped from a request on `outer` becomes KeyboardInterrupt too.
template <class F>
auto call_stoppable(F&& f, const StopToken* outer = nullptr) -> decltype(f(static_cast<const StopToken*>(nullptr))) {
  using R = decltype(f(static_cast<const StopToken*>(nullptr)));
  StopToken stop;
  std::optional<R> result;
  std::exception_ptr error;
  std::mutex mutex;
  std::condition_variable cv;
  bool finished = false, interrupted = false;
  {
    py::gil_scoped_release release;
    std::thread worker([&]() {
      try {
        result.emplace(f(&stop));
      } catch (...) {
        error = std::current_exception();
      }
      std::lock_guard<std::mutex> lock(mutex);
      finished = true;
      cv.notify_all();
    });
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex);
        if (cv.wait_for(lock, std::chrono::milliseconds(50), [&] { return finished; })) break;
      }
      if (outer && outer->requested()) stop.request();
      if (outer) outer->report(stop.done(), stop.total());
      if (!interrupted) {
        py::gil_scoped_acquire gil;
        // Runs the Python signal handlers (main thread only); -1: one raised.
        if (PyErr_CheckSignals() != 0) {
          interrupted = true;
          stop.request();
        }
      }
    }
    worker.join();
    if (outer) outer->report(stop.done(), stop.total());
  }
  if (interrupted) throw py::error_already_set();
  if (error) {
    try {
      std::rethrow_exception(error);
    } catch (const Stopped&) {
      PyErr_SetString(PyExc_KeyboardInterrupt, "stopped on request");
      throw py::error_already_set();
    }
  }
  return std::move(*result);
}

/// keep_traces / keep_runs: True = every run, False = none, an int n >= 0 = the first n runs.
inline long to_run_count(py::handle obj, const char* name) {
  if (py::isinstance<py::bool_>(obj)) return obj.cast<bool>() ? -1 : 0;
  if (py::isinstance<py::int_>(obj)) {
    long n = -2;
    try {
      n = obj.cast<long>();
    } catch (const py::cast_error&) {
    }
    if (n >= 0) return n;
  }
  throw std::invalid_argument(std::string(name) + ": expected True, False or a number of runs >= 0, got " +
                              std::string(py::repr(obj)));
}

}  // namespace vsplan::py_bindings
