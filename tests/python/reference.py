"""NumPy reference models for the tests and the benchmarks (not part of the installed package):
the closed loop of vsplan.simulate written independently in plain NumPy."""

from __future__ import annotations

import math

import numpy as np


#: Standard DH rows (a, alpha, d, offset) of the shipped PUMA 560 (Corke's parameters), m and rad.
PUMA560_DH = np.array([[0.0, math.pi / 2, 0.0, 0.0], [0.4318, 0.0, 0.0, 0.0], [0.0203, -math.pi / 2, 0.15005, 0.0],
                       [0.0, math.pi / 2, 0.4318, 0.0], [0.0, -math.pi / 2, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])


def numpy_fk(dh: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Standard-DH forward kinematics vectorised over configurations: q (n, dof) -> (n, 4, 4)."""
    n = q.shape[0]
    T = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    for i, (a, alpha, d, off) in enumerate(dh):
        th = q[:, i] + off
        ct, st, ca, sa = np.cos(th), np.sin(th), math.cos(alpha), math.sin(alpha)
        A = np.zeros((n, 4, 4))
        A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = ct, -st * ca, st * sa, a * ct
        A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = st, ct * ca, -ct * sa, a * st
        A[:, 2, 1], A[:, 2, 2], A[:, 2, 3] = sa, ca, d
        A[:, 3, 3] = 1.0
        T = T @ A
    return T


def _theta_u(R: np.ndarray) -> np.ndarray:
    """Rotation vectors of rotations (n, 3, 3), valid away from an angle of pi."""
    c = np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    th = np.arccos(c)
    w = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    s = np.sin(th)
    f = np.where(s > 1e-9, th / (2.0 * np.where(s > 1e-9, s, 1.0)), 0.5 + th * th / 12.0)
    return w * f[:, None]


def numpy_lqg_rollouts(dh: np.ndarray, hand_eye: np.ndarray, target: np.ndarray, noise: dict,
                       joint_noise_std: np.ndarray, tau: float, q_traj: np.ndarray, L: np.ndarray, K: np.ndarray,
                       H: np.ndarray, z_nominal: np.ndarray, P0: np.ndarray, runs: int,
                       seed: int = 0) -> np.ndarray:
    """The closed loop of ``vsplan.simulate`` in plain NumPy, vectorised over the runs (the
    baseline of scripts/bench_simulate.py and an independent check in the tests): a standard-DH
    arm without tool, camera noise ``noise`` = CameraNoise coefficients (k_xy, k_z, k_rxy, k_rz,
    floor_t, floor_r), gains L (l, dof, dof), K (l+1, dof, 6), H (l+1, 6, dof) and h(x*_t) from ``vsplan.propagate``.
    Returns the final tool positions (runs, 3). Runs that lose the target are not handled."""
    rng = np.random.default_rng(seed)
    steps, dof = q_traj.shape[0] - 1, q_traj.shape[1]
    u_nom = np.diff(q_traj, axis=0) / tau
    x = q_traj[0] + rng.multivariate_normal(np.zeros(dof), P0, size=runs)
    xt = np.zeros((runs, dof))
    for t in range(1, steps + 1):
        u = u_nom[t - 1] + xt @ L[t - 1].T
        x = x + tau * u + rng.standard_normal((runs, dof)) * joint_noise_std
        bTc = numpy_fk(dh, x) @ hand_eye
        cTo = np.linalg.inv(bTc) @ target
        tr = cTo[:, :3, 3]
        d = np.linalg.norm(tr, axis=1)
        phi = np.arctan2(np.hypot(tr[:, 0], tr[:, 1]), tr[:, 2])
        std = np.stack([noise["k_xy"] * d + noise["floor_t"], noise["k_xy"] * d + noise["floor_t"],
                        noise["k_z"] * d + noise["floor_t"], noise["k_rxy"] * phi ** 2 + noise["floor_r"],
                        noise["k_rxy"] * phi ** 2 + noise["floor_r"], noise["k_rz"] * phi ** 2 + noise["floor_r"]], axis=1)
        z = np.concatenate([tr, _theta_u(cTo[:, :3, :3])], axis=1) + std * rng.standard_normal((runs, 6))
        pred = xt + tau * (xt @ L[t - 1].T)          # (A + B L) xt with A = I, B = tau I
        xt = pred + (z - z_nominal[t] - pred @ H[t].T) @ K[t].T
    return numpy_fk(dh, x)[:, :3, 3]
