"""The eye-in-hand camera against an independent NumPy/SciPy computation of docs/method.md s.1-2.

measure: cTo = (bTe eTc)^-1 bTo with numpy.linalg.inv and SciPy's rotation vector;
measurement_jacobian: central finite differences of that independent measure;
noise_cov: the formula of API.md written out in NumPy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import vsplan

DATA = Path(__file__).resolve().parents[1] / "data"


def transform(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def robots() -> dict[str, vsplan.Robot]:
    a = [0.0, 0.3, 0.25, 0.0, 0.0, 0.0, 0.0]
    alpha = [np.pi / 2, 0.0, np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, 0.0]
    d = [0.33, 0.0, 0.0, 0.4, 0.0, 0.1, 0.08]
    return {
        "puma560": vsplan.models.load("puma560"),
        "ur5": vsplan.models.load("ur5"),
        "dh7": vsplan.Robot.from_dh(a, alpha, d, offset=[0.1, -0.2, 0.0, 0.3, 0.0, 0.0, 0.5]),
        "dh6_modified_tool": vsplan.Robot.from_dh(
            [0.0, 0.0, 0.43, 0.02, 0.0, 0.0],
            [0.0, -np.pi / 2, 0.0, -np.pi / 2, np.pi / 2, -np.pi / 2],
            [0.0, 0.0, 0.15, 0.43, 0.0, 0.0],
            modified=True,
            tool=transform(Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix(), [0.01, 0.02, 0.12]),
        ),
        "arm7_urdf": vsplan.Robot.from_urdf(str(DATA / "arm7_redundant.urdf"), "arm7_link0", "arm7_hand_tcp"),
        "arm6_urdf": vsplan.Robot.from_urdf(str(DATA / "arm6_industrial.urdf"), "base_link", "tool0"),
    }


def measure_ref(robot, hand_eye, q, target) -> np.ndarray:
    cTo = np.linalg.inv(robot.fk(q) @ hand_eye) @ target
    return np.r_[cTo[:3, 3], Rotation.from_matrix(cTo[:3, :3]).as_rotvec()]


def jacobian_fd(robot, hand_eye, q, target, h=1e-6) -> np.ndarray:
    H = np.zeros((6, len(q)))
    for j in range(len(q)):
        dq = np.zeros(len(q))
        dq[j] = h
        H[:, j] = (measure_ref(robot, hand_eye, q + dq, target) - measure_ref(robot, hand_eye, q - dq, target)) / (2 * h)
    return H


def scene(robot, rng, angle, offset=(0.05, -0.03, 0.45)):
    """A random configuration, a random hand-eye transform and a target in front of the
    camera whose c_R_o turns by `angle` (rad) about a random axis."""
    q = rng.uniform(-1.2, 1.2, robot.dof)
    hand_eye = transform(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-0.1, 0.1, 3))
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    cTo = transform(Rotation.from_rotvec(angle * axis).as_matrix(), offset)
    return q, hand_eye, robot.fk(q) @ hand_eye @ cTo


ANGLES = [0.0, 1e-7, 1e-3, 0.4, 1.5, 2.7, 3.1, 3.14]


@pytest.mark.parametrize("name", list(robots()))
def test_measure_and_jacobian_match_independent_numpy(name):
    robot = robots()[name]
    rng = np.random.default_rng(sum(map(ord, name)))
    for angle in ANGLES:
        q, hand_eye, target = scene(robot, rng, angle)
        cam = vsplan.EyeInHandCamera(hand_eye, vsplan.CameraNoise())
        z = cam.measure(robot, q, target)
        np.testing.assert_allclose(z, measure_ref(robot, hand_eye, q, target), atol=1e-12)
        H = cam.measurement_jacobian(robot, q, target)
        assert H.shape == (6, robot.dof)
        Hfd = jacobian_fd(robot, hand_eye, q, target)
        err = np.abs(H - Hfd).max()
        assert err < 1e-7, f"{name}, theta = {angle}: |H - H_fd| = {err:g}"


def test_jacobian_is_not_the_small_angle_shortcut():
    # d theta-u ~ -w holds only near theta = 0; at 2.5 rad the exact matrix differs from -I
    # and the finite differences side with it.
    robot = vsplan.models.load("ur5")
    q, hand_eye, target = scene(robot, np.random.default_rng(3), 2.5)
    cam = vsplan.EyeInHandCamera(hand_eye)
    H = cam.measurement_jacobian(robot, q, target)
    bTc = robot.fk(q) @ hand_eye
    w_c = bTc[:3, :3].T @ robot.jacobian(q)[3:]
    assert np.abs(H[3:] - (-w_c)).max() > 0.1
    np.testing.assert_allclose(H, jacobian_fd(robot, hand_eye, q, target), atol=1e-7)


def test_camera_to_target():
    robot = vsplan.models.load("puma560")
    q, hand_eye, target = scene(robot, np.random.default_rng(4), 1.0)
    cam = vsplan.EyeInHandCamera(hand_eye)
    bTe = robot.fk(q)
    np.testing.assert_allclose(cam.camera_to_target(bTe, target), np.linalg.inv(bTe @ hand_eye) @ target, atol=1e-12)


def noise_stds_ref(t, k_xy, k_z, k_rxy, k_rz, floor_t, floor_r) -> np.ndarray:
    d = np.linalg.norm(t)
    phi = np.arccos(t[2] / d)
    return np.array(
        [k_xy * d + floor_t, k_xy * d + floor_t, k_z * d + floor_t,
         k_rxy * phi**2 + floor_r, k_rxy * phi**2 + floor_r, k_rz * phi**2 + floor_r]
    )


@pytest.mark.parametrize(
    "coeffs",
    [
        dict(k_xy=0.005, k_z=0.008, k_rxy=0.035, k_rz=0.042, floor_t=1e-4, floor_r=1e-4),
        dict(k_xy=0.02, k_z=0.0, k_rxy=0.5, k_rz=0.0, floor_t=2e-3, floor_r=3e-3),
    ],
)
def test_noise_cov_matches_formula(coeffs):
    robot = vsplan.models.load("ur5")
    rng = np.random.default_rng(5)
    noise = vsplan.CameraNoise(**coeffs)
    for offset in [(0.0, 0.0, 0.3), (0.1, -0.05, 0.4), (0.3, 0.2, 0.1)]:
        q, hand_eye, target = scene(robot, rng, 0.7, offset)
        cam = vsplan.EyeInHandCamera(hand_eye, noise)
        N = cam.noise_cov(robot, q, target)
        t = measure_ref(robot, hand_eye, q, target)[:3]
        np.testing.assert_allclose(N, np.diag(noise_stds_ref(t, **coeffs) ** 2), rtol=1e-12, atol=0)


def test_default_noise_is_the_papers():
    n = vsplan.CameraNoise()
    assert (n.k_xy, n.k_z, n.k_rxy, n.k_rz, n.floor_t, n.floor_r) == (0.005, 0.008, 0.035, 0.042, 1e-4, 1e-4)
    np.testing.assert_allclose(n.stds(2.0, 0.1), [0.0101, 0.0101, 0.0161, 0.00045, 0.00045, 0.00052], rtol=1e-12)


def test_constant_noise():
    robot = vsplan.models.load("puma560")
    stds = np.array([1e-3, 2e-3, 3e-3, 1e-2, 2e-2, 3e-2])
    q, hand_eye, target = scene(robot, np.random.default_rng(6), 0.3)
    cam = vsplan.EyeInHandCamera(hand_eye, vsplan.CameraNoise.constant(stds))
    assert cam.noise.is_constant
    np.testing.assert_allclose(cam.noise_cov(robot, q, target), np.diag(stds**2), rtol=1e-15)


@pytest.mark.parametrize("name", ["k_xy", "k_z", "k_rxy", "k_rz", "floor_t", "floor_r"])
def test_negative_noise_coefficient_is_named(name):
    with pytest.raises(ValueError, match=name):
        vsplan.CameraNoise(**{name: -1e-3})


def test_noise_that_can_reach_zero_is_rejected():
    with pytest.raises(ValueError, match="floor_r"):
        vsplan.CameraNoise(floor_r=0.0)
    with pytest.raises(ValueError, match="floor_t"):
        vsplan.CameraNoise(k_z=0.0, floor_t=0.0)
    vsplan.CameraNoise(floor_t=0.0)  # k_xy, k_z > 0 keep the translation stds positive
    with pytest.raises(ValueError, match="stds"):
        vsplan.CameraNoise.constant([1e-3, 1e-3, 1e-3, 0.0, 1e-3, 1e-3])
    with pytest.raises(ValueError, match="stds"):
        vsplan.CameraNoise.constant([1e-3, 1e-3, 1e-3])
    with pytest.raises(ValueError, match="k_xy"):
        vsplan.CameraNoise(k_xy=float("nan"))


def test_target_behind_camera_is_an_error():
    robot = vsplan.models.load("ur5")
    q, hand_eye, _ = scene(robot, np.random.default_rng(7), 0.2)
    behind = robot.fk(q) @ hand_eye @ transform(np.eye(3), [0.0, 0.1, -0.3])
    cam = vsplan.EyeInHandCamera(hand_eye)
    for call in (cam.measure, cam.measurement_jacobian, cam.noise_cov):
        with pytest.raises(ValueError, match="target.*front of the camera"):
            call(robot, q, behind)


def test_bad_camera_inputs():
    robot = vsplan.models.load("ur5")
    with pytest.raises(ValueError, match="hand_eye"):
        vsplan.EyeInHandCamera(np.eye(3))
    skewed = np.eye(4)
    skewed[0, 1] = 0.3
    with pytest.raises(ValueError, match="hand_eye"):
        vsplan.EyeInHandCamera(skewed)
    cam = vsplan.EyeInHandCamera(np.eye(4))
    with pytest.raises(ValueError, match="q"):
        cam.measure(robot, np.zeros(5), np.eye(4))
    with pytest.raises(ValueError, match="q"):
        cam.measure(robot, [0, 0, np.nan, 0, 0, 0], np.eye(4))
    with pytest.raises(ValueError, match="target"):
        cam.measure(robot, np.zeros(6), np.ones((4, 4)))


def test_model_validates_and_exposes():
    robot = vsplan.models.load("puma560")
    cam = vsplan.EyeInHandCamera(np.eye(4))
    target = robot.fk(np.zeros(6))
    sigma = np.deg2rad([0.01, 0.05, 0.03, 0.02, 0.01, 0.02])
    m = vsplan.Model(robot, cam, target, sigma, 0.05)
    assert m.dof == 6 and m.tau == 0.05
    np.testing.assert_array_equal(m.joint_noise_std, sigma)
    np.testing.assert_array_equal(m.target, target)
    np.testing.assert_allclose(m.motion_cov, np.diag(sigma**2))
    with pytest.raises(AttributeError):
        m.tau = 1.0
    with pytest.raises(ValueError, match="tau"):
        vsplan.Model(robot, cam, target, sigma, 0.0)
    with pytest.raises(ValueError, match="tau"):
        vsplan.Model(robot, cam, target, sigma, float("inf"))
    with pytest.raises(ValueError, match="joint_noise_std"):
        vsplan.Model(robot, cam, target, sigma[:5], 0.05)
    with pytest.raises(ValueError, match="joint_noise_std"):
        vsplan.Model(robot, cam, target, -sigma, 0.05)
    with pytest.raises(ValueError, match="joint_noise_std"):
        vsplan.Model(robot, cam, target, np.r_[sigma[:5], np.nan], 0.05)
    with pytest.raises(ValueError, match="target"):
        vsplan.Model(robot, cam, 2 * target, sigma, 0.05)
