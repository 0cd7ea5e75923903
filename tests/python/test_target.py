"""An uncertain target (docs/method.md s.12) from Python: Model(target_prior_std), the scenario's
[target] prior and offset keys, vsplan.simulate drawing the true target (or a fixed offset)
against the augmented LQG-MP prediction, the same world through SimulatedArm and execute, and
the controller's estimate of the target."""

from __future__ import annotations

import numpy as np
import pytest

import vsplan

PRIOR = np.array([0.003, 0.002, 0.003, np.radians(0.5), np.radians(0.5), np.radians(0.5)])


@pytest.fixture(scope="module")
def uncertain(scene):
    sc, model, q = scene
    m = vsplan.Model(model.robot, model.camera, model.target, model.joint_noise_std, model.tau,
                     target_prior_std=PRIOR)
    return sc, model, m, q


def test_model_takes_a_prior_and_refuses_a_bad_one(uncertain):
    sc, model, m, q = uncertain
    assert m.has_target_prior and m.state_size == 12
    np.testing.assert_array_equal(m.target_prior_std, PRIOR)
    assert not model.has_target_prior and model.state_size == 6
    np.testing.assert_array_equal(model.target_prior_std, np.zeros(6))
    for bad in ([-0.001, 0, 0, 0, 0, 0], [np.nan] * 6, [0.001] * 5):
        with pytest.raises(ValueError, match="target_prior_std"):
            vsplan.Model(model.robot, model.camera, model.target, model.joint_noise_std, model.tau,
                         target_prior_std=bad)
    b = vsplan.propagate(m, q)
    assert b.state_size == 12 and np.asarray(b.R).shape[1:] == (24, 24)
    assert np.asarray(b.K).shape[1:] == (12, 6) and np.asarray(b.L).shape[1:] == (6, 12)
    assert np.asarray(b.goal_shift).shape == (6, 6)
    assert vsplan.propagate(model, q).goal_shift is None


def test_zero_prior_is_the_known_target(uncertain):
    sc, model, m, q = uncertain
    zero = vsplan.Model(model.robot, model.camera, model.target, model.joint_noise_std, model.tau,
                        target_prior_std=np.zeros(6))
    box = sc.box()
    a = vsplan.simulate(model, q, box, 400, seed=3)
    b = vsplan.simulate(zero, q, box, 400, seed=3)
    assert a.successes == b.successes
    np.testing.assert_array_equal(a.final_positions, b.final_positions)


def test_augmented_prediction_agrees_with_a_monte_carlo_that_draws_the_target(uncertain):
    # The check of docs/method.md s.15 with 2e4 runs, each drawing its true target from the prior;
    # the target-blind prediction (the same trajectory, the target taken as known) misses by more.
    # A camera three times noisier than the paper's: with the paper's, the measurements pin the
    # tool's pose relative to the target down so well that the prior hardly matters at the end.
    sc, model0, m0, q = uncertain
    noise = vsplan.CameraNoise(**{k: v * (3.0 if k.startswith("k_") else 1.0) for k, v in sc.camera_noise.items()})
    cam = vsplan.EyeInHandCamera(sc.hand_eye, noise)
    model = vsplan.Model(model0.robot, cam, model0.target, model0.joint_noise_std, model0.tau)
    m = vsplan.Model(model0.robot, cam, model0.target, model0.joint_noise_std, model0.tau, target_prior_std=PRIOR)
    box = sc.box()
    runs = 20000
    b = vsplan.propagate(m, q, alpha=sc.alpha, beta=sc.beta)
    sim = vsplan.simulate(m, b, box, runs, seed=17, keep_runs=False)
    p = vsplan.success_probability(b, box, method="exact", seed=1)
    assert vsplan.prediction_agrees(p, sim.success_rate, runs), (p, sim.success_rate)
    blind = vsplan.success_probability(vsplan.propagate(model, q, alpha=sc.alpha, beta=sc.beta), box,
                                       method="exact", seed=1)
    assert abs(blind - sim.success_rate) > abs(p - sim.success_rate)
    assert not vsplan.prediction_agrees(blind, sim.success_rate, runs), (blind, sim.success_rate)


def test_the_plant_judges_the_tool_against_the_true_target(uncertain):
    # A fixed offset of 4 mm: the same runs through SimulatedArm + execute give vsplan.simulate's
    # numbers, and the end positions are relative to the true target.
    sc, model, m, q = uncertain
    box = sc.box()
    off = vsplan.target_offset_transform([0.004, -0.002, 0.001, 0.0, np.radians(0.5), 0.0])
    sim = vsplan.simulate(m, q, box, 6, seed=4, target_offset=off)
    for r in range(6):
        arm = vsplan.arm.SimulatedArm(m, seed=4, run=r, target_offset=off)
        vsplan.execute(arm, vsplan.CaptureController(m, q, unlimited=True))
        np.testing.assert_allclose(arm.true_target(), np.asarray(m.target) @ off, atol=1e-15)
        rel = arm.tool_pose_from_target()
        np.testing.assert_allclose(sim.final_positions[r], rel[:3, 3], atol=1e-12)
        assert bool(sim.success[r]) == bool(box.contains(np.ascontiguousarray(rel[:3, 3])))
    with pytest.raises(ValueError, match="target_offset"):
        vsplan.simulate(m, q, box, 2, target_offset=np.eye(3))


def test_the_controller_estimates_the_target_offset(uncertain):
    sc, model, m, q = uncertain
    d = np.array([0.004, -0.003, 0.002, np.radians(0.8), np.radians(-0.4), np.radians(0.3)])
    off = vsplan.target_offset_transform(d)
    arm = vsplan.arm.SimulatedArm(m, seed=1, motion_noise=False, measurement_noise=False, target_offset=off)
    c = vsplan.CaptureController(m, q, alpha=sc.alpha, beta=sc.beta, unlimited=True)
    vsplan.execute(arm, c)
    assert c.state_size == 12 and np.asarray(c.covariance).shape == (12, 12)
    assert np.asarray(c.estimate).shape == (6,)
    est = np.asarray(c.estimated_target_offset)
    assert np.linalg.norm(est[:3] - d[:3]) < 1.5e-3
    np.testing.assert_allclose(c.believed_target, np.asarray(m.target) @ vsplan.target_offset_transform(est),
                               atol=1e-12)
    rel = arm.tool_pose_from_target()
    assert np.linalg.norm(rel[:3, 3] - sc.box_center) < 3e-4
    # The target-blind controller in the same noise-free world: its gate rejects every measurement
    # (the offset is not a joint error it could have), and it ends several millimetres off.
    arm = vsplan.arm.SimulatedArm(model, seed=1, motion_noise=False, measurement_noise=False, target_offset=off)
    blind = vsplan.CaptureController(model, q, alpha=sc.alpha, beta=sc.beta, unlimited=True)
    arm.prepare(q[0])
    while not blind.finished:
        arm.command_joint_velocities(blind.step(arm.target_measurement()))
    assert blind.rejected >= len(q) - 2
    assert np.linalg.norm(arm.tool_pose_from_target()[:3, 3] - sc.box_center) > 3e-3


def test_scenario_keys(tmp_path):
    base = vsplan.scenario.load_default()
    sc = base.replace(target__prior_std_mm=[3, 2, 3], target__prior_std_deg=[0.5, 0.5, 0.5],
                      target__offset_mm=[4, 0, 0], target__offset_deg=[0, 1, 0])
    assert sc.has_target_prior
    np.testing.assert_allclose(sc.target_prior_std, PRIOR * [1, 1, 1, 1, 1, 1])
    m = sc.model()
    assert m.has_target_prior
    T = sc.target_offset_transform()
    np.testing.assert_allclose(T[:3, 3], [0.004, 0, 0])
    np.testing.assert_allclose(np.degrees(np.arccos(T[0, 0])), 1.0, atol=1e-9)
    assert base.target_offset_transform() is None and not base.has_target_prior
    with pytest.raises(vsplan.scenario.ScenarioError, match="target.prior_std_mm"):
        base.replace(target__prior_std_mm=[3, -1, 3])
    with pytest.raises(vsplan.scenario.ScenarioError, match="target.offset_deg"):
        base.replace(target__offset_deg=[0, 200, 0])
    # Written out and read back, the keys survive.
    again = vsplan.scenario.load(sc.save(tmp_path / "s.toml"))
    np.testing.assert_allclose(again.target_prior_std, sc.target_prior_std)
    np.testing.assert_allclose(again.target_offset, sc.target_offset)
