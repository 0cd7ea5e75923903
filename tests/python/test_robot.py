"""Robot kinematics against plain NumPy kinematics written apart from the engine.

DH chains are products of elementary 4x4 matrices; URDF chains are evaluated by the
xml.etree/NumPy reference in urdf_reference.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import vsplan
from urdf_reference import UrdfChain, rot_x, rot_z, trans
from vsplan import Robot

DATA = Path(__file__).resolve().parents[1] / "data"


def dh_fk(a, alpha, d, offset, q, joint_types=None, modified=False, tool=None) -> np.ndarray:
    """Standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha); modified (Craig): Rx(alpha) Tx(a) Rz(theta) Tz(d).

    A prismatic joint adds q to d instead of theta.
    """
    n = len(a)
    types = joint_types or "R" * n
    T = np.eye(4)
    for i in range(n):
        theta, dd = offset[i], d[i]
        if types[i] == "R":
            theta = theta + q[i]
        else:
            dd = dd + q[i]
        if modified:
            T = T @ rot_x(alpha[i]) @ trans(a[i], 0, 0) @ rot_z(theta) @ trans(0, 0, dd)
        else:
            T = T @ rot_z(theta) @ trans(0, 0, dd) @ trans(a[i], 0, 0) @ rot_x(alpha[i])
    if tool is not None:
        T = T @ tool
    return T


def fd_jacobian(fk, q, h: float = 1e-6) -> np.ndarray:
    """Central finite differences of a pose function: rows [dp/dq; w] with [w]x = dR/dq R^T."""
    q = np.asarray(q, dtype=float)
    R = fk(q)[:3, :3]
    J = np.zeros((6, q.size))
    for i in range(q.size):
        e = np.zeros(q.size)
        e[i] = h
        Tp, Tm = fk(q + e), fk(q - e)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ R.T
        J[3:, i] = [W[2, 1], W[0, 2], W[1, 0]]
    return J


def random_transform(rng: np.random.Generator) -> np.ndarray:
    """A random rigid transform (rotation from a normalised Gaussian quaternion), translation in m."""
    w, x, y, z = rng.normal(size=4)
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    T[:3, 3] = rng.uniform(-0.2, 0.2, 3)
    return T


# ---------------------------------------------------------------- DH chains

UR5 = dict(
    a=[0, -0.425, -0.39225, 0, 0, 0],
    alpha=[np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0],
    d=[0.089159, 0, 0, 0.10915, 0.09465, 0.0823],
)


def random_dh(rng, n):
    return dict(
        a=rng.uniform(-0.5, 0.5, n),
        alpha=rng.uniform(-np.pi, np.pi, n),
        d=rng.uniform(-0.3, 0.3, n),
        offset=rng.uniform(-np.pi, np.pi, n),
    )


def random_q(rng, robot):
    L = robot.joint_limits
    return rng.uniform(L[:, 0], L[:, 1])


@pytest.mark.parametrize("modified", [False, True])
@pytest.mark.parametrize("joint_types", ["RRRRRR", "RRPRRR", "PRRRRRP"])
@pytest.mark.parametrize("with_tool", [False, True])
def test_dh_fk_matches_matrix_products(modified, joint_types, with_tool):
    rng = np.random.default_rng(len(joint_types) * 10 + 2 * modified + with_tool)
    n = len(joint_types)
    t = random_dh(rng, n)
    tool = random_transform(rng) if with_tool else None
    robot = Robot.from_dh(t["a"], t["alpha"], t["d"], t["offset"], modified=modified, tool=tool, joint_types=joint_types)
    assert robot.dof == n
    assert robot.joint_types == joint_types
    for _ in range(20):
        q = random_q(rng, robot)
        ref = dh_fk(t["a"], t["alpha"], t["d"], t["offset"], q, joint_types, modified, tool)
        np.testing.assert_allclose(robot.fk(q), ref, rtol=0, atol=1e-9)


def test_dh_defaults_and_limits():
    robot = Robot.from_dh(**UR5)
    q = np.array([0.1, -1.2, 0.7, 0.3, -0.4, 2.0])
    np.testing.assert_allclose(robot.fk(q), dh_fk(UR5["a"], UR5["alpha"], UR5["d"], np.zeros(6), q), atol=1e-12)
    np.testing.assert_array_equal(robot.tool, np.eye(4))
    np.testing.assert_array_equal(robot.joint_limits, np.tile([-np.pi, np.pi], (6, 1)))
    prism = Robot.from_dh([0, 0], [0, 0], [0, 0], joint_types="RP")
    np.testing.assert_array_equal(prism.joint_limits, [[-np.pi, np.pi], [-1, 1]])
    lim = np.array([[-1, 1], [-2, 2], [-3, 3], [-1, 0], [0, 1], [-0.5, 0.5]])
    robot = Robot.from_dh(**UR5, joint_limits=lim)
    np.testing.assert_array_equal(robot.joint_limits, lim)
    assert robot.within_limits(np.zeros(6))
    assert not robot.within_limits(np.full(6, 0.9))


def test_tool_is_appended_after_the_flange():
    rng = np.random.default_rng(3)
    tool = random_transform(rng)
    bare = Robot.from_dh(**UR5)
    tooled = bare.with_tool(tool)
    np.testing.assert_array_equal(tooled.tool, tool)
    for _ in range(5):
        q = random_q(rng, bare)
        np.testing.assert_allclose(tooled.fk(q), bare.fk(q) @ tool, atol=1e-12)
        # Moving the reference point of the Jacobian: v_tool = v_flange + w x (p_tool - p_flange).
        J0, J1 = bare.jacobian(q), tooled.jacobian(q)
        r = tooled.fk(q)[:3, 3] - bare.fk(q)[:3, 3]
        np.testing.assert_allclose(J1[:3], J0[:3] + np.cross(J0[3:].T, r).T, atol=1e-12)
        np.testing.assert_allclose(J1[3:], J0[3:], atol=1e-12)


@pytest.mark.parametrize("modified", [False, True])
@pytest.mark.parametrize("joint_types", ["RRRRRR", "RPRRPRR"])
def test_dh_jacobian_matches_finite_differences(modified, joint_types):
    rng = np.random.default_rng(7 + modified)
    t = random_dh(rng, len(joint_types))
    robot = Robot.from_dh(t["a"], t["alpha"], t["d"], t["offset"], modified=modified,
                          tool=random_transform(rng), joint_types=joint_types)
    for _ in range(10):
        q = random_q(rng, robot)
        J = robot.jacobian(q)
        assert J.shape == (6, robot.dof)
        np.testing.assert_allclose(J, fd_jacobian(robot.fk, q), rtol=0, atol=1e-7)


# ---------------------------------------------------------------- URDF chains

URDF_CHAINS = [
    ("arm6_industrial.urdf", "world", "tool0"),
    ("arm6_industrial.urdf", "base_link", "camera_optical_frame"),
    ("arm6_industrial.urdf", "link_2", "valve_block"),
    ("arm7_redundant.urdf", "arm7_link0", "arm7_hand_tcp"),
    ("arm7_redundant.urdf", "arm7_link0", "arm7_leftfinger"),   # (the right finger mimics it: refused)
]


@pytest.mark.parametrize("file,base,tip", URDF_CHAINS)
def test_urdf_fk_and_limits_match_numpy(file, base, tip):
    path = DATA / file
    ref = UrdfChain(path, base, tip)
    robot = Robot.from_urdf(str(path), base, tip)
    assert robot.dof == ref.dof
    np.testing.assert_array_equal(robot.joint_limits, ref.limits)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = random_q(rng, robot)
        np.testing.assert_allclose(robot.fk(q), ref.fk(q), rtol=0, atol=1e-9)


@pytest.mark.parametrize("file,base,tip", URDF_CHAINS)
def test_urdf_jacobian_matches_finite_differences(file, base, tip):
    path = DATA / file
    ref = UrdfChain(path, base, tip)
    robot = Robot.from_urdf(str(path), base, tip)
    rng = np.random.default_rng(12)
    for _ in range(5):
        q = random_q(rng, robot)
        # Differences of the independent NumPy chain, so the check shares nothing with the engine.
        np.testing.assert_allclose(robot.jacobian(q), fd_jacobian(ref.fk, q), rtol=0, atol=1e-7)


def test_urdf_with_tool_and_from_string():
    path = DATA / "arm7_redundant.urdf"
    tool = random_transform(np.random.default_rng(5))
    a = Robot.from_urdf(str(path), "arm7_link0", "arm7_link8", tool=tool)
    b = Robot.from_urdf_string(path.read_text(), "arm7_link0", "arm7_link8")
    ref = UrdfChain(path, "arm7_link0", "arm7_link8")
    q = random_q(np.random.default_rng(6), a)
    np.testing.assert_allclose(a.fk(q), ref.fk(q) @ tool, atol=1e-9)
    np.testing.assert_allclose(b.fk(q), ref.fk(q), atol=1e-9)
    assert a.joint_names == [f"arm7_joint{i}" for i in range(1, 8)]


def test_urdf_and_dh_versions_of_the_ur5_agree():
    urdf = vsplan.models.urdf_path("ur5_urdf")
    dh = Robot.from_dh(**UR5)
    # base_link_inertia is the DH base frame and tool0 the DH flange frame (see the URDF).
    same = Robot.from_urdf(urdf, "base_link_inertia", "tool0")
    mount = Robot.from_urdf(urdf, "base_link", "tool0")
    Rz = rot_z(np.pi)
    rng = np.random.default_rng(8)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        np.testing.assert_allclose(same.fk(q), dh.fk(q), atol=1e-9)
        np.testing.assert_allclose(same.jacobian(q), dh.jacobian(q), atol=1e-9)
        np.testing.assert_allclose(mount.fk(q), Rz @ dh.fk(q), atol=1e-9)
        np.testing.assert_allclose(mount.jacobian(q), np.kron(np.eye(2), Rz[:3, :3]) @ dh.jacobian(q), atol=1e-9)


# ---------------------------------------------------------------- inverse kinematics

IK_ROBOTS = {
    "ur5": lambda: vsplan.models.load("ur5"),
    "puma560": lambda: vsplan.models.load("puma560"),
    "ur5_urdf": lambda: vsplan.models.load("ur5_urdf"),
    "arm6": lambda: Robot.from_urdf(str(DATA / "arm6_industrial.urdf"), "world", "tool0"),
    "arm7": lambda: Robot.from_urdf(str(DATA / "arm7_redundant.urdf"), "arm7_link0", "arm7_hand_tcp"),
}


def pose_errors(A, B):
    """Position error (m) and rotation angle between A and B (rad), from |R_A - R_B|_F = 2 sqrt(2) sin(angle / 2)."""
    dp = np.linalg.norm(A[:3, 3] - B[:3, 3])
    chord = np.linalg.norm(A[:3, :3] - B[:3, :3]) / (2 * np.sqrt(2))
    return dp, 2 * np.arcsin(min(chord, 1.0))


@pytest.mark.parametrize("name", sorted(IK_ROBOTS))
def test_ik_round_trips(name):
    robot = IK_ROBOTS[name]()
    rng = np.random.default_rng(21)
    trials, solved = 40, 0
    for k in range(trials):
        T = robot.fk(random_q(rng, robot))
        seed_q = random_q(rng, robot)
        res = robot.ik(T, seed_q, seed=k)
        assert res.q.shape == (robot.dof,)
        assert res.iterations >= 0 and res.restarts >= 0
        if not res.success:
            continue
        solved += 1
        L = robot.joint_limits
        assert np.all(res.q >= L[:, 0] - 1e-9) and np.all(res.q <= L[:, 1] + 1e-9)
        dp, dr = pose_errors(robot.fk(res.q), T)
        assert dp <= 1e-6 and dr <= 1e-9
        assert res.position_error == pytest.approx(dp, abs=1e-12)
        assert res.orientation_error <= 1e-9
    assert solved >= 0.9 * trials


def test_ik_is_deterministic_and_reports_failure():
    robot = vsplan.models.load("puma560")
    rng = np.random.default_rng(4)
    T = robot.fk(random_q(rng, robot))
    seed_q = random_q(rng, robot)
    a, b = robot.ik(T, seed_q, seed=3), robot.ik(T, seed_q, seed=3)
    np.testing.assert_array_equal(a.q, b.q)
    assert (a.iterations, a.restarts) == (b.iterations, b.restarts)
    # Out of reach (the arm spans under 1 m): no success, an honest error.
    far = np.eye(4)
    far[:3, 3] = [3.0, 0, 0]
    res = robot.ik(far, seed_q, seed=0, max_restarts=3)
    assert not res.success
    assert res.position_error > 1.0
    assert res.restarts <= 3
    # Starting at the answer needs no restart.
    q = random_q(rng, robot)
    res = robot.ik(robot.fk(q), q)
    assert res.success and res.restarts == 0
    np.testing.assert_allclose(res.q, q, atol=1e-9)


# ---------------------------------------------------------------- bad input

def test_bad_q():
    robot = vsplan.models.load("ur5")
    for call in (robot.fk, robot.jacobian, robot.within_limits):
        with pytest.raises(ValueError, match=r"q: expected a vector of length 6, got length 5"):
            call(np.zeros(5))
        with pytest.raises(ValueError, match=r"q: expected finite values, got nan at index 2"):
            call([0, 0, np.nan, 0, 0, 0])
        with pytest.raises(ValueError, match=r"q: expected finite values, got inf at index 0"):
            call([np.inf, 0, 0, 0, 0, 0])
        with pytest.raises(ValueError, match=r"q: expected a 1-D array"):
            call(np.zeros((2, 6)))
        with pytest.raises(ValueError, match=r"q: expected an array of numbers"):
            call("six")
    T = robot.fk(np.zeros(6))
    with pytest.raises(ValueError, match=r"q_seed: expected a vector of length 6, got length 7"):
        robot.ik(T, np.zeros(7))
    with pytest.raises(ValueError, match=r"q_seed: expected finite values"):
        robot.ik(T, [0, 0, 0, np.nan, 0, 0])
    with pytest.raises(ValueError, match=r"T: expected a rigid transform"):
        robot.ik(2 * T, np.zeros(6))
    with pytest.raises(ValueError, match=r"T: expected shape \(4, 4\), got \(3, 3\)"):
        robot.ik(np.eye(3), np.zeros(6))
    with pytest.raises(ValueError, match=r"tolerance: expected a finite value > 0"):
        robot.ik(T, np.zeros(6), tolerance=0.0)
    with pytest.raises(ValueError, match=r"max_restarts: expected >= 0, got -1"):
        robot.ik(T, np.zeros(6), max_restarts=-1)


def test_bad_dh_tables():
    with pytest.raises(ValueError, match=r"a, alpha and d of the same length, got lengths 6, 5, 6"):
        Robot.from_dh(UR5["a"], UR5["alpha"][:5], UR5["d"])
    with pytest.raises(ValueError, match=r"a, alpha and d of the same length, got lengths 6, 6, 7"):
        Robot.from_dh(UR5["a"], UR5["alpha"], UR5["d"] + [0.1])
    with pytest.raises(ValueError, match=r"offset: expected length 6 like a, got 4"):
        Robot.from_dh(**UR5, offset=np.zeros(4))
    with pytest.raises(ValueError, match=r"dh: expected at least one row"):
        Robot.from_dh([], [], [])
    with pytest.raises(ValueError, match=r"alpha: expected finite values"):
        Robot.from_dh([0, 0], [0, np.nan], [0, 0])
    with pytest.raises(ValueError, match=r"joint_types: expected 6 entries"):
        Robot.from_dh(**UR5, joint_types="RRR")
    with pytest.raises(ValueError, match=r"joint_types: expected 'R' \(revolute\) or 'P' \(prismatic\), got 'X'"):
        Robot.from_dh(**UR5, joint_types="RRRXRR")


def test_bad_joint_limits():
    with pytest.raises(ValueError, match=r"joint_limits: expected shape \(6, 2\), got \(6, 3\)"):
        Robot.from_dh(**UR5, joint_limits=np.zeros((6, 3)))
    with pytest.raises(ValueError, match=r"joint_limits: expected lower <= upper in every row, got row 2"):
        Robot.from_dh(**UR5, joint_limits=[[-1, 1], [-1, 1], [1, -1], [-1, 1], [-1, 1], [-1, 1]])
    with pytest.raises(ValueError, match=r"joint_limits: expected finite values"):
        Robot.from_dh(**UR5, joint_limits=np.full((6, 2), np.nan))
    with pytest.raises(ValueError, match=r"joint_limits: expected shape \(6, 2\), got \(5, 2\)"):
        Robot.from_dh(**UR5).with_joint_limits(np.zeros((5, 2)))


def test_bad_tool():
    with pytest.raises(ValueError, match=r"tool: expected a rigid transform"):
        Robot.from_dh(**UR5, tool=np.diag([2.0, 1, 1, 1]))
    with pytest.raises(ValueError, match=r"tool: expected shape \(4, 4\), got \(3, 4\)"):
        Robot.from_dh(**UR5, tool=np.zeros((3, 4)))
    bad_row = np.eye(4)
    bad_row[3, 0] = 1
    with pytest.raises(ValueError, match=r"tool: expected last row \[0, 0, 0, 1\]"):
        Robot.from_dh(**UR5).with_tool(bad_row)
    with pytest.raises(ValueError, match=r"tool: expected finite values"):
        Robot.from_urdf(str(DATA / "arm6_industrial.urdf"), "world", "tool0", tool=np.full((4, 4), np.inf))


def test_unknown_links_are_listed():
    path = str(DATA / "arm6_industrial.urdf")
    with pytest.raises(ValueError, match=r"tip_link: no link named 'tool9'") as e:
        Robot.from_urdf(path, "world", "tool9")
    for link in ("world", "base_link", "link_1", "link_6", "tool0", "camera_optical_frame"):
        assert link in str(e.value)
    assert path in str(e.value)
    with pytest.raises(ValueError, match=r"base_link: no link named 'base' in .*; links: base_link, camera_bracket"):
        Robot.from_urdf(path, "base", "tool0")
    with pytest.raises(ValueError, match=r"tip_link: 'world' is not below base_link 'link_3'"):
        Robot.from_urdf(path, "link_3", "world")
    with pytest.raises(ValueError, match=r"expected at least one movable joint"):
        Robot.from_urdf(path, "flange", "camera_optical_frame")
    with pytest.raises(ValueError, match=r"no_such_robot.urdf: no such URDF file"):
        Robot.from_urdf(str(DATA / "no_such_robot.urdf"), "a", "b")


GOOD_JOINT = """  <joint name="j1" type="revolute">
    <parent link="a"/>
    <child link="b"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
"""


@pytest.mark.parametrize(
    "body,line,what",
    [
        # not well-formed XML: the closing tag of <link name="b"> is missing
        ('  <link name="a"/>\n  <link name="b">\n' + GOOD_JOINT + "</robot>\n", 11, "not well-formed XML"),
        # a revolute joint without <limit>
        ('  <link name="a"/>\n  <link name="b"/>\n' + GOOD_JOINT.replace(
            '    <limit lower="-1" upper="1" effort="1" velocity="1"/>\n', "") + "</robot>\n", 5, "does not specify limits"),
        # a number that is not one
        ('  <link name="a"/>\n  <link name="b"/>\n' + GOOD_JOINT.replace('"0 0 1"', '"0 0 one"') + "</robot>\n", 5, "one"),
        # a joint whose axis is zero
        ('  <link name="a"/>\n  <link name="b"/>\n' + GOOD_JOINT.replace('"0 0 1"', '"0 0 0"') + "</robot>\n", 5, "non-zero finite axis"),
        # limits the wrong way round
        ('  <link name="a"/>\n  <link name="b"/>\n' + GOOD_JOINT.replace('lower="-1" upper="1"', 'lower="1" upper="-1"') + "</robot>\n",
         5, "lower <= upper"),
    ],
)
def test_bad_urdf_names_file_and_line(tmp_path, body, line, what):
    path = tmp_path / "broken_robot.urdf"
    path.write_text('<?xml version="1.0"?>\n<robot name="r">\n' + body)
    with pytest.raises(ValueError) as e:
        Robot.from_urdf(str(path), "a", "b")
    msg = str(e.value)
    assert str(path) in msg
    assert f"line {line}" in msg
    assert what in msg
    # the same document, fixed, loads
    good = '<?xml version="1.0"?>\n<robot name="r">\n  <link name="a"/>\n  <link name="b"/>\n' + GOOD_JOINT + "</robot>\n"
    path.write_text(good)
    assert Robot.from_urdf(str(path), "a", "b").dof == 1


@pytest.mark.parametrize("text", ["", "just some words\n"])
def test_a_file_that_is_no_xml_at_all_is_named(tmp_path, text):
    path = tmp_path / "not_a_robot.urdf"
    path.write_text(text)
    with pytest.raises(ValueError) as e:
        Robot.from_urdf(str(path), "a", "b")
    assert str(path) in str(e.value) and "not an XML document (line 1)" in str(e.value)
