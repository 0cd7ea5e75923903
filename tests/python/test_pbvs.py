"""vsplan.predict_pbvs and vsplan.simulate_pbvs: the ViSP PBVS baseline's convergence, its
Monte Carlo against the linearised prediction, determinism and bad input."""

import math

import numpy as np
import pytest

import vsplan
from vsplan import _core, validation


@pytest.fixture(scope="module")
def scene():
    return validation.build_scenario(validation.default_suite()[0])


def test_noise_free_run_converges_on_the_target(scene):
    m, q0, box = scene["model"], scene["q_start"], scene["box"]
    sim = vsplan.simulate_pbvs(m, q0, box, 1, noise=False, keep_traces=True)
    assert np.linalg.norm(sim.final_positions[0] - box.center) < 1e-4
    assert sim.steps_run[0] < 200 and sim.success_rate == 1.0
    pred = vsplan.predict_pbvs(m, q0)
    assert pred.converged_step == sim.steps_run[0]
    np.testing.assert_allclose(pred.ee_mean, sim.traces[0], atol=1e-12)
    assert pred.q.shape == (201, 6) and pred.ee_cov.shape == (201, 3, 3) and pred.state_cov.shape == (201, 6, 6)
    # The nominal tool follows forward kinematics of the nominal joints.
    np.testing.assert_allclose(pred.ee_mean[57], m.robot.fk(pred.q[57])[:3, 3], atol=1e-12)


def test_monte_carlo_matches_the_linearised_prediction(scene):
    m, q0, box = scene["model"], scene["q_start"], scene["box"]
    pred = vsplan.predict_pbvs(m, q0, steps=120)
    runs = 700
    sim = vsplan.simulate_pbvs(m, q0, box, runs, seed=2, steps=120)
    assert sim.diverged == 0
    assert np.linalg.norm(sim.final_mean - box.center) < 2e-3      # on average within 2 mm
    cov = pred.ee_cov[-1]
    np.testing.assert_allclose(np.diag(sim.final_cov), np.diag(cov), rtol=0.2)
    p = pred.probability(box, method="exact")
    assert abs(p - _core.success_probability(pred.ee_mean[-1], cov, box, method="exact")) < 1e-3
    assert abs(sim.success_rate - p) < 3.5 * math.sqrt(p * (1 - p) / runs) + 0.01


def test_constant_gain_is_slower_than_the_adaptive_default(scene):
    m, q0 = scene["model"], scene["q_start"]
    target = scene["box"].center
    adaptive = vsplan.predict_pbvs(m, q0, steps=100)
    constant = vsplan.predict_pbvs(m, q0, steps=100, adaptive_ratio=1.0)
    assert np.linalg.norm(adaptive.ee_mean[-1] - target) < np.linalg.norm(constant.ee_mean[-1] - target)
    # Constant gain: the camera error decays like (1 - gain tau)^t, so about 8 % is left after 100 periods.
    e0 = np.linalg.norm(constant.ee_mean[0] - target)
    assert np.linalg.norm(constant.ee_mean[-1] - target) < 0.2 * e0


def test_same_numbers_for_one_and_two_threads(scene):
    m, q0, box = scene["model"], scene["q_start"], scene["box"]
    a = vsplan.simulate_pbvs(m, q0, box, 21, seed=4, steps=30, threads=1, keep_traces=True)
    b = vsplan.simulate_pbvs(m, q0, box, 21, seed=4, steps=30, threads=2, keep_traces=True)
    assert np.array_equal(a.final_positions, b.final_positions)
    assert np.array_equal(a.traces, b.traces)


def test_joint_speed_limit(scene):
    pred = vsplan.predict_pbvs(scene["model"], scene["q_start"], steps=30, max_joint_speed=np.full(6, 0.01))
    assert np.abs(pred.qd).max() <= 0.01 + 1e-12


def test_bad_input(scene):
    m, q0, box = scene["model"], scene["q_start"], scene["box"]
    with pytest.raises(ValueError, match="runs"):
        vsplan.simulate_pbvs(m, q0, box, 0)
    with pytest.raises(ValueError, match="gain"):
        vsplan.simulate_pbvs(m, q0, box, 5, gain=0.0)
    with pytest.raises(ValueError, match="gain"):
        vsplan.predict_pbvs(m, q0, gain=-0.5)
    with pytest.raises(ValueError, match="steps"):
        vsplan.simulate_pbvs(m, q0, box, 5, steps=0)
    with pytest.raises(ValueError, match="steps"):
        vsplan.predict_pbvs(m, q0, steps=0)
    with pytest.raises(ValueError, match="box"):
        vsplan.simulate_pbvs(m, q0, [1.0, 2.0], 5)
    with pytest.raises(ValueError, match="q_start"):
        vsplan.simulate_pbvs(m, q0[:4], box, 5)
    with pytest.raises(ValueError, match="max_joint_speed"):
        vsplan.predict_pbvs(m, q0, max_joint_speed=np.ones(3))
    with pytest.raises(ValueError, match="adaptive_ratio"):
        vsplan.predict_pbvs(m, q0, adaptive_ratio=0.5)
    with pytest.raises(ValueError, match="step"):
        vsplan.predict_pbvs(m, q0, steps=5).probability(box, step=9)
    back = m.camera.hand_eye.copy()
    back[:3, :3] = np.diag([1.0, -1.0, -1.0])
    away = vsplan.Model(m.robot, vsplan.EyeInHandCamera(back), m.target, m.joint_noise_std, m.tau)
    with pytest.raises(ValueError, match="q_start.*in front of the camera"):
        vsplan.simulate_pbvs(away, q0, box, 5)
    with pytest.raises(ValueError, match="q_start"):
        vsplan.predict_pbvs(away, q0)
