"""Calibration from logs: over 40 synthetic logs written by vsplan.arm.SimulatedArm (and, for
the points camera, by the real pose estimator), the 95 % intervals cover the true parameters in
34 to 40 of them, for each parameter; the CSV round trip; the scenario update; bad input."""

from __future__ import annotations

import numpy as np
import pytest

import vsplan
from vsplan import calibrate

LOGS = 40


@pytest.fixture(scope="module")
def paper():
    sc = vsplan.scenario.load_default()
    return sc, sc.model()


def _covered(ci, truth) -> bool:
    return ci[0] <= truth <= ci[1]


def test_joint_intervals_cover_the_truth(paper):
    sc, model = paper
    truth = np.asarray(model.joint_noise_std)
    hits = np.zeros(model.dof, dtype=int)
    for k in range(LOGS):
        q, qd = calibrate.record_joint_log(model, sc.q_start, periods=150, seed=1000 + k)
        cal = vsplan.calibrate_joints(q, qd, model.tau)
        assert cal.std.shape == (model.dof,) and cal.ci.shape == (model.dof, 2)
        hits += (cal.ci[:, 0] <= truth) & (truth <= cal.ci[:, 1])
    assert np.all((hits >= 34) & (hits <= LOGS)), hits


def test_paper_camera_intervals_cover_the_truth(paper):
    sc, model = paper
    qs = calibrate.calibration_configurations(model, count=10, seed=5)
    noise = model.camera.noise
    truth = {k: getattr(noise, k) for k in calibrate.PAPER_PARAMETERS}
    hits = dict.fromkeys(truth, 0)
    for k in range(LOGS):
        groups = calibrate.record_camera_log(model, qs, repeats=15, seed=2000 + k)
        cal = vsplan.calibrate_camera(groups, model="paper")
        for name in truth:
            hits[name] += _covered(cal.ci[name], truth[name])
    assert all(34 <= h <= LOGS for h in hits.values()), hits


def test_points_camera_interval_covers_the_truth():
    K = vsplan.CameraIntrinsics(600.0, 600.0, 320.0, 240.0, 640, 480)
    cam = vsplan.PointCamera(np.eye(4), K, vsplan.PointCamera.square_marker(0.06), pixel_std=0.4)
    rng = np.random.default_rng(11)
    poses = []
    for _ in range(8):
        rv = rng.normal(0, 0.25, 3)
        poses.append(np.r_[rng.uniform(-0.03, 0.03, 2), rng.uniform(0.25, 0.5), rv])
    hits = 0
    for k in range(LOGS):
        groups = []
        for z in poses:
            clean = cam.project(z)
            groups.append(np.array([cam.estimate_pose(clean + 0.4 * rng.standard_normal(clean.shape)) for _ in range(10)]))
        cal = vsplan.calibrate_camera(groups, model="points", camera=cam)
        hits += _covered(cal.ci["pixel_std"], 0.4)
    assert 34 <= hits <= LOGS, hits


def test_logs_round_trip_and_the_fragment(paper, tmp_path):
    sc, model = paper
    q, qd = calibrate.record_joint_log(model, sc.q_start, periods=30, seed=3, path=tmp_path / "joints.csv")
    q2, qd2, tau = calibrate.read_joint_log(tmp_path / "joints.csv")
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(qd2, qd)
    assert tau == pytest.approx(model.tau)
    qs = calibrate.calibration_configurations(model, count=4, seed=1)
    groups = calibrate.record_camera_log(model, qs, repeats=5, seed=1, path=tmp_path / "camera.csv")
    back = calibrate.read_camera_log(tmp_path / "camera.csv")
    assert len(back) == 4
    for a, b in zip(groups, back):
        np.testing.assert_array_equal(a, b)
    frag = vsplan.calibrate_joints(q, qd, tau).to_toml()
    assert "[motion]" in frag and "joint_noise_std_deg" in frag


def test_scenario_update_keeps_the_rest_and_asks_before_replacing():
    text = "# my scenario\n[camera]\nhand_eye_xyz_m = [0.0, 0.05, -0.15]  # measured\nk_xy = 0.005\n\n[motion]\ntau_s = 0.05\n"
    new, changed = calibrate.update_scenario_text(text, {"camera": {"k_z": 0.01}, "lqg": {"alpha": 2.0}})
    assert "# my scenario" in new and "# measured" in new and "k_z = 0.01" in new and "[lqg]" in new
    assert changed == ["camera.k_z", "lqg.alpha"]
    same, changed = calibrate.update_scenario_text(text, {"camera": {"k_xy": 0.005}})
    assert changed == [] and same.strip() == text.strip()
    with pytest.raises(ValueError, match="camera.k_xy.*--force"):
        calibrate.update_scenario_text(text, {"camera": {"k_xy": 0.007}})
    new, changed = calibrate.update_scenario_text(text, {"camera": {"k_xy": 0.007}}, force=True)
    assert "k_xy = 0.007" in new and "k_xy = 0.005" not in new and changed == ["camera.k_xy"]


def test_bad_input_is_named(tmp_path):
    with pytest.raises(ValueError, match="q_measured.*at least 2 rows"):
        vsplan.calibrate_joints(np.zeros((1, 6)), np.zeros((0, 6)), 0.05)
    q = np.random.default_rng(0).normal(size=(5, 6))
    bad = q.copy()
    bad[2, 3] = np.nan
    with pytest.raises(ValueError, match="q_measured.*finite"):
        vsplan.calibrate_joints(bad, np.zeros((4, 6)), 0.05)
    with pytest.raises(ValueError, match="qd_commanded"):
        vsplan.calibrate_joints(q, np.zeros((4, 5)), 0.05)
    with pytest.raises(ValueError, match="tau"):
        vsplan.calibrate_joints(q, np.zeros((4, 6)), 0.0)
    with pytest.raises(ValueError, match=r"measurements\[0\].*at least 2"):
        vsplan.calibrate_camera([np.zeros((1, 6))])
    with pytest.raises(ValueError, match=r"measurements\[1\].*\(J, 6\)"):
        vsplan.calibrate_camera([np.ones((3, 6)), np.ones((3, 5))])
    with pytest.raises(ValueError, match="model"):
        vsplan.calibrate_camera([np.ones((3, 6))], model="fancy")
    with pytest.raises(ValueError, match="camera"):
        vsplan.calibrate_camera([np.ones((3, 6))], model="points")
    # CSV files: one row, NaN, wrong columns.
    p = tmp_path / "j.csv"
    p.write_text("t_s,q1_rad,qd1_rad_s\n0.0,0.1,0.0\n")
    with pytest.raises(ValueError, match="at least 2 rows"):
        calibrate.read_joint_log(p)
    p.write_text("t_s,q1_rad,qd1_rad_s\n0.0,0.1,0.0\n0.05,nan,0.0\n")
    with pytest.raises(ValueError, match=r"j.csv:3: q1_rad: expected a finite number"):
        calibrate.read_joint_log(p)
    p.write_text("time,q1,qd1\n0.0,0.1,0.0\n0.05,0.1,0.0\n")
    with pytest.raises(ValueError, match="expected the columns t_s,q1_rad"):
        calibrate.read_joint_log(p)
    c = tmp_path / "c.csv"
    c.write_text("config,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad\n0,0,0,0.3,0,0,0\n")
    with pytest.raises(ValueError, match="at least 2 measurements"):
        calibrate.read_camera_log(c)
    c.write_text("config,x,y,z\n0,0,0,0.3\n0,0,0,0.3\n")
    with pytest.raises(ValueError, match="expected the columns config,x_m"):
        calibrate.read_camera_log(c)
    with pytest.raises(ValueError, match="no such log"):
        calibrate.read_camera_log(tmp_path / "missing.csv")


def test_cli_prints_a_fragment_and_updates_a_scenario_only_with_consent(paper, tmp_path, capsys):
    from vsplan import cli

    sc, model = paper
    log = tmp_path / "joints.csv"
    calibrate.record_joint_log(model, sc.q_start, periods=40, seed=9, path=log)
    assert cli.main(["calibrate", "joints", str(log)]) == 0
    out = capsys.readouterr().out
    assert "[motion]" in out and "joint_noise_std_deg" in out
    scen = tmp_path / "s.toml"
    scen.write_text(vsplan.scenario.default_path().read_text())
    before = scen.read_text()
    assert cli.main(["calibrate", "joints", str(log), "--write", str(scen)]) == 2
    assert "--force" in capsys.readouterr().err and scen.read_text() == before
    assert cli.main(["calibrate", "joints", str(log), "--write", str(scen), "--force"]) == 0
    assert "set motion.joint_noise_std_deg" in capsys.readouterr().out
    after = scen.read_text()
    assert after != before and "# a shipped model name" in after
    fitted = vsplan.scenario.load(scen).joint_noise_std
    np.testing.assert_allclose(fitted, vsplan.calibrate_joints(*calibrate.read_joint_log(log)).std, rtol=1e-12)
    cam_log = tmp_path / "camera.csv"
    calibrate.record_camera_log(model, calibrate.calibration_configurations(model, count=6, seed=2), repeats=6,
                                seed=2, path=cam_log)
    assert cli.main(["calibrate", "camera", str(cam_log), "--figure", str(tmp_path / "fit.png"), "--json"]) == 0
    import json

    doc = json.loads(capsys.readouterr().out)
    names = [calibrate.CAMERA_NAMES[k] for k in calibrate.PAPER_PARAMETERS]   # the scenario's, with units
    assert names == ["k_xy", "k_z", "k_rxy", "k_rz", "floor_t_m", "floor_r_rad"]
    assert {*names, *map(calibrate.interval_name, names)} <= set(doc["fit"]) and (tmp_path / "fit.png").stat().st_size > 0
    for name in names:
        lo, hi = doc["fit"][calibrate.interval_name(name)]
        assert lo <= doc["fit"][name] <= hi or (name.startswith("floor") and lo == 0.0), name
