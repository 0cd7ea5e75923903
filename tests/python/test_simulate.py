"""vsplan.simulate: the closed-loop Monte Carlo against LQG-MP's prediction and against an
independent NumPy re-implementation of the same closed loop; determinism; bad input."""

import math

import numpy as np
import pytest

import vsplan
from vsplan import _core, validation

import reference


@pytest.fixture(scope="module")
def scene():
    b = validation.build_scenario(validation.default_suite()[0])   # PUMA 560, the paper's goal
    b["belief"] = vsplan.propagate(b["model"], b["q_traj"])
    return b


def test_rate_and_covariance_match_the_prediction(scene):
    belief, box = scene["belief"], scene["box"]
    mean, cov = belief.ee_mean[-1], belief.ee_cov[-1]
    p = _core.success_probability(mean, cov, box, method="exact")
    runs = 5000
    sim = vsplan.simulate(scene["model"], scene["q_traj"], box, runs, seed=3)
    assert sim.diverged == 0 and sim.runs == runs
    assert 0.2 < p < 0.95
    se = math.sqrt(p * (1 - p) / runs)
    assert abs(sim.success_rate - p) < 3.5 * se + 0.005
    lo, hi = sim.confidence_interval
    assert lo <= sim.success_rate <= hi
    # The rate and the interval follow from the final positions and the box.
    inside = np.all(np.abs(sim.final_positions - box.center) <= box.half_width, axis=1)
    assert sim.successes == inside.sum()
    assert np.array_equal(sim.success, inside)
    np.testing.assert_allclose(sim.final_cov, np.cov(sim.final_positions.T), rtol=1e-10, atol=1e-18)
    assert np.linalg.norm(sim.final_cov - cov) / np.linalg.norm(cov) < 0.10
    np.testing.assert_allclose(np.diag(sim.final_cov), np.diag(cov), rtol=0.10)


def test_agrees_with_a_numpy_closed_loop(scene):
    """Same closed loop written in NumPy (own DH kinematics, own camera model, NumPy's
    generator): the two Monte Carlo estimates agree within their sampling errors."""
    m, b = scene["model"], scene["belief"]
    runs = 4000
    noise = dict(k_xy=0.005, k_z=0.008, k_rxy=0.035, k_rz=0.042, floor_t=1e-4, floor_r=1e-4)
    ref = reference.numpy_lqg_rollouts(reference.PUMA560_DH, m.camera.hand_eye, m.target, noise,
                                        m.joint_noise_std, m.tau, scene["q_traj"], np.array(b.L), np.array(b.K),
                                        np.array(b.H), np.array(b.z_nominal), np.diag(m.joint_noise_std ** 2),
                                        runs, seed=5)
    sim = vsplan.simulate(m, scene["q_traj"], scene["box"], runs, seed=5)
    # Variances from 4000 runs each: relative standard error sqrt(2/n) ~ 2.2 % each.
    np.testing.assert_allclose(np.diag(sim.final_cov), np.diag(np.cov(ref.T)), rtol=0.12)
    sd = np.sqrt(np.diag(sim.final_cov))
    assert np.all(np.abs(sim.final_mean - ref.mean(axis=0)) < 4 * sd * math.sqrt(2 / runs) + 1e-6)
    box = scene["box"]
    p_ref = np.mean(np.all(np.abs(ref - box.center) <= box.half_width, axis=1))
    assert abs(sim.success_rate - p_ref) < 4 * math.sqrt(2 * p_ref * (1 - p_ref) / runs)


def test_same_numbers_for_one_and_two_threads(scene):
    a = vsplan.simulate(scene["model"], scene["q_traj"], scene["box"], 257, seed=9, threads=1, keep_traces=True)
    b = vsplan.simulate(scene["model"], scene["q_traj"], scene["box"], 257, seed=9, threads=2, keep_traces=True)
    assert a.threads == 1 and b.threads == 2
    assert np.array_equal(a.final_positions, b.final_positions)
    assert np.array_equal(a.traces, b.traces)
    c = vsplan.simulate(scene["model"], scene["q_traj"], scene["box"], 257, seed=10, threads=2)
    assert not np.array_equal(a.final_positions, c.final_positions)
    assert a.seed == 9


def test_traces(scene):
    l = scene["q_traj"].shape[0] - 1
    sim = vsplan.simulate(scene["model"], scene["q_traj"], scene["box"], 5, seed=1, keep_traces=True)
    assert sim.traces.shape == (5, l + 1, 3)
    np.testing.assert_array_equal(sim.traces[:, -1], sim.final_positions)
    # The first row is the tool at x_0, within a few P0 stds (1e-3 rad) of the nominal start.
    p0 = scene["model"].robot.fk(scene["q_traj"][0])[:3, 3]
    assert np.all(np.linalg.norm(sim.traces[:, 0] - p0, axis=1) < 2e-3)
    assert not sim.traces.flags.writeable
    assert vsplan.simulate(scene["model"], scene["q_traj"], scene["box"], 5).traces is None
    assert np.all(sim.steps_run == l)


def test_box_as_an_array(scene):
    box = scene["box"]
    a = vsplan.simulate(scene["model"], scene["q_traj"], box, 50, seed=2)
    b = vsplan.simulate(scene["model"], scene["q_traj"], np.array([box.center, box.half_width]), 50, seed=2)
    assert a.successes == b.successes


def test_bad_input(scene):
    m, q, box = scene["model"], scene["q_traj"], scene["box"]
    with pytest.raises(ValueError, match="runs"):
        vsplan.simulate(m, q, box, 0)
    with pytest.raises(ValueError, match="box"):
        vsplan.simulate(m, q, np.zeros(3), 10)
    with pytest.raises(ValueError, match="box"):
        vsplan.simulate(m, q, np.zeros((2, 2)), 10)
    with pytest.raises(ValueError, match="half_width"):
        vsplan.simulate(m, q, np.array([box.center, [0.001, -0.001, 0.001]]), 10)
    with pytest.raises(ValueError, match="seed"):
        vsplan.simulate(m, q, box, 10, seed=-1)
    with pytest.raises(ValueError, match="threads"):
        vsplan.simulate(m, q, box, 10, threads=-2)
    with pytest.raises(ValueError, match="P0"):
        vsplan.simulate(m, q, box, 10, P0=np.eye(5))
    with pytest.raises(ValueError, match="q_traj"):
        vsplan.simulate(m, q[:, :5], box, 10)
    # A camera looking backwards: the target is behind it from the first row on.
    back = m.camera.hand_eye.copy()
    back[:3, :3] = np.diag([1.0, -1.0, -1.0])
    away = vsplan.Model(m.robot, vsplan.EyeInHandCamera(back), m.target, m.joint_noise_std, m.tau)
    with pytest.raises(ValueError, match="q_traj.*sees the target at none"):
        vsplan.simulate(away, q, box, 10)


def test_the_validation_suite_and_vsplan_validate_take_one_path(tmp_path):
    """validation.validate_trajectory with a scenario's tracker is vsplan validate's prediction and
    Monte Carlo, number for number (one path: the limits, gate and abort included); without one it
    validates the engine's default tracker, limits included (it used to run without any)."""
    from vsplan import api, report

    sc = vsplan.scenario.load_default()
    model = sc.model()
    q = vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal]), sc.tau, sc.max_joint_speed,
                                 np.full(6, np.radians(60.0)))
    path = report.write_trajectory(tmp_path / "q.csv", q, sc.tau)
    doc = api.run_validate(sc, tmp_path / "v", runs=300, trajectory=path)
    q_read = report.read_trajectory(path, sc.dof, sc.tau)
    res = validation.validate_trajectory(model, q_read, sc.box(), runs=300, seed=sc.seed + 1,
                                         settings=sc.tracker_settings())
    assert res.simulated == doc["montecarlo"]["success_rate"]
    assert res.predicted_truncation == pytest.approx(doc["prediction"]["truncation"], abs=1e-12)
    assert res.predicted_exact == pytest.approx(doc["prediction"]["exact"], abs=5e-3)
    assert (res.ci_low, res.ci_high) == tuple(doc["montecarlo"]["confidence_interval"])
    default = validation.default_tracker(model, alpha=sc.alpha, beta=sc.beta, P0=sc.P0)
    speed, accel = vsplan.default_motion_limits(model.dof)
    assert np.allclose(default.max_joint_speed, speed) and np.allclose(default.max_joint_accel, accel)
