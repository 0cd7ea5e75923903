"""A points camera in a scenario file, in LQG-MP and in the Monte Carlo (docs/method.md s.9-10).

The exact prediction against closed-loop Monte Carlo runs whose measurements come from
estimate_pose (projection + pixel noise + ViSP), within max(1 point, 3 SE) (docs/method.md
s.15): on the straight trajectory of the scenario, and on one whose first part has the target
out of the image (no updates there: belief.visible says so). Modest run counts here;
scripts/validate_points.py runs 2x10^4.
"""

from __future__ import annotations

import numpy as np
import pytest

import vsplan
from vsplan.scenario import ScenarioError

POINTS = """
[camera]
model = "points"
hand_eye_xyz_m = [0.0, 0.05, -0.15]
focal_px = [600.0, 600.0]
principal_point_px = [320.0, 240.0]
image_size_px = [640, 480]
marker_side_m = 0.04
marker_xyz_m = [0.0, 0.05, 0.0]
pixel_std_px = 0.5
margin_px = 5.0
"""


def points_text(**replace: str) -> str:
    base = vsplan.scenario.default_path().read_text()
    # Swap the paper's [camera] section for the points one.
    head, rest = base.split("[camera]", 1)
    tail = rest[rest.index("\n[", 1):]
    text = head + POINTS.strip() + "\n" + tail
    for old, new in replace.items():
        text = text.replace(old, new)
    return text


@pytest.fixture(scope="module")
def points_scene():
    sc = vsplan.scenario.loads(points_text(), source="points.toml")
    model = sc.model()
    q = vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal]), sc.tau, sc.max_joint_speed,
                                 np.full(6, np.radians(60.0)))
    return sc, model, q


def test_a_scenario_builds_a_point_camera(points_scene):
    sc, model, _ = points_scene
    cam = model.camera
    assert isinstance(cam, vsplan.PointCamera) and cam.kind == "PointCamera"
    assert cam.intrinsics.width == 640 and cam.pixel_std == 0.5 and cam.margin_px == 5.0
    np.testing.assert_allclose(cam.points.mean(0), [0.0, 0.05, 0.0], atol=1e-15)
    # At the capture pose the marker is centred in the image.
    uv = cam.pixels(model.robot, sc.q_goal, model.target)
    np.testing.assert_allclose(uv.mean(0), [320.0, 240.0], atol=1e-6)


@pytest.mark.parametrize(
    "replace, word",
    [
        ({"marker_side_m = 0.04\n": ""}, "camera.points_m"),
        ({"marker_side_m = 0.04\n": "marker_side_m = 0.04\npoints_m = [[0,0,0],[0.01,0,0],[0.02,0,0],[0.03,0,0]]\n"},
         "exactly one"),
        ({"marker_side_m = 0.04\n": "points_m = [[0,0,0],[0.01,0,0],[0.02,0,0],[0.03,0,0]]\n"}, "collinear"),
        ({"pixel_std_px = 0.5": "pixel_std_px = 0.0"}, "camera.pixel_std_px"),
        ({"focal_px = [600.0, 600.0]": "focal_px = [600.0, -1.0]"}, "camera.focal_px"),
        ({"focal_px = [600.0, 600.0]\n": ""}, "camera.focal_px"),
        ({"image_size_px = [640, 480]": "image_size_px = [640.5, 480]"}, "camera.image_size_px"),
        ({"marker_xyz_m = [0.0, 0.05, 0.0]": "marker_xyz_m = [0.0, 0.3, 0.0]"}, "outside the image"),
        ({"marker_xyz_m = [0.0, 0.05, 0.0]": "marker_xyz_m = [0.0, 0.05, -0.3]"}, "behind the camera"),
        ({"margin_px = 5.0": "margin_px = 5.0\nk_xy = 0.01"}, "camera.k_xy"),
    ],
)
def test_bad_points_scenarios_are_named(replace, word):
    with pytest.raises(ScenarioError, match=word):
        vsplan.scenario.loads(points_text(**replace), source="points.toml")


def test_paper_scenario_refuses_points_keys():
    text = vsplan.scenario.default_path().read_text().replace("floor_r_rad = 1e-4", "floor_r_rad = 1e-4\npixel_std_px = 0.5")
    with pytest.raises(ScenarioError, match="camera.pixel_std_px.*points"):
        vsplan.scenario.loads(text, source="paper.toml")


def _agree(p: float, sim) -> None:
    n = sim.runs
    r = sim.success_rate
    tol = max(0.01, 3 * np.sqrt(max(r * (1 - r), 1e-12) / n))
    assert abs(p - r) <= tol, f"predicted {p:.4f}, simulated {r:.4f} of {n} (tolerance {tol:.4f})"


def test_prediction_agrees_with_the_monte_carlo_of_estimate_pose(points_scene):
    sc, model, q = points_scene
    box = vsplan.ToleranceBox(sc.box_center, np.full(3, 0.0015))
    w = dict(alpha=sc.alpha, beta=sc.beta)
    belief = vsplan.propagate(model, q, **w)
    assert np.all(belief.visible[1:])
    p = vsplan.success_probability(belief.ee_mean[-1], belief.ee_cov[-1], box, method="exact")
    sim = vsplan.simulate(model, q, box, runs=600, seed=4, threads=2, **w)
    assert 0.05 < p < 0.95
    _agree(p, sim)


def test_target_out_of_view_first_then_seen(points_scene):
    sc, model, _ = points_scene
    # Start turned away on joint 1 so that the marker is outside the image for the first part.
    q_start = sc.q_goal + np.radians([12.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    q = vsplan.time_parameterize(np.vstack([q_start, sc.q_goal]), sc.tau, sc.max_joint_speed,
                                 np.full(6, np.radians(60.0)))
    cam = model.camera
    seen = np.array([cam.visible(model.robot, qi, model.target) for qi in q])
    assert not seen[0] and seen[-1] and (~seen).sum() >= 5, seen
    box = vsplan.ToleranceBox(sc.box_center, np.full(3, 0.0015))
    w = dict(alpha=sc.alpha, beta=sc.beta)
    belief = vsplan.propagate(model, q, **w)
    np.testing.assert_array_equal(np.asarray(belief.visible)[1:], seen[1:])
    p = vsplan.success_probability(belief.ee_mean[-1], belief.ee_cov[-1], box, method="exact")
    sim = vsplan.simulate(model, q, box, runs=600, seed=5, threads=2, **w)
    # No measurement while out of view: the tracker predicts, the runs go on (docs/method.md s.10).
    assert sim.diverged == 0 and np.all(np.asarray(sim.steps_run) == q.shape[0] - 1)
    _agree(p, sim)
