"""Arms with servo dynamics (docs/method.md s.20): the actuator in the model and the scenario,
its identification from joint logs (intervals that cover the truth over 40 logs of
vsplan.arm.SimulatedArm, the model the log supports, several motions per log), the hold at the
goal, and the prediction against the closed loop on a position-servo arm."""

from __future__ import annotations

import json

import numpy as np
import pytest

import vsplan
from vsplan import calibrate

LOGS = 40


@pytest.fixture(scope="module")
def paper():
    return vsplan.scenario.load_default()


def _servo(sc, kind="position_servo", T=0.06):
    return sc.replace(motion__actuator=kind, motion__servo_time_constant_s=[T] * sc.dof)


def test_the_model_and_the_scenario_take_the_actuator(paper):
    m = paper.model()
    assert m.actuator.kind == "integrator" and m.joint_state_size == m.dof == 6 and m.state_size == 6
    a = vsplan.Actuator("position_servo", 0.06)
    ms = vsplan.Model(m.robot, m.camera, m.target, m.joint_noise_std, m.tau, actuator=a)
    assert ms.joint_state_size == 12 and ms.state_size == 12
    np.testing.assert_allclose(ms.actuator.time_constant_s, [0.06] * 6)
    assert vsplan.Model(m.robot, m.camera, m.target, m.joint_noise_std, m.tau, actuator="integrator").state_size == 6
    sc = _servo(paper, "velocity_lag", 0.02)
    assert sc.actuator_kind == "velocity_lag" and sc.model().state_size == 12
    assert sc.summary()["actuator"] == "velocity_lag" and sc.summary()["servo_time_constant_s"] == [0.02] * 6
    # With an uncertain target the target error follows the arm's states.
    assert _servo(vsplan.scenario.load("uncertain_target")).model().state_size == 18


def test_bad_actuators_are_named(paper):
    m = paper.model()
    with pytest.raises(ValueError, match="kind.*position_servo"):
        vsplan.Actuator("servo", 0.05)
    with pytest.raises(ValueError, match="time_constant_s.*> 0"):
        vsplan.Actuator("position_servo", -0.05)
    with pytest.raises(ValueError, match="actuator: expected a vsplan.Actuator.*int"):
        vsplan.Model(m.robot, m.camera, m.target, m.joint_noise_std, m.tau, actuator=42)
    with pytest.raises(ValueError, match="needs its time constants"):
        vsplan.Model(m.robot, m.camera, m.target, m.joint_noise_std, m.tau, actuator="position_servo")
    with pytest.raises(ValueError, match="1 or 6 time constants"):
        vsplan.Model(m.robot, m.camera, m.target, m.joint_noise_std, m.tau,
                     actuator=vsplan.Actuator("position_servo", [0.05, 0.06]))
    with pytest.raises(ValueError, match="motion.servo_time_constant_s.*needed"):
        paper.replace(motion__actuator="position_servo")
    with pytest.raises(ValueError, match="motion.servo_time_constant_s.*goes with"):
        paper.replace(motion__servo_time_constant_s=[0.05] * 6)
    with pytest.raises(ValueError, match="motion.actuator"):
        paper.replace(motion__actuator="hydraulic")


def test_the_belief_holds_the_lag_and_the_tracker_follows_it(paper):
    sc = _servo(paper)
    model = sc.model()
    q = np.asarray(vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal]), sc.tau, sc.max_joint_speed * 0.7,
                                            sc.max_joint_accel * 0.7))
    q = np.vstack([q, np.repeat(q[-1:], 8, axis=0)])
    b = vsplan.propagate(model, q)
    assert b.joint_state_size == 12 and b.state_size == 12
    np.testing.assert_array_equal(b.q_command, q)
    xa = np.asarray(b.actuator_nominal)
    np.testing.assert_allclose(xa[:, 6:], q)   # the servo's targets are the commanded rows
    np.testing.assert_allclose(np.asarray(b.x_nominal), xa[:, :6])
    assert np.abs(xa[len(q) // 2, :6] - q[len(q) // 2]).max() > 1e-4   # behind the command mid-way
    # The nominal is the actuator's own: one period of the coefficients.
    c = model.actuator.step(6, sc.tau)
    t = len(q) // 2
    u = (q[t] - q[t - 1]) / sc.tau
    np.testing.assert_allclose(xa[t, :6], c["a11"] * xa[t - 1, :6] + c["a12"] * xa[t - 1, 6:] + c["b1"] * u,
                               rtol=0, atol=1e-12)
    # The plant starts at rest: the servo's target where the joints are.
    plant = vsplan.GaussianPlant(model, motion_noise=False, measurement_noise=False)
    plant.start(q[0])
    np.testing.assert_array_equal(plant.actuator_state, q[0])


def _log(model, q_start, seed, motions=2, periods=150):
    q, qd, seg = calibrate.record_joint_log(model, q_start, periods=periods, seed=seed, motions=motions, speed=0.1)
    return q, qd, seg


@pytest.mark.parametrize("kind,T", [("position_servo", 0.06), ("velocity_lag", 0.03)])
def test_identification_covers_the_truth(paper, kind, T):
    sc = _servo(paper, kind, T)
    model = sc.model()
    truth = np.asarray(model.joint_noise_std)
    hits_std = np.zeros(6, int)
    hits_T = np.zeros(6, int)
    chosen = 0
    for k in range(LOGS):
        q, qd, seg = _log(model, sc.q_start, 3000 + k)
        cal = vsplan.calibrate_joints(q, qd, model.tau, segments=seg)
        chosen += cal.actuator == kind
        fit = cal.models[kind]
        hits_std += (fit["ci"][:, 0] <= truth) & (truth <= fit["ci"][:, 1])
        hits_T += (fit["time_constant_ci"][:, 0] <= T) & (T <= fit["time_constant_ci"][:, 1])
    assert np.all((hits_std >= 34) & (hits_std <= LOGS)), hits_std
    assert np.all((hits_T >= 34) & (hits_T <= LOGS)), hits_T
    assert chosen >= LOGS - 1, chosen


def test_an_integrator_log_is_recognised(paper):
    model = paper.model()
    truth = np.asarray(model.joint_noise_std)
    chosen, hits = 0, np.zeros(6, int)
    for k in range(LOGS):
        q, qd, seg = _log(model, paper.q_start, 4000 + k)
        cal = vsplan.calibrate_joints(q, qd, model.tau, segments=seg)
        chosen += cal.actuator == "integrator"
        hits += (cal.models["integrator"]["ci"][:, 0] <= truth) & (truth <= cal.models["integrator"]["ci"][:, 1])
    assert chosen >= LOGS - 1, chosen
    assert np.all((hits >= 34) & (hits <= LOGS)), hits


def test_a_lagged_log_fitted_as_an_integrator_is_flagged(paper):
    sc = _servo(paper)
    q, qd, seg = _log(sc.model(), sc.q_start, 5, motions=3)
    cal = vsplan.calibrate_joints(q, qd, sc.tau, segments=seg, actuators=["integrator"])
    assert cal.actuator == "integrator" and cal.warnings and "correlated" in cal.warnings[0]
    assert np.sum(cal.whiteness_p < 0.01) >= 4, cal.whiteness_p   # the joints where the lag shows
    full = vsplan.calibrate_joints(q, qd, sc.tau, segments=seg)
    assert full.actuator == "position_servo" and not full.warnings
    assert full.models["position_servo"]["criterion"] < full.models["integrator"]["criterion"]


def test_several_motions_in_one_log(paper, tmp_path):
    sc = _servo(paper)
    model = sc.model()
    log = tmp_path / "joints.csv"
    q, qd, seg = calibrate.record_joint_log(model, sc.q_start, periods=60, seed=2, motions=3, path=log)
    assert log.read_text().splitlines()[0].endswith(",segment")
    q2, qd2, tau, seg2 = calibrate.read_joint_log(log, with_segments=True)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(seg2, seg)
    assert tau == pytest.approx(sc.tau)
    with pytest.raises(ValueError, match="3 motions.*with_segments"):
        calibrate.read_joint_log(log)
    # Without the column, a t_s that restarts begins a new motion.
    lines = log.read_text().splitlines()
    head = lines[0].rsplit(",", 1)[0]
    (tmp_path / "restart.csv").write_text("\n".join([head] + [ln.rsplit(",", 1)[0] for ln in lines[1:]]) + "\n")
    _, _, _, seg3 = calibrate.read_joint_log(tmp_path / "restart.csv", with_segments=True)
    assert len(set(seg3.tolist())) == 3
    a = vsplan.calibrate_joints(q, qd[:-1] if len(qd) == len(q) else qd, sc.tau, segments=seg)
    b = vsplan.calibrate_joints(q2, qd2, tau, segments=seg3)
    np.testing.assert_allclose(a.std, b.std, rtol=1e-9)
    assert a.segments == 3
    # Motions joined without a label: the seam's jump is refused, naming the rows.
    with pytest.raises(ValueError, match="jumps by .* between rows .*segment"):
        vsplan.calibrate_joints(q, qd, sc.tau)


def test_cli_writes_the_actuator(paper, tmp_path, capsys):
    from vsplan import cli

    sc = _servo(paper, T=0.08)
    log = tmp_path / "joints.csv"
    calibrate.record_joint_log(sc.model(), sc.q_start, periods=150, seed=8, motions=2, speed=0.1, path=log)
    scen = tmp_path / "s.toml"
    scen.write_text(vsplan.scenario.default_path().read_text())
    assert cli.main(["calibrate", "joints", str(log), "--write", str(scen), "--force", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["fit"]["actuator"] == "position_servo" and doc["fit"]["segments"] == 2
    assert "motion.actuator" in doc["written"]["changed"] and "motion.servo_time_constant_s" in doc["written"]["changed"]
    back = vsplan.scenario.load(scen)
    assert back.actuator_kind == "position_servo"
    assert np.all(np.abs(np.asarray(back.actuator.time_constant_s) - 0.08) < 0.02)


def test_the_plan_holds_the_goal_and_its_prediction_holds(paper, tmp_path):
    sc = _servo(paper)
    out = tmp_path / "plan"
    doc = vsplan.api.run_plan(sc, output=out, check=2000)
    info = doc["plan"]
    assert info["actuator"] == "position_servo"
    assert info["hold_steps"] == int(np.ceil(5 * 0.06 / sc.tau - 1e-9))
    assert "# vsplan hold: the last" in (out / "trajectory.csv").read_text()
    assert doc["check"]["agrees"], doc["check"]["summary"]
    # The integrator's plan holds nothing.
    assert vsplan.plan(paper.model(), paper.q_start, paper.box(), candidates=1, q_goal=paper.q_goal,
                       check_runs=0).hold_steps == 0


def test_replanning_refuses_a_lagged_arm(paper):
    """Re-plans start at rest (docs/method.md s.18); a lagging arm mid-motion is not: refused by name."""
    sc = _servo(paper)
    with pytest.raises(ValueError, match="re-planning supports the integrator actuator only.*position_servo"):
        vsplan.replanning.ReplanningController(sc.model(), sc.q_start, sc.box())
