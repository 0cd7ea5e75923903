"""The report figures of a points camera (docs/method.md s.9-10): the image-plane view of the
marker along a trajectory and the predicted pose covariance N = sigma^2 (G'G)^-1 against the
spread of estimate_pose over simulated noisy pixels; their numbers agree within sampling error
where the first-order model holds; `vsplan validate` and `vsplan demo` draw them for a points
scenario and not for the paper's camera."""

from __future__ import annotations

import json

import numpy as np
import pytest

import vsplan
from vsplan import figures as F

from test_figures import _png
from test_point_scenario import points_text


@pytest.fixture(scope="module")
def pscene():
    sc = vsplan.scenario.loads(points_text(), source="points.toml")
    model = sc.model()
    acc = np.full(6, np.radians(60.0))
    q = vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal]), sc.tau, sc.max_joint_speed, acc)
    # Starts with the marker out of the image (joint 1 turned), then sees it.
    q_away = vsplan.time_parameterize(np.vstack([sc.q_goal + np.radians([12.0, 0, 0, 0, 0, 0]), sc.q_goal]), sc.tau,
                                      sc.max_joint_speed, acc)
    return sc, model, q, q_away


def test_image_track_is_the_cameras_projection(pscene):
    sc, model, _, q = pscene
    cam = model.camera
    tr = F.image_track(cam, model.robot, q, model.target)
    assert tr["pixels"].shape == (len(q), 4, 2) and tr["visible"].shape == (len(q),)
    seen = np.array([cam.visible(model.robot, qi, model.target) for qi in q])
    np.testing.assert_array_equal(tr["visible"], seen)
    assert not seen[0] and seen[-1]
    belief = vsplan.propagate(model, q, alpha=sc.alpha, beta=sc.beta)
    np.testing.assert_array_equal(np.asarray(belief.visible)[1:], tr["visible"][1:])
    for t, qi in enumerate(q):  # also where the points are outside the image
        np.testing.assert_allclose(tr["pixels"][t], cam.pixels(model.robot, qi, model.target), rtol=0, atol=1e-9)


def test_the_sampled_spread_agrees_with_N_within_sampling_error(pscene):
    sc, model, q, _ = pscene
    m = 1200
    # The second half: nearer than ~0.3 m and within ~14 deg of the optical axis. Farther and
    # more oblique (the start: 0.45 m, 28 deg), about one estimate in a few hundred takes the
    # other pose of the planar marker's ambiguity; the next test shows them.
    l = len(q) - 1
    sp = F.pose_spread(model.camera, model.robot, q, model.target, steps=[l // 2, 3 * l // 4, l], samples=m, seed=11)
    assert np.all(sp["samples"] == m) and np.all(sp["failures"] == 0)
    for k, t in enumerate(sp["steps"]):
        np.testing.assert_allclose(sp["predicted_cov"][k], model.camera.noise_cov(model.robot, q[t], model.target))
    # Each std within 4 standard errors (plus 5 % for the estimator's second-order terms).
    ratio = sp["sampled_std"] / sp["predicted_std"]
    se = 1.0 / np.sqrt(2.0 * (m - 1))
    assert np.all(np.abs(ratio - 1.0) <= 4 * se + 0.05), ratio
    # The full matrix, correlations included: the sampled covariance whitened by N is ~ I
    # (the extreme eigenvalues of a 6-D sample covariance of m draws: (1 +- sqrt(6/m))^2).
    for S, N in zip(sp["sampled_cov"], sp["predicted_cov"]):
        L = np.linalg.cholesky(N)
        W = np.linalg.solve(L, np.linalg.solve(L, S).T)
        w = np.linalg.eigvalsh(0.5 * (W + W.T))
        assert 0.75 < w.min() and w.max() < 1.33, w
    # Nearly unbiased: each mean within 4 standard errors plus 5 % of a std.
    assert np.all(np.abs(sp["sampled_mean"]) <= (4 / np.sqrt(m) + 0.05) * sp["predicted_std"])
    np.testing.assert_allclose(sp["std_se"], sp["sampled_std"] * se)
    assert np.all(sp["outliers"] == 0)
    # The robust std sees the same Gaussian core.
    assert np.all(np.abs(sp["robust_std"] / sp["predicted_std"] - 1.0) < 0.15)


def test_flipped_poses_far_and_oblique_are_rare_and_counted(pscene):
    # At the start (0.45 m, 28 deg): a few estimates far out in N's metric inflate the sampled
    # std of theta u_y; the Gaussian core (1.4826 MAD) still agrees with N.
    _, model, q, _ = pscene
    m = 1000
    sp = F.pose_spread(model.camera, model.robot, q, model.target, steps=[1], samples=m, seed=11)
    assert 0 < sp["outliers"][0] <= 0.01 * m
    assert np.all(np.abs(sp["robust_std"] / sp["predicted_std"] - 1.0) < 0.15)


def test_pose_spread_refuses_steps_without_a_measurement(pscene):
    _, model, _, q = pscene
    with pytest.raises(ValueError, match="steps.*not visible"):
        F.pose_spread(model.camera, model.robot, q, model.target, steps=[0, len(q) - 1], samples=10)
    sp = F.pose_spread(model.camera, model.robot, q, model.target, steps=4, samples=20)
    seen = F.image_track(model.camera, model.robot, q, model.target)["visible"]
    assert np.all(seen[sp["steps"]]) and np.array_equal(sp["time_steps"], np.flatnonzero(seen))


def test_the_figures_are_drawn(pscene, tmp_path):
    sc, model, _, q = pscene
    figs, numbers = F.point_camera_figures(tmp_path, model.camera, model.robot, q, model.target, tau=sc.tau,
                                           samples=60, seed=1)
    assert sorted(figs.values()) == ["image_plane.png", "measurement_spread.png"]
    _png(tmp_path / "image_plane.png")
    _png(tmp_path / "measurement_spread.png", 900, 800)
    assert numbers["steps"] == len(q) - 1 and numbers["visible_steps"] == int(np.sum(
        [model.camera.visible(model.robot, qi, model.target) for qi in q[1:]]))
    assert np.asarray(numbers["spread"]["predicted_std"]).shape == (4, 6)
    # Never visible: the image-plane view alone, with the reason.
    far = np.tile(q[0], (5, 1))
    (tmp_path / "never").mkdir()
    figs, numbers = F.point_camera_figures(tmp_path / "never", model.camera, model.robot, far, model.target)
    assert list(figs.values()) == ["image_plane.png"] and "visible at no step" in numbers["spread"]


@pytest.fixture(scope="module")
def points_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("points") / "points.toml"
    text = points_text().replace("candidates = 32", "candidates = 2").replace("runs = 2000", "runs = 60")
    path.write_text(text)
    return path


def test_validate_reports_the_point_figures(points_file, tmp_path):
    from vsplan import api

    doc = api.run_validate(points_file, output=tmp_path / "v")
    for f in ("image_plane.png", "measurement_spread.png"):
        assert f in doc["files"]
        _png(tmp_path / "v" / f)
    spread = doc["point_camera"]["spread"]
    assert np.asarray(spread["sampled_std"]).shape == np.asarray(spread["predicted_std"]).shape
    saved = json.loads((tmp_path / "v" / "validation.json").read_text())
    assert saved["point_camera"]["visible_steps"] == doc["point_camera"]["visible_steps"] > 0


def test_demo_reports_the_point_figures_and_the_paper_camera_none(points_file, tmp_path):
    from vsplan import api

    doc = api.run_demo(points_file, output=tmp_path / "d")
    assert {"image_plane.png", "measurement_spread.png"} <= set(doc["figures"])
    html = (tmp_path / "d" / "report.html").read_text()
    assert "image_plane.png" in html and "measurement_spread.png" in html
    sc = vsplan.scenario.load_default()
    assert api._point_figures(tmp_path, sc, None, None, {}) == {}
    assert "image_plane.png" not in api.OUTPUT_FILES["demo"] + api.OUTPUT_FILES["validate"]
