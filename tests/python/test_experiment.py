"""The paper's experiment on the physics arm, cut short: `vsplan experiment` with a few runs at a
low resolution writes its report, and its numbers are seeded; bad input exits 2 naming it.
Skipped, with the reason, only where MuJoCo cannot be imported."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan import cli
from vsplan.mujoco_arm import MujocoUnavailable, import_mujoco

try:
    import_mujoco()
except MujocoUnavailable as e:
    pytest.skip(f"the physics arm is unavailable here: {e}", allow_module_level=True)

DATA = Path(__file__).resolve().parents[1] / "data" / "scenarios"


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """The small scenario with a low-resolution camera, a short PBVS loop and paper-like torques."""
    sc = vsplan.scenario.load(DATA / "small.toml").replace(
        planner__candidates=4, pbvs__steps=40, montecarlo__traces=2,
        mujoco__image_width_px=480, mujoco__image_height_px=360, mujoco__focal_px=[195.0, 195.0],
        mujoco__torque_noise_Nm=[0.65, 6.3, 1.45, 0.7, 0.35, 0.7])
    path = tmp_path_factory.mktemp("scenario") / "short.toml"
    sc.save(path)
    return path


def _texts_of_figures(monkeypatch) -> dict[str, list[str]]:
    """The texts (titles, labels, legends) of every figure vsplan.figures saves, by file name."""
    import matplotlib.text

    from vsplan import figures as F

    texts: dict[str, list[str]] = {}
    real = F._save

    def keep(fig, path):
        texts[Path(path).name] = [t.get_text() for t in fig.findobj(matplotlib.text.Text) if t.get_text()]
        return real(fig, path)

    monkeypatch.setattr(F, "_save", keep)
    return texts


def test_short_experiment_from_the_command_line(short, tmp_path, capsys, monkeypatch):
    out = tmp_path / "exp"
    texts = _texts_of_figures(monkeypatch)
    code = cli.main(["experiment", str(short), "--runs", "3", "--workers", "1", "--json", "--quiet", "--output", str(out)])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    for part in ("planned", "pbvs"):
        p = doc[part]
        assert 0.0 <= p["predicted"] <= 1.0
        m = p["measured"]
        assert m["runs"] == 3 and 0 <= m["successes"] <= 3
        lo, hi = m["confidence_interval"]
        assert 0.0 <= lo <= m["success_rate"] <= hi <= 1.0
    cal = doc["calibration"]
    std = np.asarray(cal["joints"]["joint_noise_std_rad"])
    paper = np.radians([0.01, 0.05, 0.03, 0.02, 0.01, 0.02])
    assert np.all(std > 0.3 * paper) and np.all(std < 3.0 * paper)     # the torques' per-period effect
    assert {"k_xy", "k_z", "k_rxy", "k_rz", "floor_t_m", "floor_r_rad"} <= set(cal["camera"])
    for f in ("experiment.json", "report.html", "tube.png", "pbvs_tube.png", "calibration_camera.png",
              "calibration_joints.png", "camera_frames.png", "capture.gif", "trajectory.csv", "scenario.toml"):
        assert (out / f).is_file(), f
    assert "Fig. 10" in (out / "report.html").read_text()
    # The arm's runs are measured, not simulated; the camera's rotation noise is shown against the
    # viewing angle it depends on, its position noise against the distance.
    for f in ("tube.png", "pbvs_tube.png", "final_spread.png"):
        words = " ".join(texts[f])
        assert "measured" in words and "simulated" not in words, (f, words)
    assert sum("viewing angle" in t for t in texts["calibration_camera.png"]) == 3
    assert sum("viewing distance" in t for t in texts["calibration_camera.png"]) == 3
    # The arm ran the tracker that was predicted: the scenario's limits, gate and abort (read back
    # from the execution log), and the success test of the box it predicts.
    sc = vsplan.scenario.load(short)
    tracker = vsplan.api.tracker_settings(sc)
    executed = doc["planned"]["tracker"]
    assert executed is not None
    np.testing.assert_allclose(executed["max_joint_speed_rad_s"], np.broadcast_to(tracker.max_joint_speed, (sc.dof,)))
    np.testing.assert_allclose(executed["max_joint_accel_rad_s2"], np.broadcast_to(tracker.max_joint_accel, (sc.dof,)))
    assert executed["abort_deviation_rad"] == pytest.approx(tracker.abort_deviation)
    assert executed["gate_threshold"] == pytest.approx(tracker.gate_threshold)
    assert doc["planned"]["success_test"] == ("pose (position and rotation error, 6-D)" if sc.box().has_angles
                                              else "position (3-D)")
    # The calibrated scenario it wrote reloads.
    vsplan.scenario.load(out / "scenario.toml")


def test_runs_are_seeded(short, tmp_path):
    a = vsplan.run_experiment(short, runs=1, output=tmp_path / "a", workers=1, figures=False)
    b = vsplan.run_experiment(short, runs=1, output=tmp_path / "b", workers=1, figures=False)
    assert a["planned"]["predicted"] == b["planned"]["predicted"]
    assert a["planned"]["measured"]["final_mean_m"] == b["planned"]["measured"]["final_mean_m"]
    assert a["pbvs"]["measured"]["final_mean_m"] == b["pbvs"]["measured"]["final_mean_m"]


def test_tag_not_in_view_at_the_start_is_refused(short, tmp_path, capsys):
    sc = vsplan.scenario.load(short).replace(mujoco__focal_px=[4000.0, 4000.0])
    path = tmp_path / "narrow.toml"
    sc.save(path)
    code = cli.main(["experiment", str(path), "--runs", "1", "--quiet", "--output", str(tmp_path / "x")])
    assert code == 2
    assert "start.q_deg" in capsys.readouterr().err


def test_bad_arguments(short, tmp_path):
    with pytest.raises(ValueError, match="arm"):
        vsplan.run_experiment(short, runs=1, arm="ur5-driver", output=tmp_path / "y")
    with pytest.raises(ValueError, match="runs"):
        vsplan.run_experiment(short, runs=0, output=tmp_path / "y")
