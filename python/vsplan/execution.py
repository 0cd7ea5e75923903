"""The online loop: a CaptureController driving an Arm, with a watchdog and a log.

:func:`execute` runs one capture: each control period it reads the arm's joints and the
camera's measurement, steps the controller and sends the command, until the controller is
done or aborted, the watchdog trips, an exception is raised or the operator presses Ctrl-C.
``arm.stop()`` is called in every case. The :class:`ExecutionLog` it returns holds the
states, measurements, commands, estimates and timing of every period and can be saved as CSV.

The watchdog counts two faults, each logged as an event:

- a *stale* measurement: the camera gave none, or the very same frame as the period before
  (a frozen driver). It is not fed to the controller (a repeated frame would be counted
  twice); the controller predicts instead.
- a *missed* period (realtime only): a period whose work overran its deadline.

``max_stale`` stale measurements in a row, or ``max_missed`` missed periods in a row, stop
the arm (stop_reason ``"watchdog: ..."``).
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vsplan.arm import Arm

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

    @property
    def periods(self) -> int:
        return int(self.flags.shape[0])

    def __repr__(self) -> str:
        # The arrays are long; say what happened, not every number.
        return (f"ExecutionLog(periods={self.periods}, stop_reason={self.stop_reason!r}, done={self.done}, "
                f"aborted={self.aborted}, rejected={self.rejected}, events={len(self.events)}, "
                f"error={self.error!r})")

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

    def to_csv(self, path: str | Path, overwrite: bool = False) -> Path:
        """Write the log as CSV, one row per period (a header names the columns with their
        units; a final ``# stop_reason`` comment line). Refuses to replace an existing file
        unless ``overwrite``."""
        path = Path(path)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path}: exists; not overwritten (pass overwrite=True)")
        with path.open("w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(self.columns())
            for k in range(self.periods):
                w.writerow([k, repr(float(self.time_s[k])), repr(float(self.step_s[k]))]
                           + [repr(float(v)) for v in self.q[k]] + [repr(float(v)) for v in self.z[k]]
                           + [repr(float(v)) for v in self.u[k]] + [repr(float(v)) for v in self.estimate[k]]
                           + [int(self.flags[k]), int(self.stale[k]), int(self.missed[k])])
            f.write(f"# stop_reason: {self.stop_reason}\n")
        return path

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


def execute(arm: Arm, controller, realtime: bool = False, *, max_stale: int = 5, max_missed: int = 3,
            log_path: str | Path | None = None, overwrite: bool = False, start_tolerance: float | None = None,
            raise_on_watchdog: bool = False, clock: Callable[[], float] = time.perf_counter,
            sleep: Callable[[float], None] = time.sleep) -> ExecutionLog:
    """Run ``controller`` (a vsplan.CaptureController, or a vsplan.PbvsController for plain PBVS, at
    t = 0) on ``arm`` until done.

    Parameters
    ----------
    arm : vsplan.arm.Arm
    controller : vsplan.CaptureController
    realtime : bool
        Pace the loop at ``arm.period`` (sleep to each deadline) and watch for missed periods.
        Off (the default, for simulated arms) runs the periods back to back.
    max_stale, max_missed : int
        Consecutive stale measurements / missed periods that stop the arm.
    log_path : path, optional
        Also write the log as CSV there (refused before the run if it exists, unless ``overwrite``).
    start_tolerance : float, optional
        Refuse to start when the arm's joints are farther than this (rad, any joint) from the
        trajectory's start.
    raise_on_watchdog : bool
        Raise :class:`WatchdogTripped` (with the log as ``.execution_log``) instead of returning.
    clock, sleep : callables
        Time source (s) and sleep, for tests.

    Returns the :class:`ExecutionLog`. An exception from the arm or the controller stops the
    arm and is re-raised with the log attached as ``.execution_log``; Ctrl-C
    (KeyboardInterrupt) stops the arm and returns the log with stop_reason ``"interrupted"``.
    """
    from vsplan import _core

    if not isinstance(arm, Arm):
        raise ValueError(f"arm: expected a vsplan.arm.Arm, got {type(arm).__name__}")
    from vsplan.experiment import PbvsController

    if not isinstance(controller, (_core.CaptureController, PbvsController)):
        raise ValueError(f"controller: expected a vsplan.CaptureController or a vsplan.PbvsController, got "
                         f"{type(controller).__name__}")
    if controller.t != 0 or controller.aborted:
        raise ValueError(f"controller: expected a controller at t = 0 (call reset()), got t = {controller.t}"
                         f"{' (aborted)' if controller.aborted else ''}")
    max_stale = _check_count(max_stale, "max_stale")
    max_missed = _check_count(max_missed, "max_missed")
    period = float(arm.period)
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"arm.period: expected a period > 0 s, got {arm.period!r}")
    if abs(period - controller.tau) > 1e-9 * max(1.0, period):
        raise ValueError(f"arm.period: expected the controller's tau = {controller.tau:g} s, got {period:g} s")
    if log_path is not None:
        log_path = Path(log_path)
        if log_path.exists() and not overwrite:
            raise FileExistsError(f"{log_path}: exists; not overwritten (pass overwrite=True)")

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
    final_q = None
    nan_z = np.full(6, np.nan)

    try:
        arm.prepare(q_nom[0].copy())
        if start_tolerance is not None:
            q0 = np.asarray(arm.joint_positions(), dtype=float)
            off = float(np.max(np.abs(q0 - q_nom[0])))
            if not off <= start_tolerance:
                raise ValueError(f"arm: expected the joints within start_tolerance = {start_tolerance:g} rad of the "
                                 f"trajectory's start, got {off:g} rad off")
        t_start = clock()
        deadline = t_start
        prev_z: np.ndarray | None = None
        stale_run = missed_run = 0
        k = 0
        while not controller.done and not controller.aborted:
            t0 = clock()
            q = np.asarray(arm.joint_positions(), dtype=float)
            raw = arm.target_measurement()
            z = None if raw is None else np.asarray(raw, dtype=float)
            stale = z is None or (prev_z is not None and z.shape == prev_z.shape and np.array_equal(z, prev_z))
            if stale:
                stale_run += 1
                events.append((k, "stale", "no measurement" if z is None else "repeated measurement"))
            else:
                stale_run = 0
                prev_z = z
            u = controller.step(None if stale else z)
            arm.command_joint_velocities(u)
            t1 = clock()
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
            status = controller.last_status
            if status["rejected"]:
                events.append((k, "rejected", f"measurement rejected (squared Mahalanobis "
                                              f"{controller.last_mahalanobis2:.4g})"))
            if status["invalid"]:
                events.append((k, "rejected", "invalid measurement (wrong size or not finite)"))
            rows_q.append(q.copy())
            rows_z.append(nan_z if z is None or z.shape != (6,) else z.copy())
            rows_u.append(np.asarray(u, dtype=float).copy())
            rows_e.append(np.asarray(controller.estimate))
            rows_f.append(int(controller.last_flags))
            rows_stale.append(bool(stale))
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
            if realtime and not controller.done:
                wait = deadline - clock()
                if wait > 0:
                    sleep(wait)
        if controller.aborted:
            stop_reason = "aborted: estimated deviation beyond the bound"
    except KeyboardInterrupt:
        stop_reason = "interrupted"
    except BaseException as e:  # noqa: BLE001 - re-raised below after the arm is stopped
        error = e
        stop_reason = f"exception: {type(e).__name__}: {e}"
    finally:
        arm.stop()
    try:
        final_q = np.asarray(arm.joint_positions(), dtype=float).copy()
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
        rejected=int(controller.rejected), events=events, error=None if error is None else repr(error))
    if log_path is not None:
        log.to_csv(log_path, overwrite=overwrite)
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
