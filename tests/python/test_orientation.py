"""The orientation tolerance (docs/method.md s.11): the belief's 6x6 pose covariance against a
Monte Carlo of the pose error through the real forward kinematics, the 6-D exact probability
against SciPy, the 6-D prediction against the closed-loop Monte Carlo scored in 6-D, loose limits
against the 3-D numbers, the planner's 6-D ranking, the scenario key, and bad input."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import multivariate_normal

import vsplan
from vsplan import validation


@pytest.fixture(scope="module")
def paper():
    b = validation.build_scenario(validation.default_suite()[0])   # PUMA 560, the paper's goal
    b["belief"] = vsplan.propagate(b["model"], b["q_traj"])
    b["O"] = np.asarray(b["model"].target)[:3, :3]
    return b


def rotvec(R):
    return Rotation.from_matrix(R).as_rotvec()


def sampled_pose_error(robot, q_nom, X, O, n, rng):
    """[position; rotvec(O' R)] of the tool at q_nom + dq, dq ~ N(0, X), through robot.fk."""
    L = np.linalg.cholesky(X + 1e-30 * np.eye(X.shape[0]))
    dq = rng.standard_normal((n, X.shape[0])) @ L.T
    T = np.stack([np.asarray(robot.fk(q_nom + d)) for d in dq])
    out = np.empty((n, 6))
    out[:, :3] = T[:, :3, 3]
    out[:, 3:] = Rotation.from_matrix(np.einsum("ji,njk->nik", O, T[:, :3, :3])).as_rotvec()
    return out


def assert_cov_close(C_mc, C, tol):
    """Entries compared in units of the predicted standard deviations (correlation scale)."""
    s = np.sqrt(np.diag(C))
    err = np.abs(C_mc - C) / np.outer(s, s)
    assert err.max() < tol, (err.max(), np.unravel_index(err.argmax(), err.shape))


@pytest.mark.parametrize("t", [0, -1])
def test_pose_cov_against_monte_carlo_of_the_pose_error(paper, t):
    """t = 0: the start, far from the target (a large nominal error e*, where the inverse left
    Jacobian matters); t = -1: the capture pose (e* ~ 0)."""
    belief, model = paper["belief"], paper["model"]
    O = paper["O"]
    X = np.asarray(belief.state_cov[t])
    q_nom = np.asarray(belief.x_nominal[t])
    rng = np.random.default_rng(7)
    samples = sampled_pose_error(model.robot, q_nom, X, O, 20000, rng)
    C = np.asarray(belief.pose_cov[t])
    m = np.asarray(belief.pose_mean[t])
    np.testing.assert_allclose(C[:3, :3], belief.ee_cov[t], rtol=0, atol=1e-20)
    np.testing.assert_allclose(m[:3], belief.ee_mean[t], rtol=0, atol=1e-15)
    T_nom = np.asarray(model.robot.fk(q_nom))
    np.testing.assert_allclose(m[3:], rotvec(O.T @ T_nom[:3, :3]), atol=1e-9)
    assert_cov_close(np.cov(samples.T), C, 0.04)
    se = np.sqrt(np.diag(C) / samples.shape[0])
    assert np.all(np.abs(samples.mean(axis=0) - m) < 5 * se + 1e-3 * np.sqrt(np.diag(C)))
    if t == 0:
        e_nom = m[3:]
        assert np.linalg.norm(e_nom) > 0.1   # the start is well turned away from the target
        # Without the inverse left Jacobian (de = O' J_w dq) the rotation block is measurably off.
        J = np.asarray(model.robot.jacobian(q_nom))
        Gn = O.T @ J[3:]
        naive = Gn @ X @ Gn.T
        s = np.sqrt(np.diag(C[3:, 3:]))
        assert (np.abs(naive - C[3:, 3:]) / np.outer(s, s)).max() > 0.1
    # About another orientation (the target's turned by 0.5 rad): the same check.
    O2 = O @ Rotation.from_rotvec([0.3, -0.2, 0.35]).as_matrix()
    m_b, C_b = belief.pose_stats(t, O2)
    samples_b = sampled_pose_error(model.robot, q_nom, X, O2, 5000, np.random.default_rng(8))
    assert_cov_close(np.cov(samples_b.T), np.asarray(C_b), 0.08)
    np.testing.assert_allclose(np.asarray(m_b)[3:], rotvec(O2.T @ T_nom[:3, :3]), atol=1e-9)


def test_six_dimensional_exact_against_scipy(paper):
    rng = np.random.default_rng(3)
    C = np.asarray(paper["belief"].pose_cov[-1])
    s = np.sqrt(np.diag(C))
    for k in range(4):
        A = rng.normal(size=(6, 6))
        S = np.diag(s) @ (0.5 * np.corrcoef(A @ A.T + 3 * np.eye(6)) + 0.5 * np.corrcoef(C)) @ np.diag(s)
        mean = np.concatenate([[0.4, -0.1, 0.3], np.zeros(3)]) + 0.3 * s * rng.normal(size=6)
        half = (1.5 + 0.5 * k) * s
        box = vsplan.ToleranceBox([0.4, -0.1, 0.3], half[:3], half_angle=half[3:])
        ours = vsplan.success_probability(mean, S, box, method="exact", seed=k)
        ref = multivariate_normal.cdf(box.upper_bounds, mean, S, lower_limit=box.lower_bounds, abseps=1e-5,
                                      releps=0, maxpts=1_000_000)
        assert abs(ours - ref) < 3e-4, (k, ours, ref)
        trunc = vsplan.success_probability(mean, S, box, method="truncation")
        assert abs(trunc - ref) < 0.03
        steps = vsplan.truncation_steps(mean, S, box)
        assert len(steps) == 12 and [st.axis for st in steps] == [i // 2 for i in range(12)]
        assert math.isclose(np.prod([st.probability for st in steps]), trunc, rel_tol=1e-12)


def test_prediction_against_the_monte_carlo_scored_in_six_dimensions(paper):
    """The paper scenario with a 0.25 deg limit on each axis of the rotation error about the
    target frame: tighter than the tool's final angular spread, so the angle limit binds."""
    belief, model, q = paper["belief"], paper["model"], paper["q_traj"]
    flat = paper["box"]
    box = vsplan.ToleranceBox(flat.center, flat.half_width, half_angle=np.radians([0.25] * 3), orientation=paper["O"])
    p6 = vsplan.success_probability(belief, box, method="exact")
    p3 = vsplan.success_probability(belief, flat, method="exact")
    assert p6 < p3 - 0.05   # the angle limit binds
    runs = 20000
    sim6 = vsplan.simulate(model, q, box, runs, seed=11)
    sim3 = vsplan.simulate(model, q, flat, runs, seed=11)
    se = math.sqrt(p6 * (1 - p6) / runs)
    assert abs(sim6.success_rate - p6) <= max(0.01, 3 * se), (sim6.success_rate, p6)
    # The same runs: a 6-D success is a 3-D success, and the 3-D rate agrees with its prediction.
    assert np.all(~np.asarray(sim6.success) | np.asarray(sim3.success))
    assert sim6.successes < sim3.successes
    assert abs(sim3.success_rate - p3) <= max(0.01, 3 * math.sqrt(p3 * (1 - p3) / runs))


def test_loose_angle_limits_give_the_position_numbers(paper):
    belief, model, q = paper["belief"], paper["model"], paper["q_traj"]
    flat = paper["box"]
    loose = vsplan.ToleranceBox(flat.center, flat.half_width, half_angle=np.radians([30.0] * 3), orientation=paper["O"])
    p3 = vsplan.success_probability(belief, flat)
    p6 = vsplan.success_probability(belief, loose)
    assert abs(p6 - p3) < 3e-4   # both within the integrator's 1e-4
    assert math.isclose(vsplan.success_probability(belief, loose, method="truncation"),
                        vsplan.success_probability(belief, flat, method="truncation"), rel_tol=1e-9)
    a = vsplan.simulate(model, q, flat, 500, seed=2)
    b = vsplan.simulate(model, q, loose, 500, seed=2)
    assert a.successes == b.successes
    pa = vsplan.simulate_pbvs(model, q[0], flat, 100, seed=2, steps=100)
    pb = vsplan.simulate_pbvs(model, q[0], loose, 100, seed=2, steps=100)
    assert pa.successes == pb.successes


def test_pbvs_monte_carlo_scores_the_pose(paper):
    model, q = paper["model"], paper["q_traj"]
    flat = paper["box"]
    tight = vsplan.ToleranceBox(flat.center, flat.half_width, half_angle=np.radians([0.01] * 3), orientation=paper["O"])
    a = vsplan.simulate_pbvs(model, q[0], flat, 100, seed=4, steps=100)
    b = vsplan.simulate_pbvs(model, q[0], tight, 100, seed=4, steps=100)
    assert np.all(~np.asarray(b.success) | np.asarray(a.success))
    assert b.successes < a.successes or a.successes == 0


def test_box_pose_test_against_scipy_rotations():
    rng = np.random.default_rng(5)
    O = Rotation.from_rotvec([0.3, -0.2, 0.9]).as_matrix()
    half = np.radians([2.0, 3.0, 4.0])
    box = vsplan.ToleranceBox([0.1, 0.2, 0.3], 0.01, half_angle=half, orientation=O)
    assert box.has_angles and box.dimension == 6
    np.testing.assert_allclose(box.half_angle, half)
    np.testing.assert_allclose(box.orientation, O)
    inside = 0
    for _ in range(300):
        e = rng.uniform(-1.5, 1.5, size=3) * half
        T = np.eye(4)
        T[:3, :3] = O @ Rotation.from_rotvec(e).as_matrix()
        T[:3, 3] = [0.1, 0.2, 0.3] + rng.uniform(-0.012, 0.012, size=3)
        want = bool(np.all(np.abs(rotvec(O.T @ T[:3, :3])) <= half) and np.all(np.abs(T[:3, 3] - box.center) <= 0.01))
        assert box.contains(T) == want
        assert box.contains(T[:3, 3]) == bool(np.all(np.abs(T[:3, 3] - box.center) <= 0.01))
        np.testing.assert_allclose(box.rotation_error(T), rotvec(O.T @ T[:3, :3]), atol=1e-12)
        inside += want
    assert 0 < inside < 300
    same = pickle.loads(pickle.dumps(box))
    np.testing.assert_allclose(same.half_angle, half)
    np.testing.assert_allclose(same.orientation, O)
    # One number for all three axes; no angles by default.
    np.testing.assert_allclose(vsplan.ToleranceBox(np.zeros(3), 0.01, half_angle=0.05).half_angle, [0.05] * 3)
    assert vsplan.ToleranceBox(np.zeros(3), 0.01).half_angle is None


@pytest.mark.parametrize("kw,word", [
    ({"half_angle": 0.0}, "half_angle"),
    ({"half_angle": [0.1, -0.1, 0.1]}, "half_angle"),
    ({"half_angle": [0.1, float("nan"), 0.1]}, "half_angle"),
    ({"half_angle": [0.1, 0.1]}, "half_angle"),
    ({"half_angle": 0.1, "orientation": np.diag([1.0, 1.0, -1.0])}, "orientation"),
    ({"half_angle": 0.1, "orientation": np.eye(3) * 1.1}, "orientation"),
    ({"half_angle": 0.1, "orientation": np.eye(4)}, "orientation"),
])
def test_box_bad_input(kw, word):
    with pytest.raises(ValueError, match=word):
        vsplan.ToleranceBox(np.zeros(3), 0.01, **kw)


def test_success_probability_bad_input(paper):
    box = vsplan.ToleranceBox(np.zeros(3), 0.01, half_angle=0.1)
    with pytest.raises(ValueError, match="mean"):
        vsplan.success_probability(np.zeros(3), np.eye(3) * 1e-6, box)
    with pytest.raises(ValueError, match="cov"):
        vsplan.success_probability(np.zeros(6), np.eye(3) * 1e-6, box)
    with pytest.raises(ValueError, match="t"):
        vsplan.success_probability(paper["belief"], box, t=10**6)
    with pytest.raises(ValueError, match="method"):
        vsplan.success_probability(paper["belief"], box, method="nope")


def test_planner_ranks_by_the_six_dimensional_probability(paper):
    model = paper["model"]
    flat = paper["box"]
    box = vsplan.ToleranceBox(flat.center, flat.half_width, half_angle=np.radians([0.3] * 3), orientation=paper["O"])
    plan = vsplan.plan(model, paper["q_traj"][0], box, candidates=4, seed=1, keep_beliefs=True, threads=1)
    want = [vsplan.success_probability(b, box, method="exact", seed=0) for b in plan.beliefs]
    np.testing.assert_allclose(plan.probabilities, want, atol=1e-12)
    assert int(plan.best) == int(np.argmax(want))
    flat_probs = [vsplan.success_probability(b, flat) for b in plan.beliefs]
    assert np.all(np.asarray(plan.probabilities) <= np.asarray(flat_probs) + 3e-4)


def test_scenario_half_angle_deg(tmp_path):
    sc = vsplan.scenario.load_default()
    assert sc.box_half_angle is None and not sc.box().has_angles
    a = sc.replace(tolerance__half_angle_deg=[1.0, 2.0, 3.0])
    np.testing.assert_allclose(a.box_half_angle, np.radians([1.0, 2.0, 3.0]))
    box = a.box()
    assert box.has_angles
    np.testing.assert_allclose(box.orientation, a.target[:3, :3], atol=1e-15)
    one = sc.replace(tolerance__half_angle_deg=[2.0])
    np.testing.assert_allclose(one.box_half_angle, np.radians([2.0] * 3))
    turned = sc.replace(tolerance__half_angle_deg=[2.0], tolerance__rpy_deg=[10.0, 0.0, 90.0])
    np.testing.assert_allclose(turned.box().orientation, vsplan.scenario.rpy_to_matrix(np.radians([10.0, 0.0, 90.0])),
                               atol=1e-15)
    assert a.summary()["box_half_angle_rad"] == pytest.approx(np.radians([1.0, 2.0, 3.0]).tolist())
    # Written back and read again.
    again = vsplan.scenario.load(a.save(tmp_path / "a.toml"))
    np.testing.assert_allclose(again.box_half_angle, a.box_half_angle)
    for bad, word in [([0.0, 1.0, 1.0], "half_angle_deg"), ([1.0, 2.0], "half_angle_deg"),
                      ([-1.0], "half_angle_deg"), ([200.0], "half_angle_deg")]:
        with pytest.raises(ValueError, match=word):
            sc.replace(tolerance__half_angle_deg=bad)
    with pytest.raises(ValueError, match="rpy_deg"):
        sc.replace(tolerance__rpy_deg=[0.0, 0.0, 0.0])      # without half_angle_deg


def test_orientation_figures(tmp_path):
    from vsplan import figures as F

    n = 60
    t = np.arange(n) * 0.05
    mean = np.zeros((n, 6))
    mean[:, 3:] = np.radians(0.1) * np.sin(t)[:, None]
    A = np.random.default_rng(0).normal(size=(6, 6))
    cov = np.array([(A @ A.T + np.eye(6)) * 1e-6 * (1 + k / n) for k in range(n)])
    p = F.orientation_bands(tmp_path / "b.png", t, mean, cov, np.radians([0.3, 0.3, 0.5]))
    q = F.orientation_marginals(tmp_path / "m.png", mean[-1], cov[-1], np.radians([0.3, 0.3, 0.5]),
                                probability=0.8, position_probability=0.9)
    assert p.read_bytes()[:4] == b"\x89PNG" and q.read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ValueError, match="pose_cov"):
        F.orientation_bands(tmp_path / "x.png", t, mean, cov[:, :3, :3], np.radians([0.3] * 3))


def _cli(*args):
    import os
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "vsplan", *map(str, args)], capture_output=True, text=True,
                          env=dict(os.environ, MPLBACKEND="Agg"), timeout=300)


def test_cli_validate_and_plan_score_in_six_dimensions(tmp_path):
    import json
    from pathlib import Path

    small = Path(__file__).resolve().parent.parent / "data" / "scenarios" / "small.toml"
    sc = vsplan.scenario.load(small).replace(tolerance__half_angle_deg=[0.5])
    path = sc.save(tmp_path / "angles.toml")
    r = _cli("validate", path, "--runs", "30", "--output", tmp_path / "v", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    pred = doc["prediction"]
    assert pred["exact"] <= pred["exact_position"] + 3e-4
    assert len(pred["truncation_steps_pose"]) == 12
    np.testing.assert_allclose(pred["half_angle_rad"], np.radians([0.5] * 3))
    for f in ("orientation_bands.png", "orientation_marginals.png"):
        assert (tmp_path / "v" / f).is_file() and f in doc["files"]
    assert doc["scenario"]["box_half_angle_rad"] == pytest.approx(np.radians([0.5] * 3).tolist())
    r = _cli("plan", path, "--output", tmp_path / "p", "--json")
    assert r.returncode == 0, r.stderr
    plan = json.loads(r.stdout)
    method = plan["plan"]["method"]
    assert plan["prediction"][method] == pytest.approx(max(plan["plan"]["probabilities"]), abs=1e-12)
    assert "exact_position" in plan["prediction"]


def _inverse_left_jacobian(e):
    """SO(3)'s inverse left Jacobian at the rotation vector e (docs/method.md s.11), from its series
    coefficient 1/theta^2 - (1 + cos theta) / (2 theta sin theta)."""
    th = np.linalg.norm(e)
    S = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
    c = 1.0 / 12.0 if th < 1e-4 else 1.0 / th**2 - (1 + np.cos(th)) / (2 * th * np.sin(th))
    return np.eye(3) - 0.5 * S + c * S @ S


def test_pose_mean_carries_the_bias_of_a_points_camera(paper):
    """A points camera's measurement bias moves the state mean m_x (docs/method.md s.9.1); the
    pose mean's rotation part is then log(O' R(x*)) + Lw(e*) O' J_w m_x, and the covariance's
    rotation rows are Lw(e*) O' J_w, both written here from the robot's own Jacobian."""
    model, q = paper["model"], paper["q_traj"]
    pts = vsplan.PointCamera.square_marker(0.04) + np.array([0.0, 0.05, 0.0])
    cam = vsplan.PointCamera(model.camera.hand_eye, vsplan.CameraIntrinsics(600.0, 600.0, 320.0, 240.0, 640, 480), pts,
                             pixel_std=0.5, margin_px=5.0)
    pm = vsplan.Model(model.robot, cam, model.target, model.joint_noise_std, model.tau)
    b = vsplan.propagate(pm, q, alpha=1.0, beta=0.01)
    O = paper["O"]
    assert np.abs(np.asarray(b.state_mean)).max() > 0
    for t in (len(q) // 2, len(q) - 1):
        mx = np.asarray(b.state_mean[t])
        J = np.asarray(pm.robot.jacobian(q[t]))
        R = np.asarray(pm.robot.fk(q[t]))[:3, :3]
        e_nom = rotvec(O.T @ R)
        G = _inverse_left_jacobian(e_nom) @ O.T @ J[3:]
        np.testing.assert_allclose(b.pose_mean[t][:3], b.ee_mean[t], rtol=0, atol=1e-15)
        np.testing.assert_allclose(b.pose_mean[t][3:], e_nom + G @ mx, rtol=0, atol=1e-12)
        B = np.vstack([J[:3], G])
        X = np.asarray(b.state_cov[t])
        np.testing.assert_allclose(b.pose_cov[t], B @ X @ B.T, rtol=1e-9, atol=1e-20)


def test_pbvs_prediction_in_six_dimensions(paper):
    """PbvsPrediction.probability with an angle box needs the model, and then equals the 6-D number
    from its joint covariance through the tool Jacobian (vsplan.api.pbvs_pose_stats)."""
    model, q = paper["model"], paper["q_traj"]
    flat = paper["box"]
    box = vsplan.ToleranceBox(flat.center, flat.half_width, half_angle=np.radians([0.3] * 3), orientation=paper["O"])
    pred = vsplan.predict_pbvs(model, q[0], steps=100)
    with pytest.raises(ValueError, match="model"):
        pred.probability(box)
    m6, c6 = vsplan.api.pbvs_pose_stats(model, pred, box.orientation)
    np.testing.assert_allclose(m6[:3], pred.ee_mean[-1], atol=1e-15)
    np.testing.assert_allclose(c6[:3, :3], pred.ee_cov[-1], rtol=1e-9, atol=1e-20)
    for method in ("exact", "truncation"):
        assert pred.probability(box, method=method, model=model) == pytest.approx(
            vsplan.success_probability(m6, c6, box, method=method), abs=1e-12)
    assert pred.probability(flat) == vsplan.success_probability(pred.ee_mean[-1], pred.ee_cov[-1], flat)
