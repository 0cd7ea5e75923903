"""CaptureController from Python: against a plain NumPy re-implementation of docs/method.md s.3,
gating, predict-only steps, limits, done/abort and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

import vsplan


def measure(model, q):
    return np.asarray(model.camera.measure(model.robot, q, model.target))


class NumpyLqg:
    """docs/method.md s.3 from the engine's h, H and N only: LQR backward, Kalman forward, both online."""

    def __init__(self, model, q, alpha=1.0, beta=1.0, gate=np.inf):
        self.model, self.q = model, np.asarray(q)
        n, l, tau = model.dof, q.shape[0] - 1, model.tau
        A, B = np.eye(n), tau * np.eye(n)
        C, D = alpha * np.eye(n), beta * np.eye(n)
        S = C
        self.L = [None] * l
        for t in range(l - 1, -1, -1):
            L = -np.linalg.solve(B.T @ S @ B + D, B.T @ S @ A)
            S = C + A.T @ S @ A + A.T @ S @ B @ L
            self.L[t] = L
        self.u_nom = np.diff(q, axis=0) / tau
        self.M = np.diag(np.asarray(model.joint_noise_std) ** 2)
        self.P = self.M.copy()
        self.xt = np.zeros(n)
        self.ub = np.zeros(n)
        self.t = 0
        self.gate = gate
        self.rejected = 0

    def step(self, z):
        m, t, tau = self.model, self.t, self.model.tau
        if t > 0:
            self.xt = self.xt + tau * self.ub
            Pm = self.P + self.M
            self.P = Pm
            if z is not None:
                x = self.q[t]
                H = np.asarray(m.camera.measurement_jacobian(m.robot, x, m.target))
                N = np.asarray(m.camera.noise_cov(m.robot, x, m.target))
                S = H @ Pm @ H.T + N
                y = z - measure(m, x) - H @ self.xt
                if y @ np.linalg.solve(S, y) <= self.gate:
                    K = Pm @ H.T @ np.linalg.inv(S)
                    self.xt = self.xt + K @ y
                    I = np.eye(m.dof)
                    self.P = (I - K @ H) @ Pm @ (I - K @ H).T + K @ N @ K.T
                else:
                    self.rejected += 1
        self.ub = self.L[t] @ self.xt
        self.t += 1
        return self.u_nom[t] + self.ub


def test_gate_is_the_chi_square_quantile():
    for p in (0.5, 0.9, 0.999, 0.99999):
        assert vsplan._core.chi_square6_quantile(p) == pytest.approx(chi2.ppf(p, 6), rel=1e-12)
    for x in (0.1, 2.0, 10.0, 40.0):
        assert vsplan._core.chi_square6_cdf(x) == pytest.approx(chi2.cdf(x, 6), rel=1e-12)


def test_matches_numpy_filter_with_dropouts_and_an_outlier(scene):
    sc, model, q = scene
    gate = chi2.ppf(0.999, 6)
    c = vsplan.CaptureController(model, q, unlimited=True)
    assert c.gate_threshold == pytest.approx(gate, rel=1e-12)
    ref = NumpyLqg(model, q, gate=gate)
    rng = np.random.default_rng(3)
    x = q[0] + rng.normal(0.0, np.asarray(model.joint_noise_std))
    for t in range(q.shape[0] - 1):
        N = np.asarray(model.camera.noise_cov(model.robot, x, model.target))
        z = measure(model, x) + rng.normal(0.0, np.sqrt(np.diag(N)))
        if t == 11:
            z = z + 0.25            # an outlier: both must reject it
        if t in (5, 6, 20):
            z = None
        u = c.step(z)
        ur = ref.step(z)
        np.testing.assert_allclose(u, ur, rtol=0, atol=1e-9, err_msg=f"t={t}")
        np.testing.assert_allclose(c.estimate, ref.xt, rtol=0, atol=1e-11, err_msg=f"t={t}")
        np.testing.assert_allclose(c.covariance, ref.P, rtol=1e-9, atol=1e-20, err_msg=f"t={t}")
        x = x + model.tau * u + rng.normal(0.0, np.asarray(model.joint_noise_std))
    assert c.done
    assert c.rejected == ref.rejected == 1
    assert c.missing == 3


def test_outlier_rejected_and_counted_like_a_missing_measurement(scene):
    sc, model, q = scene
    a = vsplan.CaptureController(model, q, unlimited=True)
    b = vsplan.CaptureController(model, q, unlimited=True)
    for t in range(15):
        z = measure(model, q[t])
        if t == 9:
            a.step(z + np.array([0.4, 0, 0, 0, 0.3, 0]))
            b.step(None)
            assert a.last_status["rejected"] and not a.last_status["used"]
            assert a.last_mahalanobis2 > a.gate_threshold
        else:
            a.step(z)
            b.step(z)
        np.testing.assert_array_equal(a.estimate, b.estimate)
        np.testing.assert_array_equal(a.command, b.command)
    assert (a.rejected, a.missing, b.rejected, b.missing) == (1, 0, 0, 1)


def test_predict_only_steps_follow_the_nominal(scene):
    sc, model, q = scene
    c = vsplan.CaptureController(model, q, unlimited=True)
    u_nom = np.diff(q, axis=0) / model.tau
    M = np.diag(np.asarray(model.joint_noise_std) ** 2)
    for t in range(q.shape[0] - 1):
        u = c.step(None)
        np.testing.assert_allclose(u, u_nom[t], atol=1e-15)
        np.testing.assert_allclose(c.covariance, M * (1 + t), rtol=1e-12)
    assert c.done and c.missing == q.shape[0] - 1
    np.testing.assert_array_equal(c.step(None), np.zeros(6))
    assert c.last_status["after_end"]


def test_bad_measurements_are_rejected_not_raised(scene):
    sc, model, q = scene
    c = vsplan.CaptureController(model, q, unlimited=True)
    c.step(measure(model, q[0]))
    c.step(np.zeros(5))
    c.step([np.nan] * 6)
    c.step(np.zeros((2, 3)))
    assert c.invalid == 3 and c.rejected == 3
    assert np.all(np.isfinite(c.estimate))
    with pytest.raises(ValueError, match="z"):
        c.step("not a measurement")


def test_speed_and_acceleration_limits(scene):
    sc, model, q = scene
    u_nom = np.diff(q, axis=0) / model.tau
    vmax = 0.6 * np.abs(u_nom).max()
    amax = 0.5
    # The nominal trajectory is faster than these limits: refused, unless the check is waived
    # to see the clipping at work.
    with pytest.raises(ValueError, match="max_joint_speed"):
        vsplan.CaptureController(model, q, max_joint_speed=vmax, max_joint_accel=np.full(6, amax))
    c = vsplan.CaptureController(model, q, max_joint_speed=vmax, max_joint_accel=np.full(6, amax), abort_deviation=np.inf,
                                 check_limits=False)
    prev = np.zeros(6)
    for t in range(q.shape[0] - 1):
        u = c.step(None)
        assert np.all(np.abs(u) <= vmax * (1 + 1e-12))
        assert np.all(np.abs(u - prev) <= amax * model.tau * (1 + 1e-12))
        prev = u
    assert c.limited > 0


def test_abort_and_reset(scene):
    sc, model, q = scene
    c = vsplan.CaptureController(model, q, gate_probability=1.0, abort_deviation=np.radians(1.0), unlimited=True)
    for t in range(q.shape[0] - 1):
        c.step(measure(model, q[t] + np.radians(3.0)))
        if c.aborted:
            break
    assert c.aborted and not c.done
    np.testing.assert_array_equal(c.command, np.zeros(6))
    c.reset()
    assert not c.aborted and c.t == 0 and c.rejected == 0


def test_bad_construction(scene):
    sc, model, q = scene
    with pytest.raises(ValueError, match="q_traj"):
        vsplan.CaptureController(model, q[:, :5])
    with pytest.raises(ValueError, match="q_traj"):
        vsplan.CaptureController(model, q[:1])
    with pytest.raises(ValueError, match="max_joint_speed"):
        vsplan.CaptureController(model, q, max_joint_speed=np.ones(4))
    with pytest.raises(ValueError, match="gate_probability"):
        vsplan.CaptureController(model, q, gate_probability=0.0)
    with pytest.raises(ValueError, match="P0"):
        vsplan.CaptureController(model, q, P0=np.eye(3))
