"""Re-planning online (vsplan.ReplanningController, docs/method.md s.18): run by vsplan.execute on
the simulated arm, reproducible with wait=True, a switch splices the new plan on at a point of
rest with the old trajectory's rows before it, and over paired simulated runs it never lowers
the success rate of the fixed plan."""

from __future__ import annotations

import numpy as np
import pytest

import vsplan
from vsplan.control import _rest_rows


@pytest.fixture(scope="module")
def scene():
    sc = vsplan.scenario.load_default()
    st = vsplan.TrackerSettings(alpha=sc.alpha, beta=sc.beta, P0=sc.P0)
    return sc, sc.model(), sc.box(), st


def _controller(scene, **kw):
    sc, model, box, st = scene
    args = dict(period=0.1, candidates=4, alpha=sc.alpha, beta=sc.beta, seed=3, settings=st, wait=True,
                unlimited=True) | kw
    return vsplan.ReplanningController(model, sc.q_start, box, **args)


def _in_box(sc, model, q):
    p = np.asarray(model.robot.fk(q))[:3, 3]
    return bool(np.all(np.abs(p - sc.box_center) <= sc.box_half_width))


def test_execute_runs_it_and_wait_makes_it_reproducible(scene):
    sc, model, box, st = scene
    logs = []
    for _ in range(2):
        rc = _controller(scene, margin=-1.0)     # take every re-plan: the splice is exercised
        log = vsplan.execute(vsplan.arm.SimulatedArm(model, seed=5), rc)
        assert log.stop_reason == "done" and rc.done and rc.plans > 0
        logs.append((log, rc))
    (a, ra), (b, rb) = logs
    np.testing.assert_array_equal(a.final_q, b.final_q)
    assert ra.replans == rb.replans >= 1
    assert [s.step for s in ra.switches] == [s.step for s in rb.switches]


def test_a_switch_keeps_the_old_rows_up_to_a_point_of_rest(scene):
    sc, model, box, st = scene
    rc = _controller(scene, margin=-1.0)
    old = rc.trajectory.copy()
    arm = vsplan.arm.SimulatedArm(model, seed=2)
    arm.prepare(old[0].copy())
    while not rc.switches and not rc.done:
        rc.step(arm.target_measurement())
        arm.command_joint_velocities(rc.command)
    assert rc.switches, "no re-plan was taken"
    sw = rc.switches[0]
    new = rc.trajectory
    assert rc.trajectory_start == sw.step
    r = sw.splice_step
    np.testing.assert_array_equal(new[:r + 1], old[sw.step:sw.step + r + 1])
    # The splice row is a point of rest of the old trajectory, and the new trajectory ends at a
    # capture configuration of the target.
    assert sw.step + r in _rest_rows(old, model.tau, rc._accel)
    np.testing.assert_allclose(np.asarray(model.robot.fk(new[-1]))[:3, 3], sc.box_center, atol=1e-6)
    # Velocities stay within the limits but for the one-period slack at the splice.
    v = np.abs(np.diff(new, axis=0)) / model.tau
    assert np.all(v <= np.radians(20.0) * 1.001 + 1e-9)


def test_replanning_never_lowers_the_simulated_success(scene):
    """Paired runs (the same arm seeds, vsplan.simulate_replanning): the re-planning controller
    against the fixed plan it starts from, within 3 standard errors of the paired difference;
    the end positions of the fixed plan are those of vsplan.simulate's runs, which share the arm."""
    sc, model, box, st = scene
    runs = 40
    res = vsplan.simulate_replanning(model, sc.q_start, box, runs, seed=9, plan_seed=3, period=0.5, candidates=4,
                                     alpha=sc.alpha, beta=sc.beta, settings=st)
    mean, se = res.paired_difference
    assert mean >= -3 * max(se, 1.0 / runs)
    assert res.runs == runs and res.replans.shape == (runs,)
    sim = vsplan.simulate(model, _controller(scene, period=0.5).initial_trajectory, box, runs, seed=9, settings=st)
    np.testing.assert_array_equal(res.fixed_final_positions, np.asarray(sim.final_positions))
    assert res.fixed_successes == sim.successes


@pytest.mark.parametrize("kw, match", [
    (dict(period=0.01), r"period: expected a re-planning period of at least the control period tau = 0.05 s"),
    (dict(candidates=0), r"candidates: expected an integer >= 1"),
    (dict(seed=-2), r"seed: expected an integer >= 0"),
    (dict(margin=2.0), r"margin: expected"),
    (dict(settings="x"), r"settings: expected None or a vsplan.TrackerSettings"),
    (dict(threads=2), r"threads: set by ReplanningController"),
])
def test_bad_input(scene, kw, match):
    with pytest.raises(ValueError, match=match):
        _controller(scene, **kw)


def test_cli_replan(tmp_path, capsys):
    import json

    from vsplan import cli

    out = tmp_path / "rp"
    assert cli.main(["replan", "--runs", "4", "--candidates", "3", "--period", "0.5", "--margin", "-1",
                     "--output", str(out), "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)["replan"]
    assert d["runs"] == 4 and d["switches"]["total"] >= 0 and d["period_s"] == pytest.approx(0.5)
    assert len(d["switches"]["steps"]) == 4 and 0 <= d["replanning"]["success_rate"] <= 1
    assert all(t >= 0 for run in d["switches"]["times_s"] for t in run)
    for name in ("replan.json", "trajectory.csv", "scenario.toml", "replan.png"):
        assert (out / name).is_file(), name
    assert cli.main(["replan", "--runs", "0", "--output", str(tmp_path / "x"), "--quiet"]) == 2
    assert cli.main(["replan", "--runs", "2", "--period", "0.01", "--output", str(tmp_path / "y"), "--quiet"]) == 2
    assert "period: expected a re-planning period of at least" in capsys.readouterr().err


# -- an uncertain target (docs/method.md s.12, s.18) -------------------------------------------------


def _uncertain(sc, model, prior_mm, prior_deg):
    prior = np.r_[[prior_mm * 1e-3] * 3, [np.radians(prior_deg)] * 3]
    return vsplan.Model(model.robot, model.camera, model.target, model.joint_noise_std, model.tau,
                        target_prior_std=prior)


def _limited(sc):
    return vsplan.TrackerSettings(alpha=sc.alpha, beta=sc.beta, P0=sc.P0, max_joint_speed=sc.max_joint_speed,
                                  max_joint_accel=sc.max_joint_accel)


def test_replanning_to_the_believed_target_raises_the_success_when_the_target_is_off(scene):
    # The true target 2.4 cm and 5.7 deg from the believed one (tolerance 2.5 mm), on trajectories
    # timed at the limits (limit_fraction=1): the fixed plan's tracker moves its goal by the linear
    # shift Gamma dt with no room left in the limits, and mostly misses; the re-planner plans to the
    # believed target and mostly captures. (With the default room, docs/method.md s.19, the fixed
    # plan itself captures most of these runs: test_room_lets_the_fixed_plan_follow_the_believed_target.)
    sc, model, box, st = scene
    m = _uncertain(sc, model, 15, 3)
    off = vsplan.target_offset_transform([0.02, -0.01, 0.01, np.radians(4), 0.0, np.radians(-4)])
    r = vsplan.simulate_replanning(m, sc.q_start, box, 30, seed=5, plan_seed=3, target_offset=off, period=0.1,
                                   candidates=8, alpha=sc.alpha, beta=sc.beta, settings=_limited(sc),
                                   limit_fraction=1.0)
    mean, se = r.paired_difference
    assert r.replans.min() >= 1
    assert mean > 3 * se and r.success_rate >= r.fixed_success_rate + 0.3, (r.success_rate, r.fixed_success_rate)


def test_room_lets_the_fixed_plan_follow_the_believed_target(scene):
    # The same offset with the default room to correct: the fixed plan's goal shift fits inside the
    # limits and it captures most runs; re-planning has little left to win and does not lose.
    sc, model, box, st = scene
    m = _uncertain(sc, model, 15, 3)
    off = vsplan.target_offset_transform([0.02, -0.01, 0.01, np.radians(4), 0.0, np.radians(-4)])
    r = vsplan.simulate_replanning(m, sc.q_start, box, 30, seed=5, plan_seed=3, target_offset=off, period=0.1,
                                   candidates=8, alpha=sc.alpha, beta=sc.beta, settings=_limited(sc))
    assert r.fixed_success_rate >= 0.8, r.fixed_success_rate
    assert r.paired_difference[0] >= -max(2 * r.paired_difference[1], 1e-12)


def test_replanning_with_an_uncertain_target_never_lowers_the_success(scene):
    # The true target drawn from a 3 mm, 0.5 deg prior: the believed target is rarely off by more
    # than the tolerance, and re-planning must not cost anything.
    sc, model, box, st = scene
    m = _uncertain(sc, model, 3, 0.5)
    r = vsplan.simulate_replanning(m, sc.q_start, box, 40, seed=7, plan_seed=3, period=0.1, candidates=8,
                                   alpha=sc.alpha, beta=sc.beta, settings=_limited(sc))
    mean, se = r.paired_difference
    assert mean >= -max(2 * se, 1e-12), (r.success_rate, r.fixed_success_rate)


def test_a_switch_recentres_the_model_on_the_believed_target(scene):
    sc, model, box, st = scene
    m = _uncertain(sc, model, 15, 3)
    d = np.array([0.02, -0.01, 0.01, np.radians(4), 0.0, np.radians(-4)])
    rc = vsplan.ReplanningController(m, sc.q_start, box, period=0.1, candidates=8, alpha=sc.alpha, beta=sc.beta,
                                     seed=3, settings=_limited(sc), wait=True, limit_fraction=1.0)
    arm = vsplan.arm.SimulatedArm(m, seed=5, motion_noise=False, measurement_noise=False,
                                  target_offset=vsplan.target_offset_transform(d))
    vsplan.execute(arm, rc)
    rc.close()
    assert rc.replans >= 1
    used = np.asarray(rc.model_in_use.target)
    assert not np.array_equal(used, np.asarray(m.target))
    # The model in use sits near the true target: what is left of the error is the estimate's.
    assert np.linalg.norm(used[:3, 3] - arm.true_target()[:3, 3]) < 2e-3
    np.testing.assert_allclose(rc.believed_target[:3, 3], arm.true_target()[:3, 3], atol=2e-3)
    assert np.linalg.norm(arm.tool_pose_from_target()[:3, 3] - sc.box_center) < 2.5e-3


def test_the_mean_end_pose_uses_the_full_gain_matrices():
    """vsplan.control._mean_end_pose runs the tracker's law u = u* + L_t xt with L_t (dof, dof + 6)
    whole: on the integrator, whose gains are lambda_t I and -lambda_t Gamma, it equals the scalar
    special form it replaced; with gains that are not of that form, their off-diagonal terms act."""
    from types import SimpleNamespace

    from vsplan.control import _mean_end_pose

    sc = vsplan.scenario.load("uncertain_target")
    model = sc.model()
    plan = vsplan.plan(model, sc.q_start, sc.box(), candidates=2, seed=0, check_runs=0)
    q = np.asarray(plan.best_trajectory)
    b = vsplan.propagate(model, q, alpha=sc.alpha, beta=sc.beta, P0=np.eye(model.state_size) * 1e-6,
                         check_limits=False)
    L, G, dof = np.asarray(b.L), np.asarray(b.goal_shift), model.dof
    assert np.allclose(L[:, :, :dof], L[:, :1, :1] * np.eye(dof)) and np.allclose(L[:, :, dof:], -L[:, :, :dof] @ G)
    unlimited = SimpleNamespace(max_joint_speed=None, max_joint_accel=None)
    est, d = np.full(dof, 2e-3), np.array([3e-3, -2e-3, 1e-3, 0.01, -0.02, 0.005])
    row = 10

    def scalar_form(gains):
        lam, x = gains[:, 0, 0], est + model.tau * (np.zeros(dof) - np.diff(q, axis=0)[row - 1] / model.tau)
        for t in range(row, lam.size):
            x = x + model.tau * lam[t] * (x - G @ d)
        return x

    T = _mean_end_pose(model, b, q, row, est, d, np.zeros(dof), unlimited)
    believed = np.asarray(model.target) @ np.asarray(vsplan.target_offset_transform(d))
    expect = np.asarray(model.target) @ np.linalg.inv(believed) @ np.asarray(model.robot.fk(q[-1] + scalar_form(L)))
    assert np.allclose(T, expect, atol=1e-12)
    coupled = L.copy()
    coupled[:, 0, 1] = 0.5 * coupled[:, 0, 0]      # joint 2's deviation now drives joint 1
    T2 = _mean_end_pose(model, SimpleNamespace(L=coupled), q, row, est, d, np.zeros(dof), unlimited)
    assert not np.allclose(T2, T, atol=1e-9)
