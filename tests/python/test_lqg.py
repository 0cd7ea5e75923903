"""LQG-MP propagation against a plain NumPy implementation of docs/method.md s.3-5.

The reference uses the general matrices (A, B, C, D, V, W, F_t, G_t) without exploiting their
structure, computes h by numpy.linalg.inv and SciPy's rotation vector, H by central finite
differences of that h, and N from the formula of API.md, so that it shares nothing with the
engine's camera model but the robot's forward kinematics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import block_diag
from scipy.spatial.transform import Rotation

import vsplan

DATA = Path(__file__).resolve().parents[1] / "data"
COEFFS = dict(k_xy=0.005, k_z=0.008, k_rxy=0.035, k_rz=0.042, floor_t=1e-4, floor_r=1e-4)


def propagate(*args, **kwargs):
    """vsplan.propagate on trajectories chosen for the maths, some beyond the PUMA 560's joint
    limits: the limit check (tested in test_trajectory.py) is waived here."""
    kwargs.setdefault("check_limits", False)
    return vsplan.propagate(*args, **kwargs)


def transform(R, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


# ---------------------------------------------------------------- the independent reference

def h_ref(robot, hand_eye, q, target) -> np.ndarray:
    cTo = np.linalg.inv(robot.fk(q) @ hand_eye) @ target
    return np.r_[cTo[:3, 3], Rotation.from_matrix(cTo[:3, :3]).as_rotvec()]


def H_ref(robot, hand_eye, q, target, step=1e-6) -> np.ndarray:
    cols = []
    for j in range(len(q)):
        dq = np.zeros(len(q))
        dq[j] = step
        cols.append((h_ref(robot, hand_eye, q + dq, target) - h_ref(robot, hand_eye, q - dq, target)) / (2 * step))
    return np.array(cols).T


def N_ref(robot, hand_eye, q, target, c=COEFFS, constant=None) -> np.ndarray:
    if constant is not None:
        return np.diag(np.asarray(constant) ** 2)
    t = h_ref(robot, hand_eye, q, target)[:3]
    d = np.linalg.norm(t)
    phi = np.arccos(t[2] / d)
    s = [c["k_xy"] * d + c["floor_t"], c["k_xy"] * d + c["floor_t"], c["k_z"] * d + c["floor_t"],
         c["k_rxy"] * phi**2 + c["floor_r"], c["k_rxy"] * phi**2 + c["floor_r"], c["k_rz"] * phi**2 + c["floor_r"]]
    return np.diag(np.square(s))


def lqg_mp_ref(robot, hand_eye, target, sigma, tau, q_traj, alpha, beta, P0, constant=None):
    """docs/method.md s.3-5, literally."""
    n = robot.dof
    l = len(q_traj) - 1
    A, B, V, W = np.eye(n), tau * np.eye(n), np.eye(n), np.eye(6)
    C, D = alpha * np.eye(n), beta * np.eye(n)
    M = np.diag(np.square(sigma))
    S = C
    L = [None] * l
    for t in range(l - 1, -1, -1):
        L[t] = -np.linalg.solve(B.T @ S @ B + D, B.T @ S @ A)
        S = C + A.T @ S @ A + A.T @ S @ B @ L[t]
    P = P0.copy()
    R = block_diag(P0, np.zeros((n, n)))
    Rs, Xs, means, covs, Ks, Ps = [R], [P0], [], [], [np.zeros((n, 6))], [P0]

    def tool(t, X):
        means.append(robot.fk(q_traj[t])[:3, 3])
        Jp = robot.jacobian(q_traj[t])[:3]
        covs.append(Jp @ X @ Jp.T)

    tool(0, P0)
    for t in range(1, l + 1):
        H = H_ref(robot, hand_eye, q_traj[t], target)
        N = N_ref(robot, hand_eye, q_traj[t], target, constant=constant)
        Pm = A @ P @ A.T + V @ M @ V.T
        K = Pm @ H.T @ np.linalg.inv(H @ Pm @ H.T + W @ N @ W.T)
        IKH = np.eye(n) - K @ H
        P = IKH @ Pm @ IKH.T + K @ N @ K.T
        F = np.block([[A, B @ L[t - 1]], [K @ H @ A, A + B @ L[t - 1] - K @ H @ A]])
        G = np.block([[V, np.zeros((n, 6))], [K @ H @ V, K @ W]])
        R = F @ R @ F.T + G @ block_diag(M, N) @ G.T
        Rs.append(R)
        Xs.append(R[:n, :n])
        Ks.append(K)
        Ps.append(P)
        tool(t, R[:n, :n])
    return dict(R=np.array(Rs), state_cov=np.array(Xs), ee_mean=np.array(means), ee_cov=np.array(covs),
                L=np.array(L), K=np.array(Ks), P=np.array(Ps))


# ---------------------------------------------------------------- scenes

def capture_scene(robot, q_goal, q_start, steps, hand_eye=None, noise=None, sigma=None, tau=0.05):
    """The paper's set-up: the target is the tool pose at q_goal (capture = tool on target),
    the camera 15 cm behind and 5 cm beside the tool, the trajectory a straight line in joint space."""
    if hand_eye is None:
        hand_eye = transform(np.eye(3), [0.0, 0.05, -0.15])
    if sigma is None:
        sigma = np.deg2rad(np.resize([0.01, 0.05, 0.03, 0.02, 0.01, 0.02], robot.dof))
    cam = vsplan.EyeInHandCamera(hand_eye, noise if noise is not None else vsplan.CameraNoise())
    target = robot.fk(q_goal)
    model = vsplan.Model(robot, cam, target, sigma, tau)
    s = np.linspace(0.0, 1.0, steps + 1)[:, None]
    q_traj = (1 - s) * np.asarray(q_start) + s * np.asarray(q_goal)
    return model, q_traj


def puma_scene(steps=40, **kw):
    robot = vsplan.models.load("puma560")
    q_goal = np.deg2rad([86.0, 52.17, -158.17, -8.0, -82.0, 0.0])
    q_start = np.deg2rad([85.2, 52.6, -117.0, -19.8, -113.9, 3.6])
    return capture_scene(robot, q_goal, q_start, steps, **kw)


def arm7_scene(steps=25):
    robot = vsplan.Robot.from_urdf(str(DATA / "arm7_redundant.urdf"), "arm7_link0", "arm7_hand_tcp")
    q_goal = np.array([0.3, 0.6, -0.2, -1.4, 0.1, 1.9, 0.4])
    return capture_scene(robot, q_goal, q_goal + np.array([0.1, -0.15, 0.1, 0.2, -0.1, 0.1, 0.2]), steps)


def reference_for(model, q_traj, alpha=1.0, beta=1.0, P0=None, constant=None):
    if P0 is None:
        P0 = np.diag(model.joint_noise_std**2)
    return lqg_mp_ref(model.robot, model.camera.hand_eye, model.target, model.joint_noise_std, model.tau, q_traj,
                      alpha, beta, P0, constant=constant)


def assert_rel(actual, expected, rtol, what):
    for t in range(len(expected)):
        scale = np.abs(expected[t]).max()
        err = np.abs(actual[t] - expected[t]).max()
        assert err <= rtol * scale, f"{what}[{t}]: relative error {err / scale:.3g}"


def random_spd(n, seed, scale):
    rng = np.random.default_rng(seed)
    Q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    return scale**2 * Q @ np.diag(rng.uniform(0.2, 3.0, n)) @ Q.T


CASES = [
    dict(alpha=1.0, beta=1.0, P0=None),
    dict(alpha=0.1, beta=10.0, P0=None),
    dict(alpha=20.0, beta=0.05, P0="random"),
    dict(alpha=3.0, beta=0.5, P0="wide"),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"a{c['alpha']}-b{c['beta']}-P0{c['P0']}")
@pytest.mark.parametrize("scene", ["puma560", "arm7_urdf"])
def test_propagate_matches_numpy_reference(case, scene):
    model, q_traj = puma_scene() if scene == "puma560" else arm7_scene()
    n = model.dof
    P0 = None
    if case["P0"] == "random":
        P0 = random_spd(n, 1, 1e-3)
    elif case["P0"] == "wide":
        P0 = np.diag(np.full(n, np.deg2rad(0.5) ** 2))
    b = propagate(model, q_traj, alpha=case["alpha"], beta=case["beta"], P0=P0)
    ref = reference_for(model, q_traj, case["alpha"], case["beta"], P0)
    assert b.state_cov.shape == (len(q_traj), n, n)
    assert b.R.shape == (len(q_traj), 2 * n, 2 * n)
    assert b.ee_mean.shape == (len(q_traj), 3) and b.ee_cov.shape == (len(q_traj), 3, 3)
    # H by finite differences in the reference limits the agreement to ~1e-8.
    assert_rel(b.R, ref["R"], 1e-6, "R")
    assert_rel(b.state_cov, ref["state_cov"], 1e-6, "state_cov")
    assert_rel(b.ee_cov, ref["ee_cov"], 1e-6, "ee_cov")
    assert_rel(b.P, ref["P"], 1e-6, "P")
    assert_rel(b.K[1:], ref["K"][1:], 1e-6, "K")
    np.testing.assert_allclose(b.L, ref["L"], rtol=1e-12)
    np.testing.assert_allclose(b.ee_mean, ref["ee_mean"], atol=1e-12)


def test_propagate_with_constant_camera_noise():
    stds = [2e-3, 2e-3, 4e-3, 1e-2, 1e-2, 2e-2]
    model, q_traj = puma_scene(steps=20, noise=vsplan.CameraNoise.constant(stds))
    b = propagate(model, q_traj, alpha=2.0, beta=0.5)
    ref = reference_for(model, q_traj, 2.0, 0.5, constant=stds)
    assert_rel(b.R, ref["R"], 1e-6, "R")
    assert_rel(b.ee_cov, ref["ee_cov"], 1e-6, "ee_cov")


def test_nominal_trajectory_and_structure():
    model, q_traj = puma_scene(steps=30)
    b = propagate(model, q_traj)
    np.testing.assert_array_equal(b.x_nominal, q_traj)
    np.testing.assert_allclose(b.u_nominal[:-1], np.diff(q_traj, axis=0) / model.tau, rtol=1e-12)
    np.testing.assert_array_equal(b.u_nominal[-1], 0.0)
    n = model.dof
    # R_0 = blkdiag(P0, 0), X_t = top-left block, R symmetric.
    np.testing.assert_array_equal(b.R[0], block_diag(model.motion_cov, np.zeros((n, n))))
    np.testing.assert_array_equal(b.state_cov, b.R[:, :n, :n])
    np.testing.assert_array_equal(b.R, np.swapaxes(b.R, 1, 2))
    # The filter is consistent: cov(true dev - estimate) = [I, -I] R [I; -I] = P_t.
    E = np.hstack([np.eye(n), -np.eye(n)])
    for t in range(len(q_traj)):
        np.testing.assert_allclose(E @ b.R[t] @ E.T, b.P[t], rtol=1e-8, atol=1e-12 * np.abs(b.P[t]).max())
    # z_nominal and noise_var are the camera's at x*_t.
    cam = model.camera
    np.testing.assert_allclose(b.z_nominal[5], cam.measure(model.robot, q_traj[5], model.target), atol=1e-14)
    np.testing.assert_allclose(b.noise_var[5], np.diag(cam.noise_cov(model.robot, q_traj[5], model.target)), rtol=1e-14)
    np.testing.assert_allclose(b.H[5], cam.measurement_jacobian(model.robot, q_traj[5], model.target), atol=1e-14)
    # The paper's camera is unbiased: no mean offset, the tool mean is g(x*_t) (docs/method.md s.9.1).
    np.testing.assert_array_equal(b.measurement_bias, 0.0)
    np.testing.assert_array_equal(b.state_mean, 0.0)
    np.testing.assert_array_equal(b.ee_mean, b.ee_nominal)
    np.testing.assert_allclose(b.ee_nominal, [model.robot.fk(q)[:3, 3] for q in q_traj], atol=1e-15)


def test_arrays_are_views_of_the_belief():
    model, q_traj = puma_scene(steps=10)
    b = propagate(model, q_traj)
    for name in ["state_cov", "R", "ee_mean", "ee_cov", "x_nominal", "u_nominal", "ee_nominal", "state_mean"]:
        a1, a2 = getattr(b, name), getattr(b, name)
        assert np.shares_memory(a1, a2), name          # the engine's buffer, not a copy
        assert not a1.flags.writeable, name
    ee = b.ee_cov
    del b
    assert np.isfinite(ee).all() and ee[0].trace() > 0  # the view keeps the Belief alive


def test_ellipsoid():
    model, q_traj = puma_scene(steps=10)
    b = propagate(model, q_traj)
    center, axes = b.ellipsoid(len(q_traj) - 1, k=3.0)
    np.testing.assert_allclose(center, b.ee_mean[-1])
    # axes A with columns k sqrt(lambda_i) v_i: A A' = k^2 Sigma; columns orthogonal.
    np.testing.assert_allclose(axes @ axes.T, 9.0 * b.ee_cov[-1], rtol=1e-9, atol=1e-20)
    G = axes.T @ axes
    np.testing.assert_allclose(G - np.diag(np.diag(G)), 0.0, atol=1e-9 * np.abs(G).max())
    c2, a2 = b.ellipsoid(-1, k=1.0)
    np.testing.assert_allclose(np.sort(np.linalg.norm(a2, axis=0)), np.sqrt(np.linalg.eigvalsh(b.ee_cov[-1])), rtol=1e-9)
    with pytest.raises(ValueError, match="t"):
        b.ellipsoid(len(q_traj), 3.0)
    with pytest.raises(ValueError, match="k"):
        b.ellipsoid(0, k=-1.0)


def test_monte_carlo_of_the_linearised_closed_loop():
    """Simulates xb_t, xt_t with the engine's gains (LQR ub = L xt, the Kalman filter with
    predict/update) and sampled m_t, n_t, and compares the sample covariance of [xb; xt] at
    the end with R_l element by element within 5 standard errors."""
    model, q_traj = puma_scene(steps=25)
    b = propagate(model, q_traj, alpha=1.0, beta=1.0)
    n, l, tau = model.dof, len(q_traj) - 1, model.tau
    L, K, H, nv = b.L, b.K, b.H, b.noise_var
    runs = 20000
    rng = np.random.default_rng(2022)
    sig = model.joint_noise_std
    xb = rng.multivariate_normal(np.zeros(n), b.R[0][:n, :n], size=runs)
    xt = np.zeros((runs, n))
    for t in range(1, l + 1):
        ub = xt @ L[t - 1].T
        xb = xb + tau * ub + rng.normal(size=(runs, n)) * sig
        pred = xt + tau * ub
        zb = xb @ H[t].T + rng.normal(size=(runs, 6)) * np.sqrt(nv[t])
        xt = pred + (zb - pred @ H[t].T) @ K[t].T
    Y = np.hstack([xb, xt])
    Rs = Y.T @ Y / runs  # mean zero by construction
    R = b.R[-1]
    se = np.sqrt((np.outer(np.diag(R), np.diag(R)) + R**2) / runs)
    z = np.abs(Rs - R) / se
    assert z.max() < 5.0, f"max |R_mc - R| / se = {z.max():.2f}"
    # The test can fail: the paper's printed G (H H V instead of K H V) gives another R.
    assert np.abs(Rs - R).max() < 0.1 * np.abs(R).max()


def test_feedback_narrows_the_spread():
    # Without feedback X_l would be P0 + l M; the LQR on the filter's estimate pulls it in,
    # the more so the more the state is weighted against the control.
    model, q_traj = puma_scene(steps=40)
    l = len(q_traj) - 1
    open_loop = np.trace(model.motion_cov) * (l + 1)
    spread = [np.trace(propagate(model, q_traj, alpha=a).state_cov[-1]) for a in (1.0, 30.0, 1000.0)]
    assert spread[0] < open_loop
    assert spread[2] < spread[1] < spread[0]


def test_bad_inputs_are_named():
    model, q_traj = puma_scene(steps=10)
    with pytest.raises(ValueError, match="q_traj"):
        propagate(model, q_traj[:1])
    with pytest.raises(ValueError, match="q_traj"):
        propagate(model, q_traj[:, :5])
    with pytest.raises(ValueError, match="q_traj"):
        propagate(model, q_traj[0])
    bad = q_traj.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="q_traj"):
        propagate(model, bad)
    bad[3, 2] = np.inf
    with pytest.raises(ValueError, match="q_traj"):
        propagate(model, bad)
    for kw in [dict(alpha=0.0), dict(alpha=-1.0), dict(beta=0.0), dict(beta=float("nan"))]:
        with pytest.raises(ValueError, match=next(iter(kw))):
            propagate(model, q_traj, **kw)
    with pytest.raises(ValueError, match="P0"):
        propagate(model, q_traj, P0=-np.eye(6))
    with pytest.raises(ValueError, match="P0"):
        propagate(model, q_traj, P0=np.diag([1.0, 1, 1, 1, 1, 0]))
    with pytest.raises(ValueError, match="P0"):
        propagate(model, q_traj, P0=np.eye(5))
    asym = np.eye(6) * 1e-6
    asym[0, 1] = 1e-7
    with pytest.raises(ValueError, match="P0"):
        propagate(model, q_traj, P0=asym)


def test_no_update_where_the_target_is_out_of_view():
    model, q_traj = puma_scene(steps=10)
    # Turn the arm about its base for the later rows so that the target ends behind the camera.
    far = q_traj.copy()
    far[7:, 0] += np.pi / 2
    far[7:, 4] += np.pi / 2
    with pytest.raises(ValueError, match="front of the camera"):
        model.camera.measure(model.robot, far[7], model.target)
    assert not model.camera.visible(model.robot, far[7], model.target)
    b = propagate(model, far)
    # docs/method.md s.10: no update where not visible, K_t = 0 and P_t = P-_t.
    seen = np.array([model.camera.visible(model.robot, q, model.target) for q in far])
    np.testing.assert_array_equal(b.visible, seen)
    assert not b.visible[7:].any() and b.visible[1:7].all()
    assert np.all(b.K[7:] == 0)
    M = np.diag(np.asarray(model.joint_noise_std) ** 2)
    np.testing.assert_allclose(b.P[8], b.P[7] + M, rtol=0, atol=1e-18)
    np.testing.assert_allclose(b.noise_var, np.diagonal(b.noise_cov, axis1=1, axis2=2))


def test_means_of_a_biased_camera():
    """docs/method.md s.9.1: with a points camera the measurement bias b_t drives the means of
    the true deviation and its estimate through the closed loop, m_t = F_t m_{t-1} + [0; K_t b_t];
    the tool mean is g(x*_t) + J_t m_x,t. Written here with the full F_t."""
    model, q_traj = puma_scene(steps=30)
    pts = vsplan.PointCamera.square_marker(0.04) + np.array([0.0, 0.05, 0.0])
    cam = vsplan.PointCamera(model.camera.hand_eye, vsplan.CameraIntrinsics(600.0, 600.0, 320.0, 240.0, 640, 480), pts,
                             pixel_std=0.5, margin_px=5.0)
    pm = vsplan.Model(model.robot, cam, model.target, model.joint_noise_std, model.tau)
    b = propagate(pm, q_traj, alpha=1.0, beta=0.01)
    n, tau = pm.dof, pm.tau
    seen = np.asarray(b.visible)
    assert seen[1:].sum() >= 10
    for t in np.flatnonzero(seen):
        np.testing.assert_allclose(b.measurement_bias[t], cam.measurement_bias(pm.robot, q_traj[t], pm.target),
                                   rtol=1e-12, atol=0)
    np.testing.assert_array_equal(b.measurement_bias[~seen], 0.0)
    m = np.zeros(2 * n)
    I = np.eye(n)
    for t in range(1, len(q_traj)):
        BL = tau * b.L[t - 1]
        KH = b.K[t] @ b.H[t]
        F = np.block([[I, BL], [KH, I + BL - KH]])
        m = F @ m + np.r_[np.zeros(n), b.K[t] @ b.measurement_bias[t]]
        np.testing.assert_allclose(b.state_mean[t], m[:n], rtol=1e-10, atol=1e-13 * np.abs(m).max())
        J = pm.robot.jacobian(q_traj[t])[:3]
        np.testing.assert_allclose(b.ee_mean[t], b.ee_nominal[t] + J @ m[:n], rtol=0, atol=1e-15)
    # The mean offset is a sizeable fraction of the final spread, and the covariances are those
    # of the same camera without the bias (LQG-MP is linear: the bias moves only the mean).
    shift = b.ee_mean[-1] - b.ee_nominal[-1]
    assert np.abs(shift / np.sqrt(np.diag(b.ee_cov[-1]))).max() > 0.02
    np.testing.assert_array_equal(b.state_mean[0], 0.0)
