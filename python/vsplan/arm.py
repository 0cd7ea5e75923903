"""The arm interface of the online loop, and a simulated arm backed by the engine.

:class:`Arm` is what :func:`vsplan.execute` drives: read the joints, read the camera's
measurement of the target, command joint velocities for one control period, stop. A real
arm implements it over its driver; :class:`SimulatedArm` is the engine's Gaussian plant, the
very world the closed-loop Monte Carlo runs on (docs/method.md s.1)::

    x_t = x_{t-1} + tau u_{t-1} + m_t,   m_t ~ N(0, M),   M = diag(joint_noise_std^2)
    z_t = the camera's measurement at the true state x_t (none where it does not see the target)

with faults to inject for tests: dropped frames, outliers, a frozen (stale) camera.
:class:`MujocoArm` (vsplan.mujoco_arm) is a physics simulator behind the same interface.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from vsplan import _core
from vsplan.arm_base import Arm
from vsplan.mujoco_arm import MujocoArm, MujocoSettings   # MuJoCo itself is imported on first use

__all__ = ["Arm", "MujocoArm", "MujocoSettings", "SimulatedArm"]


def _steps(values: Iterable[int] | None, name: str) -> frozenset[int]:
    if values is None:
        return frozenset()
    try:
        out = frozenset(int(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected an iterable of step indices (int), got {values!r}") from None
    if any(v < 0 for v in out):
        raise ValueError(f"{name}: expected step indices >= 0, got {sorted(out)}")
    return out


def _rate(value: float, name: str) -> float:
    v = float(value)
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name}: expected a probability in [0, 1], got {value!r}")
    return v


class SimulatedArm(Arm):
    """The world of the Monte Carlo (docs/method.md s.1), seeded: the engine's Gaussian plant.

    It is the very plant :func:`vsplan.simulate` runs on: run ``r`` of ``vsplan.simulate(model,
    q_traj, box, runs, seed=s)`` is ``vsplan.execute(SimulatedArm(model, seed=s, run=r),
    vsplan.CaptureController(model, q_traj, unlimited=True))``, number for number.

    Parameters
    ----------
    model : vsplan.Model
        Robot, camera, target, joint noise stds and control period.
    seed, run : int
        The random stream (seed, run) of every draw (start offset, measurement noise, motion
        noise, faults), as run ``run`` of a Monte Carlo with that seed.
    q0 : (dof,) array, optional
        The true start configuration, rad. Default: placed by :meth:`prepare` at the
        trajectory's start plus a draw from N(0, P0), as LQG-MP assumes.
    P0 : (dof, dof) array, optional
        Covariance of that start offset, rad^2; default diag(joint_noise_std^2).
    motion_noise, measurement_noise : bool
        Draw m_t and the camera noise (default True); off gives the noise-free kinematics.
    dropout_rate, outlier_rate : float
        Probability per frame that the camera returns None, or an outlier.
    outlier_size : float
        An outlier adds this much (m to the position, rad to the rotation) in a random
        direction on every axis.
    dropout_steps, outlier_steps : iterable of int
        Frames (counted from 0, one per period) that are dropped or outliers.
    stale_from : int, optional
        From this frame on the camera keeps returning the frame before it (a frozen driver).
    target_offset : (4, 4) array, optional
        The true target is ``model.target @ target_offset`` (docs/method.md s.12). Default: drawn
        from the model's target prior at the start (the model's target when it has none), as
        :func:`vsplan.simulate` does.
    """

    def __init__(self, model, seed: int = 0, q0=None, P0=None, *, run: int = 0, motion_noise: bool = True,
                 measurement_noise: bool = True, dropout_rate: float = 0.0, outlier_rate: float = 0.0,
                 outlier_size: float = 0.2, dropout_steps=None, outlier_steps=None,
                 stale_from: int | None = None, target_offset=None) -> None:
        if not isinstance(model, _core.Model):
            raise ValueError(f"model: expected a vsplan.Model, got {type(model).__name__}")
        for name, v in (("seed", seed), ("run", run)):
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 0:
                raise ValueError(f"{name}: expected an integer >= 0, got {v!r}")
        self.model = model
        self._dof = int(model.dof)
        self._seed, self._run = int(seed), int(run)
        if P0 is None:
            self._P0 = np.diag(np.asarray(model.joint_noise_std, dtype=float) ** 2)
        else:
            P = np.asarray(P0, dtype=float)
            if P.shape != (self._dof, self._dof) or not np.all(np.isfinite(P)):
                raise ValueError(f"P0: expected a finite ({self._dof}, {self._dof}) array, got shape {P.shape}")
            self._P0 = P
        if stale_from is not None and (not isinstance(stale_from, (int, np.integer)) or stale_from < 1):
            raise ValueError(f"stale_from: expected a frame index >= 1, got {stale_from!r}")
        self._plant = _core.GaussianPlant(
            model, motion_noise=bool(motion_noise), measurement_noise=bool(measurement_noise),
            dropout_rate=_rate(dropout_rate, "dropout_rate"), outlier_rate=_rate(outlier_rate, "outlier_rate"),
            outlier_size=float(outlier_size), dropout_steps=sorted(_steps(dropout_steps, "dropout_steps")),
            outlier_steps=sorted(_steps(outlier_steps, "outlier_steps")),
            stale_from=-1 if stale_from is None else int(stale_from),
            target_offset=None if target_offset is None else np.asarray(target_offset, dtype=float))
        self._placed = False
        if q0 is not None:
            q = np.asarray(q0, dtype=float)
            if q.shape != (self._dof,) or not np.all(np.isfinite(q)):
                raise ValueError(f"q0: expected a finite array of shape ({self._dof},), got shape {q.shape}")
            self._plant.start(q, None, self._seed, self._run)
            self._placed = True
        self.stopped = False
        self.commands = 0
        self.ignored_commands = 0

    # -- Arm ---------------------------------------------------------------------------

    @property
    def period(self) -> float:
        return float(self._plant.tau)

    @property
    def dof(self) -> int:
        return self._dof

    def prepare(self, q_start) -> None:
        if self._placed:
            return
        q = np.asarray(q_start, dtype=float)
        if q.shape != (self._dof,):
            raise ValueError(f"q_start: expected shape ({self._dof},), got {q.shape}")
        self._plant.start(q, self._P0, self._seed, self._run)
        self._placed = True

    def joint_positions(self) -> np.ndarray:
        self._check_placed()
        return np.asarray(self._plant.joints, dtype=float)

    def target_measurement(self) -> np.ndarray | None:
        self._check_placed()
        z = self._plant.measure()
        return None if z is None else np.asarray(z, dtype=float)

    def command_joint_velocities(self, qd) -> None:
        u = np.asarray(qd, dtype=float)
        if u.shape != (self._dof,) or not np.all(np.isfinite(u)):
            raise ValueError(f"qd: expected a finite array of shape ({self._dof},), got {u!r}")
        if self.stopped:
            self.ignored_commands += 1
            return
        self._check_placed()
        self._plant.apply(u)
        self.commands += 1

    def stop(self) -> None:
        self.stopped = True

    # -- simulation only -----------------------------------------------------------------

    @property
    def faults(self) -> list[tuple[int, str]]:
        """(frame, "dropout" | "outlier" | "stale" | "lost") of every fault injected or frame lost."""
        return [(int(k), str(kind)) for k, kind in self._plant.events]

    def tool_position(self) -> np.ndarray:
        """The true tool position (3,), m."""
        self._check_placed()
        return np.asarray(self._plant.tool_pose, dtype=float)[:3, 3].copy()

    def tool_pose(self) -> np.ndarray:
        """The true tool pose bTe (4, 4)."""
        self._check_placed()
        return np.asarray(self._plant.tool_pose, dtype=float)

    def true_target(self) -> np.ndarray:
        """The true target bTo (4, 4) of this run (docs/method.md s.12)."""
        self._check_placed()
        return np.asarray(self._plant.target, dtype=float)

    def tool_pose_from_target(self) -> np.ndarray:
        """The true tool pose seen from the true target placed at the model's target,
        model.target @ inv(true_target) @ tool_pose (4, 4): what a tolerance box about the
        model's target judges (docs/method.md s.12); the true pose when the target is known."""
        T, true = self.tool_pose(), self.true_target()
        target = np.asarray(self.model.target, dtype=float)
        if np.array_equal(true, target):
            return T
        return target @ np.linalg.inv(true) @ T

    def _check_placed(self) -> None:
        if not self._placed:
            raise RuntimeError("SimulatedArm: no start configuration; give q0 or call prepare(q_start) "
                               "(vsplan.execute does)")
