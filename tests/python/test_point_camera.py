"""The points camera (docs/method.md s.9) against independent NumPy/SciPy computations.

- projection and G: a pinhole projection written with SciPy's rotation vectors, and central
  finite differences of it;
- noise_cov: the covariance of poses estimated from noisy pixels, both by the engine's
  estimate_pose (ViSP) and by a separate batched Gauss-Newton PnP written here in NumPy, on
  set-ups chosen at random (seeded), within 10 %;
- the second-order bias of the estimated pose (docs/method.md s.9.1) against Box's formula
  with Hessians from finite differences of the NumPy projection, and against the mean error
  of estimated poses (antithetic pairs);
- tracking from a guess (track_pose);
- visibility at the image border, and every bad input named in its error.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import vsplan

K = vsplan.CameraIntrinsics(px=610.0, py=595.0, u0=322.0, v0=236.0, width=640, height=480)


def project_ref(z: np.ndarray, points: np.ndarray, k=K) -> np.ndarray:
    """Pixels (..., n, 2) of the points for pose6 z (..., 6) = [t; rotation vector] of cTo."""
    z = np.asarray(z, float)
    R = Rotation.from_rotvec(z[..., 3:].reshape(-1, 3)).as_matrix().reshape(z.shape[:-1] + (3, 3))
    p = np.einsum("...ij,nj->...ni", R, points) + z[..., None, :3]
    return np.stack([k.u0 + k.px * p[..., 0] / p[..., 2], k.v0 + k.py * p[..., 1] / p[..., 2]], axis=-1)


def pnp_gauss_newton(pixels: np.ndarray, points: np.ndarray, z0: np.ndarray, iters: int = 12) -> np.ndarray:
    """Least-squares pose6 from pixels (S, n, 2), batched over S, by Gauss-Newton in the pose6
    parameters with a finite-difference Jacobian, started at z0 (S, 6)."""
    z = np.array(z0, float)
    h = 1e-7
    for _ in range(iters):
        r = (pixels - project_ref(z, points)).reshape(len(z), -1)
        J = np.empty(r.shape + (6,))
        for j in range(6):
            dz = np.zeros(6)
            dz[j] = h
            J[..., j] = ((project_ref(z + dz, points) - project_ref(z - dz, points)) / (2 * h)).reshape(len(z), -1)
        step = np.linalg.solve(np.einsum("sij,sik->sjk", J, J), np.einsum("sij,si->sj", J, r)[..., None])[..., 0]
        z += step
    return z


def random_setups(seed: int, count: int):
    """(camera, z) pairs: a square marker or a non-planar point set, a random pose in front."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        if i % 2 == 0:
            points = vsplan.PointCamera.square_marker(rng.uniform(0.04, 0.1))
        else:
            points = rng.uniform(-0.04, 0.04, size=(int(rng.integers(5, 9)), 3))
        rv = Rotation.random(random_state=int(rng.integers(1 << 31))).as_rotvec()
        rv *= rng.uniform(0.0, 0.7) / max(np.linalg.norm(rv), 1e-12)
        t = np.r_[rng.uniform(-0.03, 0.03, 2), rng.uniform(0.2, 0.45)]
        cam = vsplan.PointCamera(np.eye(4), K, points, pixel_std=rng.uniform(0.2, 0.6))
        z = np.r_[t, rv]
        assert cam.visible_at(z)
        out.append((cam, z))
    return out


def test_projection_and_pixel_jacobian_against_numpy():
    for cam, z in random_setups(1, 6):
        np.testing.assert_allclose(cam.project(z), project_ref(z, cam.points), atol=1e-9)
        G = cam.pixel_jacobian(z)
        h = 1e-6
        fd = np.empty_like(G)
        for j in range(6):
            dz = np.zeros(6)
            dz[j] = h
            fd[:, j] = ((project_ref(z + dz, cam.points) - project_ref(z - dz, cam.points)) / (2 * h)).ravel()
        np.testing.assert_allclose(G, fd, rtol=1e-5, atol=1e-4)
        N = cam.noise_cov_at(z)
        np.testing.assert_allclose(N, cam.pixel_std**2 * np.linalg.inv(G.T @ G), rtol=1e-8, atol=0)
        assert np.abs(N - np.diag(np.diag(N))).max() > 0.01 * np.sqrt(np.outer(np.diag(N), np.diag(N))).max()


def assert_cov_close(C: np.ndarray, N: np.ndarray, tol: float, what: str):
    """Variances within tol (relative) and correlations of the whitened difference within tol."""
    ratio = np.diag(C) / np.diag(N)
    assert np.all(np.abs(ratio - 1) < tol), f"{what}: variance ratios {ratio}"
    s = 1 / np.sqrt(np.diag(N))
    assert np.abs((C - N) * np.outer(s, s)).max() < tol, f"{what}: {(C - N) * np.outer(s, s)}"


def test_noise_cov_matches_the_spread_of_estimated_poses():
    samples = 4000
    rng = np.random.default_rng(7)
    for k, (cam, z) in enumerate(random_setups(2, 4)):
        clean = cam.project(z)
        noisy = clean + cam.pixel_std * rng.standard_normal((samples,) + clean.shape)
        visp = np.array([cam.estimate_pose(px) for px in noisy])
        mine = pnp_gauss_newton(noisy, cam.points, np.tile(z, (samples, 1)))
        # The two solvers find the same least-squares pose.
        assert np.abs(visp - mine).max() < 1e-6, f"set-up {k}"
        N = cam.noise_cov_at(z)
        for name, est in (("estimate_pose", visp), ("NumPy PnP", mine)):
            C = np.cov(est.T)
            assert_cov_close(C, N, 0.10, f"set-up {k}, {name}")
            # First order: unbiased to well within the spread.
            assert np.all(np.abs(est.mean(0) - z) < 0.1 * np.sqrt(np.diag(N))), f"set-up {k}, {name}"


def test_estimate_pose_uses_a_guess_and_recovers_exact_pixels():
    for cam, z in random_setups(3, 4):
        px = cam.project(z)
        np.testing.assert_allclose(cam.estimate_pose(px), z, atol=1e-8)
        np.testing.assert_allclose(cam.estimate_pose(px, guess=z + 0.02), z, atol=1e-8)


def box_bias_ref(z: np.ndarray, points: np.ndarray, pixel_std: float, k=K) -> np.ndarray:
    """Box's (1971) second-order bias of the least-squares pose, -(s^2/2) (G'G)^-1 G' v with
    v_i = tr((G'G)^-1 Hess_i), G and the Hessians by finite differences of project_ref."""
    f = lambda zz: project_ref(zz, points, k).ravel()
    h = 1e-4
    E = np.eye(6) * h
    G = np.stack([(f(z + E[j]) - f(z - E[j])) / (2 * h) for j in range(6)], axis=1)
    Hs = np.empty((G.shape[0], 6, 6))
    for a in range(6):
        for b in range(6):
            Hs[:, a, b] = (f(z + E[a] + E[b]) - f(z + E[a] - E[b]) - f(z - E[a] + E[b]) + f(z - E[a] - E[b])) / (4 * h * h)
    Ainv = np.linalg.inv(G.T @ G)
    v = np.einsum("ab,iba->i", Ainv, Hs)
    return -0.5 * pixel_std**2 * Ainv @ G.T @ v


def test_bias_matches_box_formula_with_numpy_hessians():
    for cam, z in random_setups(4, 6):
        b = cam.bias_at(z)
        ref = box_bias_ref(z, cam.points, cam.pixel_std)
        sd = np.sqrt(np.diag(cam.noise_cov_at(z)))
        # In the estimate's own stds (metres and radians alike); the reference's differences
        # are good to ~1e-5 of the bias.
        assert np.abs((b - ref) / sd).max() < 1e-4 * np.abs(ref / sd).max(), (b, ref)


def test_bias_matches_the_mean_error_of_estimated_poses():
    # 1 px on a 3 cm marker at 0.45 m (40 px), tilted: the bias is a few per cent of the std.
    # Antithetic pairs (e, -e) cancel the first-order error, so 4000 pairs resolve it.
    cam = vsplan.PointCamera(np.eye(4), K, vsplan.PointCamera.square_marker(0.03), pixel_std=1.0)
    z = np.r_[0.03, -0.02, 0.45, Rotation.from_euler("xy", [25, -15], degrees=True).as_rotvec()]
    b = cam.bias_at(z)
    sd = np.sqrt(np.diag(cam.noise_cov_at(z)))
    rng = np.random.default_rng(11)
    e = rng.standard_normal((4000, 4, 2))
    clean = cam.project(z)
    pairs = np.array([0.5 * (cam.track_pose(clean + ei, z) + cam.track_pose(clean - ei, z)) - z for ei in e])
    mean, se = pairs.mean(0), pairs.std(0, ddof=1) / np.sqrt(len(pairs))
    assert np.all(np.abs(mean - b) < 4 * se + 0.05 * np.abs(b)), (mean, se, b)
    assert abs(b[2]) > 10 * se[2] and abs(b[2]) > 0.02 * sd[2]
    # The batched NumPy PnP from the truth lands on the same estimates.
    noisy = clean + e[:200]
    mine = pnp_gauss_newton(noisy, cam.points, np.tile(z, (200, 1)))
    tracked = np.array([cam.track_pose(px, z) for px in noisy])
    assert np.abs(mine - tracked).max() < 1e-7


def test_track_pose_refines_from_the_guess():
    for cam, z in random_setups(5, 4):
        px = cam.project(z)
        np.testing.assert_allclose(cam.track_pose(px, z + 0.01), z, atol=1e-8)
    cam, z = random_setups(5, 1)[0]
    with pytest.raises(ValueError, match="guess"):
        cam.track_pose(cam.project(z), np.r_[z[:5], np.nan])
    with pytest.raises(ValueError, match="pixels"):
        cam.track_pose(np.zeros((3, 2)), z)


def arm_scene():
    robot = vsplan.models.load("ur5")
    q = np.array([0.3, -1.2, 1.5, -1.7, -1.5, 0.4])
    hand_eye = np.eye(4)
    hand_eye[:3, 3] = [0.0, 0.04, 0.02]
    return robot, q, hand_eye


def test_measure_jacobian_and_visibility_on_an_arm():
    robot, q, hand_eye = arm_scene()
    cTo = np.eye(4)
    cTo[:3, 3] = [0.01, -0.02, 0.3]
    target = robot.fk(q) @ hand_eye @ cTo
    cam = vsplan.PointCamera(hand_eye, K, vsplan.PointCamera.square_marker(0.05), 0.5, margin_px=10.0)
    eye = vsplan.EyeInHandCamera(hand_eye)
    np.testing.assert_allclose(cam.measure(robot, q, target), eye.measure(robot, q, target), atol=1e-12)
    np.testing.assert_allclose(cam.measurement_jacobian(robot, q, target), eye.measurement_jacobian(robot, q, target),
                               atol=1e-12)
    assert cam.visible(robot, q, target)
    np.testing.assert_allclose(cam.pixels(robot, q, target), project_ref(cam.measure(robot, q, target), cam.points),
                               atol=1e-9)
    assert cam.noise_cov(robot, q, target).shape == (6, 6)
    np.testing.assert_allclose(cam.measurement_bias(robot, q, target), cam.bias_at(cam.measure(robot, q, target)),
                               rtol=1e-12, atol=0)
    np.testing.assert_array_equal(eye.measurement_bias(robot, q, target), np.zeros(6))
    # Slide the marker so that its right edge sits just inside / just outside u = width - 1 - margin.
    for eps, inside in ((-1e-7, True), (1e-7, False)):
        x = (K.width - 1 - 10.0 - K.u0) * 0.3 / K.px - 0.025 + eps
        cTo[:3, 3] = [x, 0.0, 0.3]
        T = robot.fk(q) @ hand_eye @ cTo
        assert cam.visible(robot, q, T) is inside
    with pytest.raises(ValueError, match="outside the image"):
        cam.noise_cov(robot, q, T)
    cTo[:3, 3] = [0.0, 0.0, -0.3]
    with pytest.raises(ValueError, match="front of the camera"):
        cam.noise_cov(robot, q, robot.fk(q) @ hand_eye @ cTo)


def test_square_marker():
    P = vsplan.PointCamera.square_marker(0.1)
    assert P.shape == (4, 3)
    np.testing.assert_allclose(np.abs(P[:, :2]), 0.05)
    np.testing.assert_allclose(P.mean(0), 0.0, atol=1e-15)
    np.testing.assert_allclose(P[:, 2], 0.0)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(points=np.zeros((3, 3))), "points"),
        (dict(points=[[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [0.03, 0, 0]]), "collinear"),
        (dict(points=[[0, 0, 0], [0.01, 0, 0], [np.nan, 0, 0], [0.03, 0.01, 0]]), "points"),
        (dict(points=np.zeros((4, 2))), "points"),
        (dict(pixel_std=0.0), "pixel_std"),
        (dict(pixel_std=-0.5), "pixel_std"),
        (dict(pixel_std=np.nan), "pixel_std"),
        (dict(margin_px=-1.0), "margin_px"),
        (dict(hand_eye=np.eye(3)), "hand_eye"),
    ],
)
def test_bad_camera_input_is_named(kwargs, word):
    args = dict(hand_eye=np.eye(4), intrinsics=K, points=vsplan.PointCamera.square_marker(0.05), pixel_std=0.5)
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        vsplan.PointCamera(**args)


@pytest.mark.parametrize("field", ["px", "py", "u0", "v0", "width", "height"])
@pytest.mark.parametrize("value", [0, -1.0, np.nan])
def test_bad_intrinsics_are_named(field, value):
    args = dict(px=600.0, py=600.0, u0=320.0, v0=240.0, width=640, height=480)
    args[field] = value
    with pytest.raises(ValueError, match=field):
        vsplan.CameraIntrinsics(**args)


def test_bad_pixels_are_named():
    cam = vsplan.PointCamera(np.eye(4), K, vsplan.PointCamera.square_marker(0.05), 0.5)
    with pytest.raises(ValueError, match="pixels"):
        cam.estimate_pose(np.zeros((3, 2)))
    bad = np.full((4, 2), 100.0)
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="pixels"):
        cam.estimate_pose(bad)
    with pytest.raises(ValueError, match="guess"):
        cam.estimate_pose(np.full((4, 2), 100.0), guess=np.zeros(5))
    with pytest.raises(ValueError, match="side"):
        vsplan.PointCamera.square_marker(-1.0)
