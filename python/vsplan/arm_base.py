"""The arm interface of the online loop: what :func:`vsplan.execute` drives.

Read the joints, read the camera's measurement of the target, command joint velocities for one
control period, stop. A real arm implements it over its driver; :class:`vsplan.arm.SimulatedArm`
(the engine's Gaussian plant) and :class:`vsplan.arm.MujocoArm` (physics) are the two shipped.
"""

from __future__ import annotations

import abc

import numpy as np

__all__ = ["Arm"]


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
