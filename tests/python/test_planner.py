"""vsplan.plan: its checks on the paper's scenario and on a UR5 capture."""

from __future__ import annotations

import numpy as np
import pytest

import vsplan

DEG = np.pi / 180.0


@pytest.fixture(scope="module")
def paper():
    sc = vsplan.scenario.load_default()
    return sc, sc.model(), vsplan.ToleranceBox(sc.box_center, sc.box_half_width)


def ur5_capture():
    robot = vsplan.models.load("ur5")
    q_goal = np.array([0.3, -1.6, 1.7, -1.7, -1.57, 0.2])
    # Camera 4 cm beside and 10 cm behind the tool point, looking along the tool's z axis.
    eTc = np.eye(4)
    eTc[:3, 3] = [0.0, 0.04, -0.10]
    cam = vsplan.EyeInHandCamera(eTc, vsplan.CameraNoise())
    target = robot.fk(q_goal)
    model = vsplan.Model(robot, cam, target, np.full(6, 0.02 * DEG), 0.04)
    q_start = q_goal + np.array([0.15, -0.2, 0.3, 0.1, -0.1, 0.2])
    return model, q_start, vsplan.ToleranceBox(target[:3, 3], [0.002, 0.002, 0.003])


def check_plan(model, q_start, box, p, vmax, n):
    robot = model.robot
    assert len(p.candidates) == n and p.probabilities.shape == (n,)
    for c in p.candidates:
        assert c.ndim == 2 and c.shape[1] == robot.dof
        assert np.array_equal(c[0], q_start)
        T = robot.fk(c[-1])
        assert np.linalg.norm(T[:3, 3] - model.target[:3, 3]) < 1e-4
        assert np.all(np.abs(np.diff(c, axis=0)) <= vmax * model.tau + 1e-12)
    distinct = {c.tobytes() for c in p.candidates}
    assert len(distinct) >= n / 2
    assert p.best == int(np.argmax(p.probabilities))
    assert np.array_equal(p.best_trajectory, p.candidates[p.best])


def test_paper_scenario_candidates(paper):
    sc, model, box = paper
    vmax = sc.max_joint_speed
    p = vsplan.plan(model, sc.q_start, box, candidates=24, seed=3, max_joint_speed=vmax, method="exact")
    check_plan(model, sc.q_start, box, p, vmax, 24)
    # The probabilities are those of propagate + success_probability of the same candidate.
    for i in {0, 7, p.best}:
        b = vsplan.propagate(model, p.candidates[i])
        ref = vsplan.success_probability(b.ee_mean[-1], b.ee_cov[-1], box, method="exact")
        assert p.probabilities[i] == pytest.approx(ref, abs=1e-12)
    assert np.allclose(p.best_belief.ee_cov[-1], vsplan.propagate(model, p.best_trajectory).ee_cov[-1])
    assert set(p.timing) == {"ik", "planning", "parameterisation", "evaluation", "total"}
    # Several IK branches, each the capture pose.
    assert p.goals.shape[0] >= 2
    for g in p.goals:
        T = model.robot.fk(g)
        assert np.allclose(T, model.target, atol=1e-6)
    assert p.sources[0] == "straight"


def test_ur5_capture_with_defaults():
    model, q_start, box = ur5_capture()
    p = vsplan.plan(model, q_start, box, candidates=24, seed=1, method="truncation")
    check_plan(model, q_start, box, p, np.full(6, 20 * DEG), 24)
    b = vsplan.propagate(model, p.candidates[p.best])
    ref = vsplan.success_probability(b.ee_mean[-1], b.ee_cov[-1], box, method="truncation")
    assert p.probabilities[p.best] == pytest.approx(ref, abs=1e-12)


def test_same_seed_same_candidates_any_threads(paper):
    sc, model, box = paper
    kw = dict(candidates=10, seed=11, max_joint_speed=sc.max_joint_speed, method="truncation")
    a = vsplan.plan(model, sc.q_start, box, threads=1, **kw)
    b = vsplan.plan(model, sc.q_start, box, threads=2, **kw)
    c = vsplan.plan(model, sc.q_start, box, threads=0, **kw)
    for x, y, z in zip(a.candidates, b.candidates, c.candidates):
        assert np.array_equal(x, y) and np.array_equal(x, z)
    assert np.array_equal(a.probabilities, b.probabilities)
    d = vsplan.plan(model, sc.q_start, box, threads=2, **{**kw, "seed": 12})
    assert any(x.shape != y.shape or not np.array_equal(x, y) for x, y in zip(a.candidates, d.candidates))


def test_given_goal_and_keep_beliefs(paper):
    sc, model, box = paper
    p = vsplan.plan(model, sc.q_start, box, candidates=4, q_goal=sc.q_goal, keep_beliefs=True,
                    method="truncation", planner="rrt")
    assert p.goals.shape == (1, 6) and np.array_equal(p.goals[0], sc.q_goal)
    assert all(np.array_equal(c[-1], sc.q_goal) for c in p.candidates)
    assert len(p.beliefs) == 4
    for c, b, pr in zip(p.candidates, p.beliefs, p.probabilities):
        assert np.array_equal(b.x_nominal, c)
        assert pr == vsplan.success_probability(b.ee_mean[-1], b.ee_cov[-1], box, method="truncation")


def test_obstacles_are_avoided(paper):
    sc, model, box = paper
    mid = model.robot.fk(0.5 * (sc.q_start + sc.q_goal))[:3, 3]
    obstacles = [vsplan.SphereObstacle(mid, 0.01)]
    p = vsplan.plan(model, sc.q_start, box, candidates=4, q_goal=sc.q_goal, obstacles=obstacles,
                    link_radius=0.01, method="truncation")
    checker = vsplan.WorkspaceChecker(model, obstacles, link_radius=0.01)
    assert not checker.motion_valid(sc.q_start, sc.q_goal)
    assert "straight" not in p.sources
    assert all(checker.valid(q) for c in p.candidates for q in c)


def test_bad_input(paper):
    sc, model, box = paper
    q = sc.q_start.copy()
    q[4] = 2.0  # joint 5: +-100 deg
    with pytest.raises(ValueError, match="q_start: outside the joint limits"):
        vsplan.plan(model, q, box, candidates=2)
    with pytest.raises(ValueError, match="q_start: in collision"):
        vsplan.plan(model, sc.q_start, box, candidates=2,
                    obstacles=[vsplan.SphereObstacle(model.robot.fk(sc.q_start)[:3, 3], 0.02)])
    far = model.target.copy()
    far[:3, 3] += [3.0, 0.0, 0.0]
    m2 = vsplan.Model(model.robot, model.camera, far, model.joint_noise_std, model.tau)
    with pytest.raises(ValueError, match="unreachable.*residual"):
        vsplan.plan(m2, sc.q_start, box, candidates=2, ik_attempts=4)
    mid = model.robot.fk(0.5 * (sc.q_start + sc.q_goal))[:3, 3]
    with pytest.raises(RuntimeError, match="max_iterations"):
        vsplan.plan(model, sc.q_start, box, candidates=2, q_goal=sc.q_goal, planner="rrt", max_iterations=1,
                    max_attempts=3, obstacles=[vsplan.SphereObstacle(mid, 0.01)], link_radius=0.01)
    with pytest.raises(ValueError, match="planner"):
        vsplan.plan(model, sc.q_start, box, planner="prm2")
    with pytest.raises(ValueError, match="q_start"):
        vsplan.plan(model, sc.q_start[:5], box)
    with pytest.raises(ValueError, match="method"):
        vsplan.plan(model, sc.q_start, box, method="guess")


def test_planning_prints_nothing_and_leaves_ompl_logging_to_the_host(tmp_path):
    """OMPL prints "Info: ..." lines to stdout by default. vsplan neither lets its own planning
    print them nor changes OMPL's process-wide log level: it routes OMPL's messages per thread
    (a fresh interpreter, so that the first plan is the one that installs the route)."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import vsplan
        sc = vsplan.scenario.load_default()
        model, box = sc.model(), sc.box()
        p = vsplan.plan(model, sc.q_start, box, candidates=4, seed=1, threads=2, planner="rrtconnect")
        p = vsplan.plan(model, sc.q_start, box, candidates=4, seed=2, threads=2, planner="rrt")
        print("PLANNED", len(p.candidates))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("PLANNED "), out.stdout
    assert "Info" not in out.stderr and "Debug" not in out.stderr, out.stderr
