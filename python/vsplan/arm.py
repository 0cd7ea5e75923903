"""The arm interface of the online loop, and a simulated arm backed by the engine.

:class:`Arm` is what :func:`vsplan.execute` drives: read the joints, read the camera's
measurement of the target, command joint velocities for one control period, stop. A real
arm implements it over its driver; :class:`SimulatedArm` implements it with the same noisy
kinematic arm and camera as the closed-loop Monte Carlo (METHOD.md s.1)::

    x_t = x_{t-1} + tau u_{t-1} + m_t,   m_t ~ N(0, M),   M = diag(joint_noise_std^2)
    z_t = pose6(cTo(x_t)) + n_t,          n_t ~ N(0, N(x_t))

with faults to inject for tests: dropped frames, outliers, a frozen (stale) camera.
"""

from __future__ import annotations

import abc
from collections.abc import Iterable

import numpy as np

__all__ = ["Arm", "MujocoArm", "SimulatedArm"]


class Arm(abc.ABC):
    """An arm with an eye-in-hand camera, as the online loop sees it.

    Units: rad, rad/s, s; the measurement is the camera's pose6 of the target
    ``[c_t_o (m); theta-u of c_R_o (rad)]``.
    """

    @property
    @abc.abstractmethod
    def period(self) -> float:
        """The control period, s: one command is held for this long."""

    @abc.abstractmethod
    def joint_positions(self) -> np.ndarray:
        """The joint positions the arm reports, (dof,) rad."""

    @abc.abstractmethod
    def target_measurement(self) -> np.ndarray | None:
        """The camera's latest pose6 of the target (6,), or None when it has none."""

    @abc.abstractmethod
    def command_joint_velocities(self, qd: np.ndarray) -> None:
        """Hold joint velocities ``qd`` (dof,) rad/s for the next period."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Bring the arm to rest; must be safe to call more than once."""

    def prepare(self, q_start: np.ndarray) -> None:
        """Called once by :func:`vsplan.execute` before the loop with the trajectory's start
        configuration (dof,) rad. The default does nothing; a simulated arm places itself there."""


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
    """The noisy kinematic arm and camera of the Monte Carlo (METHOD.md s.1), seeded.

    Parameters
    ----------
    model : vsplan.Model
        Robot, camera, target, joint noise stds and control period.
    seed : int
        Seed of every draw (start offset, motion noise, measurement noise, faults).
    q0 : (dof,) array, optional
        The true start configuration, rad. Default: placed by :meth:`prepare` at the
        trajectory's start plus a draw from N(0, P0), as LQG-MP assumes.
    P0 : (dof, dof) array, optional
        Covariance of that start offset, rad^2; default diag(joint_noise_std^2).
    motion_noise, measurement_noise : bool
        Draw m_t and n_t (default True); off gives the noise-free kinematics.
    dropout_rate, outlier_rate : float
        Probability per frame that the camera returns None, or an outlier.
    outlier_size : float
        An outlier adds this much (m to the position, rad to the rotation) in a random
        direction on every axis.
    dropout_steps, outlier_steps : iterable of int
        Frames (counted from 0, one per period) that are dropped or outliers.
    stale_from : int, optional
        From this frame on the camera keeps returning the frame before it (a frozen driver).
    """

    def __init__(self, model, seed: int = 0, q0=None, P0=None, *, motion_noise: bool = True,
                 measurement_noise: bool = True, dropout_rate: float = 0.0, outlier_rate: float = 0.0,
                 outlier_size: float = 0.2, dropout_steps=None, outlier_steps=None,
                 stale_from: int | None = None) -> None:
        from vsplan import _core

        if not isinstance(model, _core.Model):
            raise ValueError(f"model: expected a vsplan.Model, got {type(model).__name__}")
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
        self.model = model
        self._robot = model.robot
        self._camera = model.camera
        self._target = np.asarray(model.target, dtype=float)
        self._tau = float(model.tau)
        self._sigma = np.asarray(model.joint_noise_std, dtype=float)
        dof = int(model.dof)
        self._dof = dof
        if P0 is None:
            self._P0 = np.diag(self._sigma**2)
        else:
            P = np.asarray(P0, dtype=float)
            if P.shape != (dof, dof) or not np.all(np.isfinite(P)):
                raise ValueError(f"P0: expected a finite ({dof}, {dof}) array, got shape {P.shape}")
            self._P0 = P
        self._rng = np.random.default_rng(int(seed))
        self._motion_noise = bool(motion_noise)
        self._measurement_noise = bool(measurement_noise)
        self._dropout_rate = _rate(dropout_rate, "dropout_rate")
        self._outlier_rate = _rate(outlier_rate, "outlier_rate")
        if not (np.isfinite(outlier_size) and outlier_size > 0):
            raise ValueError(f"outlier_size: expected a number > 0, got {outlier_size!r}")
        self._outlier_size = float(outlier_size)
        self._dropout_steps = _steps(dropout_steps, "dropout_steps")
        self._outlier_steps = _steps(outlier_steps, "outlier_steps")
        if stale_from is not None and (not isinstance(stale_from, (int, np.integer)) or stale_from < 1):
            raise ValueError(f"stale_from: expected a frame index >= 1, got {stale_from!r}")
        self._stale_from = stale_from
        self._q: np.ndarray | None = None
        if q0 is not None:
            q = np.asarray(q0, dtype=float)
            if q.shape != (dof,) or not np.all(np.isfinite(q)):
                raise ValueError(f"q0: expected a finite array of shape ({dof},), got shape {q.shape}")
            self._q = q.copy()
        self._frame = 0
        self._last_frame: np.ndarray | None = None
        self.stopped = False
        self.commands = 0
        self.ignored_commands = 0
        self.faults: list[tuple[int, str]] = []   # (frame, "dropout" | "outlier" | "stale" | "lost")

    # -- Arm ---------------------------------------------------------------------------

    @property
    def period(self) -> float:
        return self._tau

    @property
    def dof(self) -> int:
        return self._dof

    def prepare(self, q_start) -> None:
        if self._q is not None:
            return
        q = np.asarray(q_start, dtype=float)
        if q.shape != (self._dof,):
            raise ValueError(f"q_start: expected shape ({self._dof},), got {q.shape}")
        self._q = q + self._rng.multivariate_normal(np.zeros(self._dof), self._P0, method="cholesky")

    def joint_positions(self) -> np.ndarray:
        return self._state().copy()

    def target_measurement(self) -> np.ndarray | None:
        q = self._state()
        k = self._frame
        self._frame += 1
        # The draws happen whatever the faults, so that a fault does not shift later noise.
        drop = self._rng.random() < self._dropout_rate
        outlier = self._rng.random() < self._outlier_rate
        signs = self._rng.choice([-1.0, 1.0], size=6)
        noise = self._rng.standard_normal(6)
        if self._stale_from is not None and k >= self._stale_from and self._last_frame is not None:
            self.faults.append((k, "stale"))
            return self._last_frame.copy()
        if drop or k in self._dropout_steps:
            self.faults.append((k, "dropout"))
            return None
        try:
            z = np.asarray(self._camera.measure(self._robot, q, self._target), dtype=float)
            N = np.asarray(self._camera.noise_cov(self._robot, q, self._target), dtype=float)
        except ValueError:
            # The target left the view (behind the camera): no frame.
            self.faults.append((k, "lost"))
            return None
        if self._measurement_noise:
            z = z + np.sqrt(np.diag(N)) * noise
        if outlier or k in self._outlier_steps:
            self.faults.append((k, "outlier"))
            z = z + self._outlier_size * signs
        self._last_frame = z.copy()
        return z

    def command_joint_velocities(self, qd) -> None:
        u = np.asarray(qd, dtype=float)
        if u.shape != (self._dof,) or not np.all(np.isfinite(u)):
            raise ValueError(f"qd: expected a finite array of shape ({self._dof},), got {u!r}")
        if self.stopped:
            self.ignored_commands += 1
            return
        q = self._state()
        m = self._rng.standard_normal(self._dof) * self._sigma if self._motion_noise else 0.0
        self._q = q + self._tau * u + m
        self.commands += 1

    def stop(self) -> None:
        self.stopped = True

    # -- simulation only -----------------------------------------------------------------

    def tool_position(self) -> np.ndarray:
        """The true tool position (3,), m."""
        return np.asarray(self._robot.fk(self._state()), dtype=float)[:3, 3].copy()

    def _state(self) -> np.ndarray:
        if self._q is None:
            raise RuntimeError("SimulatedArm: no start configuration; give q0 or call prepare(q_start) "
                               "(vsplan.execute does)")
        return self._q


def __getattr__(name: str):
    # The physics arm imports MuJoCo (an optional extra): only when asked for.
    if name in ("MujocoArm", "MujocoSettings"):
        from vsplan import mujoco_arm

        return getattr(mujoco_arm, name)
    raise AttributeError(f"module 'vsplan.arm' has no attribute {name!r}")
