"""Shipped robot models: names, loading, and their kinematics against the published tables."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan import models


def dh_product(a, alpha, d, q):
    """Standard DH as a plain product of Rz(q) Tz(d) Tx(a) Rx(alpha) rows."""
    T = np.eye(4)
    for ai, al, di, qi in zip(a, alpha, d, q):
        c, s, ca, sa = np.cos(qi), np.sin(qi), np.cos(al), np.sin(al)
        T = T @ np.array([[c, -s * ca, s * sa, ai * c], [s, c * ca, -c * sa, ai * s], [0, sa, ca, di], [0, 0, 0, 1]])
    return T


pi = np.pi
# Published standard DH tables (m, rad): Universal Robots' own, and Corke's PUMA 560.
TABLES = {
    "ur5": ([0, -0.425, -0.39225, 0, 0, 0], [pi / 2, 0, 0, pi / 2, -pi / 2, 0], [0.089159, 0, 0, 0.10915, 0.09465, 0.0823]),
    "ur10": ([0, -0.612, -0.5723, 0, 0, 0], [pi / 2, 0, 0, pi / 2, -pi / 2, 0], [0.1273, 0, 0, 0.163941, 0.1157, 0.0922]),
    "puma560": ([0, 0.4318, 0.0203, 0, 0, 0], [pi / 2, 0, -pi / 2, pi / 2, -pi / 2, 0], [0, 0, 0.15005, 0.4318, 0, 0]),
}


def test_names():
    names = models.names()
    assert names == sorted(names)
    for required in ("ur5", "ur10", "puma560", "ur5_urdf"):
        assert required in names


@pytest.mark.parametrize("name", models.names())
def test_every_model_loads(name):
    robot = models.load(name)
    assert isinstance(robot, vsplan.Robot)
    assert robot.dof == 6
    L = robot.joint_limits
    assert L.shape == (6, 2) and np.all(L[:, 0] < L[:, 1])
    q = np.mean(L, axis=1)
    T = robot.fk(q)
    assert T.shape == (4, 4) and np.all(np.isfinite(T))
    assert robot.jacobian(q).shape == (6, 6)


@pytest.mark.parametrize("name", sorted(TABLES))
def test_dh_models_match_published_tables(name):
    a, alpha, d = TABLES[name]
    robot = models.load(name)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(robot.joint_limits[:, 0], robot.joint_limits[:, 1])
        np.testing.assert_allclose(robot.fk(q), dh_product(a, alpha, d, q), rtol=0, atol=1e-9)


def test_puma560_limits():
    deg = np.pi / 180
    np.testing.assert_allclose(
        models.load("puma560").joint_limits,
        np.array([[-160, 160], [-45, 225], [-225, 45], [-110, 170], [-100, 100], [-266, 266]]) * deg,
    )


def test_urdf_model_is_the_ur5_seen_from_its_mounting_frame():
    urdf, dh = models.load("ur5_urdf"), models.load("ur5")
    Rz = np.diag([-1.0, -1.0, 1.0, 1.0])  # base_link -> DH base: a half turn about z
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        np.testing.assert_allclose(urdf.fk(q), Rz @ dh.fk(q), rtol=0, atol=1e-9)
    assert urdf.joint_names[0] == "shoulder_pan_joint"
    np.testing.assert_allclose(urdf.joint_limits[2], [-np.pi, np.pi])


def test_urdf_model_files():
    path = Path(models.urdf_path("ur5_urdf"))
    assert path.is_file() and path.suffix == ".urdf"
    with path.with_suffix(".toml").open("rb") as f:
        spec = tomllib.load(f)
    assert set(spec) == {"urdf", "base_link", "tip_link"}
    robot = vsplan.Robot.from_urdf(str(path), spec["base_link"], spec["tip_link"])
    q = np.linspace(-1, 1, 6)
    np.testing.assert_array_equal(robot.fk(q), models.load("ur5_urdf").fk(q))
    with pytest.raises(ValueError, match=r"name: no shipped URDF model 'ur5'; URDF models: ur5_urdf"):
        models.urdf_path("ur5")


def test_unknown_name_lists_the_models():
    with pytest.raises(ValueError, match=r"name: no shipped robot model 'ur7'; known: ") as e:
        models.load("ur7")
    for name in models.names():
        assert name in str(e.value)
    with pytest.raises(ValueError, match=r"name: expected a model name \(str\), got int"):
        models.load(5)
