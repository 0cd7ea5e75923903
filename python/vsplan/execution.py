"""The online loop: a CaptureController driving an Arm, with a watchdog and a log.

:func:`execute` runs one capture: each control period it reads the arm's joints and the
camera's measurement, steps the controller and sends the command, until the controller is
done or aborted, the watchdog trips, an exception is raised or the operator presses Ctrl-C.
``arm.stop()`` is called in every case. The :class:`ExecutionLog` it returns holds the
states, measurements, commands, estimates and timing of every period and can be saved as CSV.

The watchdog counts two faults, each logged as an event:

- a *stale* period, one without a usable measurement: the camera gave none, the very same
  frame as the period before (a frozen driver), something that is not 6 finite numbers
  (NaN, the wrong length), or a frame the controller's gate rejected as an outlier. A
  missing or repeated frame is not fed to the controller (a repeated frame would be counted
  twice); the controller predicts instead.
- a *missed* period (realtime only): a period whose work overran its deadline.

``max_stale`` stale periods in a row, or ``max_missed`` missed periods in a row, stop the arm
(stop_reason ``"watchdog: ..."``). A capture that reaches its end with fewer than
``min_valid_fraction`` of its periods measured ends with stop_reason ``"watchdog: only k of n
periods had a usable measurement ..."`` (``done`` stays True: the trajectory was run, open
loop for too long to trust).

What can be checked before the first command is (the log file's folder, the arm's period and
joint count); the first error is kept, the arm is stopped in every case, and the log is
written (and attached to the error as ``.execution_log``) even when the run fails.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vsplan import files
from vsplan.arm_base import Arm
from vsplan.control import Controller

__all__ = ["ExecutionLog", "WatchdogTripped", "execute"]


class WatchdogTripped(RuntimeError):
    """Raised by :func:`execute` with ``raise_on_watchdog=True`` when the watchdog stops the arm."""


@dataclass
class ExecutionLog:
    """What happened in one :func:`execute` run; one row per control period.

    Arrays (``n`` = periods run, ``dof`` joints): ``q`` (n, dof) joint positions the arm
    reported at the start of each period, rad; ``z`` (n, 6) the measurement read (NaN
    when none); ``u`` (n, dof) the command sent, rad/s; ``estimate`` (n, dof) the
    controller's estimated deviation after the step, rad; ``flags`` (n,) the controller's
    StepFlag bits; ``stale``, ``missed`` (n,) bools; ``time_s`` (n,) start of each period
    since the start of the run, s; ``step_s`` (n,) time spent reading, stepping and
    commanding, s. ``final_q`` (dof,) the joints after the last period (None if unknown).
    """

    dof: int
    period: float
    q: np.ndarray
    z: np.ndarray
    u: np.ndarray
    estimate: np.ndarray
    flags: np.ndarray
    stale: np.ndarray
    missed: np.ndarray
    time_s: np.ndarray
    step_s: np.ndarray
    final_q: np.ndarray | None
    stop_reason: str
    done: bool
    aborted: bool
    rejected: int
    events: list[tuple[int, str, str]] = field(default_factory=list)   # (period, kind, detail)
    error: str | None = None
    #: periods whose measurement was usable (not stale, invalid or rejected)
    valid_measurements: int = 0
    #: the tracker the controller ran (its TrackerSettings: LQR weights, limits, gate, abort), as a
    #: dict; None for a controller without settings
    tracker: dict | None = None

    @property
    def periods(self) -> int:
        return int(self.flags.shape[0])

    def __repr__(self) -> str:
        # The arrays are long; say what happened, not every number.
        return (f"ExecutionLog(periods={self.periods}, stop_reason={self.stop_reason!r}, done={self.done}, "
                f"aborted={self.aborted}, rejected={self.rejected}, events={len(self.events)}, "
                f"valid_measurements={self.valid_measurements}, error={self.error!r})")

    @property
    def states(self) -> np.ndarray:
        """Joint positions at every period plus the final one, (n+1, dof) rad (the last row
        is NaN if the arm did not report it)."""
        last = self.final_q if self.final_q is not None else np.full(self.dof, np.nan)
        return np.vstack([self.q, last[None, :]])

    @property
    def commands(self) -> np.ndarray:
        return self.u

    @property
    def measurements(self) -> np.ndarray:
        return self.z

    def columns(self) -> list[str]:
        n = self.dof
        return (["period", "time_s", "step_s"] + [f"q{i + 1}_rad" for i in range(n)]
                + [f"z{i + 1}" for i in range(6)] + [f"u{i + 1}_rad_s" for i in range(n)]
                + [f"estimate{i + 1}_rad" for i in range(n)] + ["flags", "stale", "missed"])

    def to_csv(self, path: str | Path, *, overwrite: bool = False) -> Path:
        """Write the log as CSV, one row per period (a header names the columns with their
        units; a final ``# stop_reason`` comment line). Refuses to replace an existing file
        unless ``overwrite``."""
        path = Path(path)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path}: exists; not overwritten (pass overwrite=True)")
        with files.atomic_open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self.columns())
            for k in range(self.periods):
                w.writerow([k, repr(float(self.time_s[k])), repr(float(self.step_s[k]))]
                           + [repr(float(v)) for v in self.q[k]] + [repr(float(v)) for v in self.z[k]]
                           + [repr(float(v)) for v in self.u[k]] + [repr(float(v)) for v in self.estimate[k]]
                           + [int(self.flags[k]), int(self.stale[k]), int(self.missed[k])])
            f.write(f"# stop_reason: {self.stop_reason}\n")
            if self.tracker is not None:   # what was executed: the tracker's weights, limits, gate, abort
                f.write(f"# tracker: {json.dumps(self.tracker, separators=(',', ':'))}\n")
            if self.error is not None:
                f.write(f"# error: {' '.join(self.error.splitlines())}\n")
        return path

    @staticmethod
    def read_tracker(path: str | Path) -> dict | None:
        """The tracker settings a CSV written by :meth:`to_csv` records (None: not recorded)."""
        for ln in Path(path).read_text(encoding="utf-8").splitlines():
            if ln.startswith("# tracker: "):
                return json.loads(ln[len("# tracker: "):])
        return None

    @staticmethod
    def read_csv(path: str | Path) -> dict[str, np.ndarray]:
        """The columns of a CSV written by :meth:`to_csv`, by name."""
        lines = [ln for ln in Path(path).read_text(encoding="utf-8").splitlines() if ln and not ln.startswith("#")]
        header = lines[0].split(",")
        data = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]], dtype=float).reshape(-1, len(header))
        return {name: data[:, i] for i, name in enumerate(header)}


def _check_count(value, name: str) -> int:
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
    return int(value)


def _check_log_path(log_path: str | Path, overwrite: bool) -> Path:
    """Everything about the log file that can be known before the arm moves."""
    path = Path(log_path)
    if path.name in ("", ".", ".."):
        raise ValueError(f"log_path: expected a file name, got {str(log_path)!r}")
    folder = path.parent
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise FileNotFoundError(f"log_path: the folder {folder} {what}; create it before the run")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PermissionError(f"log_path: the folder {folder} is not writable")
    if path.is_dir():
        raise IsADirectoryError(f"log_path: {path} is a folder; expected a file name")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: exists; not overwritten (pass overwrite=True)")
    return path


def _joints(raw, dof: int, what: str) -> np.ndarray:
    try:
        q = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected {dof} joint positions (rad), got {type(raw).__name__}") from None
    if q.shape != (dof,):
        raise ValueError(f"{what}: expected {dof} joint positions (rad), got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{what}: expected finite joint positions, got {q.tolist()}")
    return q


def _measurement(raw) -> tuple[np.ndarray | None, str | None]:
    """(z for the controller, why it is unusable or None). A numeric array of the wrong
    shape or with non-finite entries goes to the controller, which rejects and counts it."""
    if raw is None:
        return None, "no measurement"
    try:
        z = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        return None, f"invalid measurement ({type(raw).__name__}, not numbers)"
    if z.shape != (6,):
        return z, f"invalid measurement (shape {z.shape}, expected (6,))"
    if not np.all(np.isfinite(z)):
        return z, "invalid measurement (not finite)"
    return z, None


def _tracker_record(controller: Any) -> dict | None:
    """The settings of the tracker a controller runs, for the log (what was executed)."""
    settings = getattr(controller, "settings", None)
    if settings is None or not hasattr(settings, "abort_deviation"):
        return None
    vec = lambda v: None if v is None else np.asarray(v, dtype=float).tolist()  # noqa: E731
    # The JSON names of these quantities everywhere (the scenario summary's abort_deviation_rad,
    # the schema's limits in SI: max_joint_speed_rad_s, max_joint_accel_rad_s2).
    return {"alpha": float(settings.alpha), "beta": float(settings.beta),
            "max_joint_speed_rad_s": vec(settings.max_joint_speed), "max_joint_accel_rad_s2": vec(settings.max_joint_accel),
            "gate_threshold": float(settings.gate_threshold), "abort_deviation_rad": float(settings.abort_deviation)}


def execute(arm: Arm, controller, *, realtime: bool = False, max_stale: int = 5, max_missed: int = 3,
            min_valid_fraction: float = 0.5, log_path: str | Path | None = None, overwrite: bool = False,
            start_tolerance: float | None = None, raise_on_watchdog: bool = False,
            clock: Callable[[], float] = time.perf_counter,
            sleep: Callable[[float], None] = time.sleep) -> ExecutionLog:
    """Run ``controller`` (any vsplan.control.Controller at t = 0: a vsplan.CaptureController, a
    vsplan.ReplanningController, or a vsplan.PbvsController for plain PBVS) on ``arm`` until done.

    Parameters
    ----------
    arm : vsplan.arm.Arm
    controller : vsplan.control.Controller
    realtime : bool
        Pace the loop at ``arm.period`` (sleep to each deadline) and watch for missed periods.
        Off (the default, for simulated arms) runs the periods back to back.
    max_stale, max_missed : int
        Consecutive stale periods (no usable measurement: none, repeated, invalid or
        rejected) / missed periods that stop the arm.
    min_valid_fraction : float in [0, 1]
        A capture that ends with fewer of its periods measured than this is reported as a
        watchdog stop (see the module doc).
    log_path : path, optional
        Also write the log as CSV there. Checked before the first command: its folder must
        exist and be writable, and the file must not exist unless ``overwrite``.
    start_tolerance : float, optional
        Refuse to start when the arm's joints are farther than this (rad, any joint) from the
        trajectory's start.
    raise_on_watchdog : bool
        Raise :class:`WatchdogTripped` (with the log as ``.execution_log``) instead of returning.
    clock, sleep : callables
        Time source (s) and sleep, for tests.

    Returns the :class:`ExecutionLog`. An exception from the arm or the controller stops the
    arm and is re-raised with the log attached as ``.execution_log`` (and written to
    ``log_path``); if ``arm.stop()`` fails too, the first error is still the one raised, with
    the stop's error as ``.stop_error`` (and in a note). Joint positions of the wrong length
    or not finite are such an error, at once. Ctrl-C (KeyboardInterrupt) stops the arm and
    returns the log with stop_reason ``"interrupted"``.
    """
    if not isinstance(arm, Arm):
        raise ValueError(f"arm: expected a vsplan.arm.Arm, got {type(arm).__name__}")
    if not isinstance(controller, Controller):
        raise ValueError(f"controller: expected a vsplan.control.Controller (vsplan.CaptureController, "
                         f"vsplan.ReplanningController, vsplan.PbvsController), got {type(controller).__name__}")
    if controller.t != 0 or controller.aborted:
        raise ValueError(f"controller: expected a controller at t = 0 (call reset()), got t = {controller.t}"
                         f"{' (aborted)' if controller.aborted else ''}")
    max_stale = _check_count(max_stale, "max_stale")
    max_missed = _check_count(max_missed, "max_missed")
    if isinstance(min_valid_fraction, bool) or not (isinstance(min_valid_fraction, (int, float, np.floating))
                                                    and 0.0 <= min_valid_fraction <= 1.0):
        raise ValueError(f"min_valid_fraction: expected a fraction in [0, 1], got {min_valid_fraction!r}")
    if start_tolerance is not None and not (isinstance(start_tolerance, (int, float, np.floating))
                                            and not isinstance(start_tolerance, bool) and start_tolerance >= 0):
        raise ValueError(f"start_tolerance: expected a tolerance >= 0 rad or None, got {start_tolerance!r}")
    try:
        period = float(arm.period)
    except (TypeError, ValueError):
        raise ValueError(f"arm.period: expected a period > 0 s, got {arm.period!r}") from None
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"arm.period: expected a period > 0 s, got {arm.period!r}")
    if abs(period - controller.tau) > 1e-9 * max(1.0, period):
        raise ValueError(f"arm.period: expected the controller's tau = {controller.tau:g} s, got {period:g} s")
    if log_path is not None:
        log_path = _check_log_path(log_path, overwrite)

    dof = controller.dof
    q_nom = np.asarray(controller.q_nominal)
    rows_q: list[np.ndarray] = []
    rows_z: list[np.ndarray] = []
    rows_u: list[np.ndarray] = []
    rows_e: list[np.ndarray] = []
    rows_f: list[int] = []
    rows_stale: list[bool] = []
    rows_missed: list[bool] = []
    rows_t: list[float] = []
    rows_dt: list[float] = []
    events: list[tuple[int, str, str]] = []
    stop_reason = "done"
    error: BaseException | None = None
    stop_error: BaseException | None = None
    final_q = None
    nan_z = np.full(6, np.nan)
    valid = 0

    try:
        arm.prepare(q_nom[0].copy())
        if start_tolerance is not None:
            q0 = _joints(arm.joint_positions(), dof, "arm.joint_positions()")
            off = float(np.max(np.abs(q0 - q_nom[0])))
            if not off <= start_tolerance:
                raise ValueError(f"arm: expected the joints within start_tolerance = {start_tolerance:g} rad of the "
                                 f"trajectory's start, got {off:g} rad off")
        t_start = clock()
        deadline = t_start
        prev_z: np.ndarray | None = None
        stale_run = missed_run = 0
        k = 0
        # After an abort the controller ramps the command down to zero within its acceleration
        # limit: those commands are sent too, until it is finished.
        while not controller.finished:
            t0 = clock()
            q = _joints(arm.joint_positions(), dof, "arm.joint_positions()")
            z, unusable = _measurement(arm.target_measurement())
            if unusable is None and prev_z is not None and np.array_equal(z, prev_z):
                unusable = "repeated measurement"
                z_ctrl = None
            else:
                z_ctrl = z
                if unusable is None:
                    prev_z = z
            u = np.array(controller.step(z_ctrl), dtype=float)
            if u.shape != (dof,) or not np.all(np.isfinite(u)):
                raise RuntimeError(f"controller: returned a command that is not {dof} finite numbers: {u!r}")
            arm.command_joint_velocities(u)
            t1 = clock()
            status = controller.last_status
            if status["rejected"] and unusable is None:
                unusable = (f"rejected measurement (squared Mahalanobis {controller.last_mahalanobis2:.4g} "
                            f"above the gate {controller.gate_threshold:.4g})")
                events.append((k, "rejected", f"measurement rejected (squared Mahalanobis "
                                              f"{controller.last_mahalanobis2:.4g})"))
            if status["invalid"]:
                events.append((k, "rejected", "invalid measurement (wrong size or not finite)"))
            if unusable is None:
                stale_run = 0
                valid += 1
            else:
                stale_run += 1
                events.append((k, "stale", unusable))
            missed = False
            if realtime:
                deadline += period
                if t1 > deadline:
                    missed = True
                    missed_run += 1
                    events.append((k, "missed", f"period overran by {t1 - deadline:.6f} s"))
                    deadline = t1   # restart the schedule rather than bursting to catch up
                else:
                    missed_run = 0
            rows_q.append(q)
            rows_z.append(z.copy() if z is not None and z.shape == (6,) else nan_z)
            rows_u.append(u)
            rows_e.append(np.asarray(controller.estimate))
            rows_f.append(int(controller.last_flags))
            rows_stale.append(unusable is not None)
            rows_missed.append(missed)
            rows_t.append(t0 - t_start)
            rows_dt.append(t1 - t0)
            k += 1
            if stale_run >= max_stale:
                stop_reason = f"watchdog: {stale_run} stale measurements in a row"
                break
            if missed_run >= max_missed:
                stop_reason = f"watchdog: {missed_run} missed periods in a row"
                break
            if realtime and not controller.finished:
                wait = deadline - clock()
                if wait > 0:
                    sleep(wait)
        if controller.aborted:
            stop_reason = "aborted: estimated deviation beyond the bound"
        elif stop_reason == "done" and k > 0 and valid < min_valid_fraction * k:
            stop_reason = (f"watchdog: only {valid} of {k} periods had a usable measurement "
                           f"(min_valid_fraction = {min_valid_fraction:g})")
    except KeyboardInterrupt:
        stop_reason = "interrupted"
    except BaseException as e:  # noqa: BLE001 - re-raised below after the arm is stopped
        error = e
        stop_reason = f"exception: {type(e).__name__}: {e}"
    finally:
        try:
            arm.stop()
        except BaseException as e:  # noqa: BLE001 - the first error wins; this one is chained
            stop_error = e
    if stop_error is not None:
        events.append((len(rows_f), "stop_failed", f"arm.stop() raised {type(stop_error).__name__}: {stop_error}"))
        if error is None:
            error = stop_error
            stop_reason = f"exception: arm.stop() raised {type(stop_error).__name__}: {stop_error}"
        else:
            try:
                error.stop_error = stop_error  # type: ignore[attr-defined]
                if hasattr(error, "add_note"):
                    error.add_note(f"and arm.stop() raised {type(stop_error).__name__}: {stop_error}")
            except AttributeError:
                pass
    try:
        final_q = _joints(arm.joint_positions(), dof, "arm.joint_positions()")
    except Exception:  # noqa: BLE001 - an arm that cannot report after stop
        final_q = None
    if stop_reason.startswith("watchdog"):
        events.append((len(rows_f), "stop", stop_reason))

    def stack(rows: list, width: int) -> np.ndarray:
        return np.array(rows, dtype=float).reshape(len(rows), width)

    log = ExecutionLog(
        dof=dof, period=period, q=stack(rows_q, dof), z=stack(rows_z, 6), u=stack(rows_u, dof),
        estimate=stack(rows_e, dof), flags=np.array(rows_f, dtype=np.int64),
        stale=np.array(rows_stale, dtype=bool), missed=np.array(rows_missed, dtype=bool),
        time_s=np.array(rows_t, dtype=float), step_s=np.array(rows_dt, dtype=float), final_q=final_q,
        stop_reason=stop_reason, done=bool(controller.done), aborted=bool(controller.aborted),
        rejected=int(controller.rejected), events=events, error=None if error is None else repr(error),
        valid_measurements=valid, tracker=_tracker_record(controller))
    if log_path is not None:
        try:
            log.to_csv(log_path, overwrite=overwrite)
        except OSError as e:
            # Checked before the run; the folder can still vanish or fill up meanwhile.
            if error is None:
                e.execution_log = log  # type: ignore[attr-defined]
                raise
            events.append((log.periods, "log_failed", f"{type(e).__name__}: {e}"))
            if hasattr(error, "add_note"):
                error.add_note(f"and the log could not be written to {log_path}: {e}")
    if error is not None:
        try:
            error.execution_log = log  # type: ignore[attr-defined]
        except AttributeError:
            pass
        raise error
    if raise_on_watchdog and stop_reason.startswith("watchdog"):
        err = WatchdogTripped(stop_reason)
        err.execution_log = log  # type: ignore[attr-defined]
        raise err
    return log
