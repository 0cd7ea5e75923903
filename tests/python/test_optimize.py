"""vsplan.optimize (docs/method.md s.16): against a brute-force grid over the LQR weights, never
below the start, its gain confirmed by Monte Carlo, bad input, the CLI flag and the report's
interactive view."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan.optimization import PARTS, waypoints_of

HERE = Path(__file__).resolve().parent
SMALL = HERE.parent / "data" / "scenarios" / "small.toml"


def exact(model, q, box, alpha, beta, P0=None):
    """The predicted success probability, computed here directly (propagate, then the exact
    box probability of the final tool position)."""
    b = vsplan.propagate(model, q, alpha=alpha, beta=beta, P0=P0, check_limits=False)
    return float(vsplan.success_probability(np.asarray(b.ee_mean[-1]), np.asarray(b.ee_cov[-1]), box,
                                            method="exact", seed=0))


@pytest.fixture(scope="module")
def paper(scene):
    sc, model, q = scene
    lim = {"max_joint_speed": sc.max_joint_speed, "max_joint_accel": np.full(6, np.radians(60.0))}
    return sc, model, sc.box(), q, lim


def test_gains_beat_a_brute_force_grid(paper):
    sc, model, box, q, lim = paper
    alphas = 10.0 ** np.arange(-2.0, 4.01, 0.5)
    betas = 10.0 ** np.arange(-3.0, 1.01, 0.5)
    grid = np.array([[exact(model, q, box, a, b, sc.P0) for a in alphas] for b in betas])
    # The prediction's optimum (check_runs=0: no closed-loop check of the limits).
    o = vsplan.optimize(model, q, box, alpha=1.0, beta=1.0, P0=sc.P0, parts=("gains",), check_runs=0, **lim)
    assert o.probability >= grid.max() - 1e-4
    # Its numbers are the ones computed independently for the weights it reports.
    assert math.isclose(o.probability, exact(model, o.trajectory, box, o.alpha, o.beta, sc.P0), abs_tol=1e-9)
    assert math.isclose(o.initial_probability, exact(model, q, box, 1.0, 1.0, sc.P0), abs_tol=1e-9)
    # Only the ratio alpha / beta matters (docs/method.md s.3): the grid is constant along diagonals.
    i, j = 4, 6   # beta = 0.1, alpha = 10 against beta = 1, alpha = 100
    assert math.isclose(grid[i, j], grid[i + 2, j + 2], abs_tol=1e-9)
    assert o.gains["timing"] == 0 and o.gains["shape"] == 0 and o.gains["gains"] > 0.2
    np.testing.assert_array_equal(o.trajectory, q)


def test_never_lowers_and_is_deterministic(paper):
    sc, model, box, q, lim = paper
    one = vsplan.optimize(model, q, box, alpha=1.0, beta=0.01, P0=sc.P0, max_evaluations=1, **lim)
    assert one.evaluations == 1 and one.stopped == "max_evaluations"
    assert one.probability == one.initial_probability and one.alpha == 1.0 and one.beta == 0.01
    np.testing.assert_array_equal(one.trajectory, q)

    a = vsplan.optimize(model, q, box, alpha=1.0, beta=0.01, P0=sc.P0, max_evaluations=300, **lim)
    b = vsplan.optimize(model, q, box, alpha=1.0, beta=0.01, P0=sc.P0, max_evaluations=300, **lim)
    assert a.probability >= a.initial_probability and a.evaluations <= 300
    assert a.probability == b.probability and a.alpha == b.alpha
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    # The search's trace rises; the closed-loop check may then take some of it back.
    assert np.all(np.diff(a.history) >= 0) and a.history[-1] >= a.probability
    assert math.isclose(sum(a.gains.values()), a.probability - a.initial_probability, abs_tol=1e-12)
    # From its own result there is nothing left to gain, and it says so.
    again = vsplan.optimize(model, a.trajectory, box, alpha=a.alpha, beta=a.beta, P0=sc.P0, path=a.path,
                            max_evaluations=150, **lim)
    assert again.probability >= a.probability - 1e-12
    # The result is one the arm can follow, and its path is valid for the planner's check.
    vsplan.check_trajectory_limits(model.robot, a.trajectory, sc.tau, lim["max_joint_speed"], lim["max_joint_accel"])
    checker = vsplan.WorkspaceChecker(model)
    assert all(checker.motion_valid(a.path[i], a.path[i + 1]) for i in range(len(a.path) - 1))
    np.testing.assert_allclose(a.trajectory[0], q[0], atol=1e-12)
    np.testing.assert_allclose(a.trajectory[-1], q[-1], atol=1e-12)


def test_gain_confirmed_by_monte_carlo(paper):
    """A start with room (the paper's weights alpha = beta = 1, about 60 %): the optimised
    trajectory and tracker succeed more often in the closed-loop Monte Carlo, and each rate
    agrees with its prediction (docs/method.md s.15)."""
    sc, model, box, q, lim = paper
    o = vsplan.optimize(model, q, box, alpha=1.0, beta=1.0, P0=sc.P0, max_evaluations=400, **lim)
    assert o.probability > o.initial_probability + 0.2
    assert any(c["agrees"] for c in o.checks)
    runs = 3000
    base = vsplan.TrackerSettings(alpha=1.0, beta=1.0, P0=sc.P0, **lim)
    start = vsplan.simulate(model, q, box, runs, seed=3, settings=base)
    opt = vsplan.simulate(model, o.trajectory, box, runs, seed=3, settings=o.settings)
    se = math.sqrt(start.success_rate * (1 - start.success_rate) / runs + opt.success_rate * (1 - opt.success_rate) / runs)
    assert opt.success_rate > start.success_rate + 3 * se
    assert vsplan.prediction_agrees(o.initial_probability, start.success_rate, runs)
    assert vsplan.prediction_agrees(o.probability, opt.success_rate, runs)
    # The settings carry the weights found and the arm's limits; with_settings keeps a base's gate.
    assert o.settings.alpha == o.alpha and o.settings.beta == o.beta
    s = o.with_settings(vsplan.TrackerSettings(abort_deviation=0.2))
    assert s.abort_deviation == 0.2 and s.alpha == o.alpha


def test_the_limit_check_keeps_the_prediction_honest():
    """Where high gains make the tracker's acceleration limit bind (the nominal decelerates at
    the limit into the goal), the prediction alone overrates them; the closed-loop check backs
    the weights off until the Monte Carlo agrees, and the gain over the start is still real."""
    sc = vsplan.scenario.load_default().replace(lqg__beta=0.1, start__q_deg=[80, 70, -150, -10, -75, 5])
    model, box = sc.model(), sc.box()
    lim = vsplan.pipeline.limit_kwargs(sc)
    kw = dict(max_joint_speed=lim["max_joint_speed"], max_joint_accel=lim["max_joint_accel"])
    q = vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal]), sc.tau, **kw)
    settings = vsplan.api.tracker_settings(sc)
    runs = 2000
    free = vsplan.optimize(model, q, box, alpha=sc.alpha, beta=sc.beta, P0=sc.P0, parts=("gains",), check_runs=0,
                           **kw)
    free_sim = vsplan.simulate(model, q, box, runs, seed=9, settings=free.with_settings(settings))
    assert not vsplan.prediction_agrees(free.probability, free_sim.success_rate, runs)   # the limits bind
    o = vsplan.optimize(model, q, box, alpha=sc.alpha, beta=sc.beta, P0=sc.P0, parts=("gains",), settings=settings,
                        **kw)
    assert o.alpha < free.alpha and o.checks and not o.checks[0]["agrees"]
    sim = vsplan.simulate(model, q, box, runs, seed=9, settings=o.with_settings(settings))
    start = vsplan.simulate(model, q, box, runs, seed=9, settings=settings)
    assert vsplan.prediction_agrees(o.probability, sim.success_rate, runs)
    assert sim.success_rate > start.success_rate + 0.05 and o.probability > o.initial_probability + 0.05
    # With the timing free, the path is re-timed with headroom instead: the high weights hold.
    h = vsplan.optimize(model, q, box, alpha=sc.alpha, beta=sc.beta, P0=sc.P0, settings=settings, **kw)
    hsim = vsplan.simulate(model, h.trajectory, box, runs, seed=9, settings=h.with_settings(settings))
    assert vsplan.prediction_agrees(h.probability, hsim.success_rate, runs)
    if h.timing["headroom"]:
        assert h.timing["accel_fraction"] < 1 and h.alpha > o.alpha
    assert hsim.success_rate >= sim.success_rate - 0.01


def test_shape_stays_clear_of_obstacles(paper):
    """With obstacles, every segment of the optimised path passes the planner's own check with
    them (joint limits, the target in view, no link touching an obstacle); the controller takes
    the result's settings."""
    sc, model, box, q, lim = paper
    free = vsplan.WorkspaceChecker(model)
    # A sphere next to the links at the path's middle, clear of the start's path.
    mid = q[len(q) // 2]
    seg = free.link_segments(mid)
    a, b = (np.asarray(x) for x in seg[len(seg) // 2])

    def clear(obs):
        c = vsplan.WorkspaceChecker(model, obstacles=obs)
        return all(c.motion_valid(q[i], q[i + 1]) for i in range(len(q) - 1))

    # The nearest sphere (of 4 cm) beside the middle link that the start's path still clears.
    obstacles = next([vsplan.SphereObstacle(0.5 * (a + b) + d * e, 0.04)]
                     for d in np.arange(0.06, 0.5, 0.01) for e in np.vstack([np.eye(3), -np.eye(3)])
                     if clear([vsplan.SphereObstacle(0.5 * (a + b) + d * e, 0.04)]))
    checker = vsplan.WorkspaceChecker(model, obstacles=obstacles)
    o = vsplan.optimize(model, q, box, alpha=1.0, beta=0.01, P0=sc.P0, obstacles=obstacles, max_evaluations=300,
                        parts=("shape",), check_runs=0, **lim)
    assert o.probability >= o.initial_probability
    assert all(checker.motion_valid(o.path[i], o.path[i + 1]) for i in range(len(o.path) - 1))
    assert all(checker.valid(row) for row in o.trajectory)
    c = vsplan.CaptureController(model, o.trajectory, settings=o.settings)
    assert not c.done


def test_a_box_with_angle_limits_is_optimised_in_6d(paper):
    """With orientation limits the objective is the 6-D probability of the pose (docs/method.md
    s.11), whatever success_probability gives for the box."""
    sc, model, box, q, lim = paper
    box6 = vsplan.ToleranceBox(sc.box_center, sc.box_half_width, half_angle=np.radians([1.0, 1.0, 1.0]),
                               orientation=sc.target[:3, :3])
    o = vsplan.optimize(model, q, box6, alpha=1.0, beta=1.0, P0=sc.P0, parts=("gains",), check_runs=0, **lim)
    b = vsplan.propagate(model, o.trajectory, alpha=o.alpha, beta=o.beta, P0=sc.P0, **lim)
    assert o.probability == pytest.approx(float(vsplan.success_probability(b, box6, method="exact", seed=0)), abs=1e-9)
    assert o.probability <= float(vsplan.success_probability(b, box, method="exact", seed=0)) + 1e-4
    assert o.probability > o.initial_probability


def test_waypoints_of_a_parameterised_path(paper):
    sc, model, box, q, lim = paper
    path = np.vstack([sc.q_start, 0.5 * (sc.q_start + sc.q_goal) + 0.05, sc.q_goal])
    traj = vsplan.time_parameterize(path, sc.tau, lim["max_joint_speed"], lim["max_joint_accel"])
    np.testing.assert_allclose(waypoints_of(traj), path, atol=1e-9)


@pytest.mark.parametrize("kw, name", [
    ({"max_evaluations": 0}, "max_evaluations"), ({"max_evaluations": -3}, "max_evaluations"),
    ({"max_evaluations": 2.5}, "max_evaluations"), ({"max_evaluations": True}, "max_evaluations"),
    ({"alpha": 0.0}, "alpha"), ({"alpha": -1.0}, "alpha"), ({"alpha": float("nan")}, "alpha"),
    ({"alpha": float("inf")}, "alpha"), ({"beta": 0.0}, "beta"), ({"beta": float("nan")}, "beta"),
    ({"beta": "x"}, "beta"), ({"max_seconds": 0.0}, "max_seconds"), ({"parts": ("speed",)}, "parts"),
    ({"seed": -1}, "seed"), ({"method": "mc"}, "method"), ({"check_runs": -1}, "check_runs"),
    ({"settings": 3}, "settings"), ({"min_gain": -0.1}, "min_gain"), ({"max_jump": 0.0}, "max_jump"),
])
def test_bad_arguments(paper, kw, name):
    sc, model, box, q, lim = paper
    with pytest.raises(ValueError, match=name):
        vsplan.optimize(model, q, box, **(lim | kw))


def test_bad_trajectory(paper):
    sc, model, box, q, lim = paper
    for bad in (q[:1], q[:, :5], np.where(np.arange(q.size).reshape(q.shape) == 7, np.nan, q), "q", None):
        with pytest.raises(ValueError, match="q_traj"):
            vsplan.optimize(model, bad, box, **lim)
    fast = q[::4]   # four periods' motion in one: faster than the speed limit
    with pytest.raises(ValueError, match="q_traj"):
        vsplan.optimize(model, fast, box, **lim)
    with pytest.raises(ValueError, match="box"):
        vsplan.optimize(model, q, None, **lim)
    with pytest.raises(ValueError, match="path"):
        vsplan.optimize(model, q, box, path=q[::-1], **lim)
    assert PARTS == ("gains", "timing", "shape")


def test_ranking_axis_spans_the_candidates():
    from vsplan import figures

    lo, hi = figures.ranking_limits([0.963, 0.970, 0.966], other=[0.964, 0.972, 0.965])
    assert 95.0 < lo < 96.3 and 97.2 < hi < 98.5


def _cli(*args):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "vsplan", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=300)


def _one_start(tmp_path):
    """The small scenario, optimising only its best candidate (faster)."""
    path = tmp_path / "one.toml"
    path.write_text(SMALL.read_text() + "\n[optimize]\ncandidates = 1\nmax_evaluations = 600\n")
    return path


def test_plan_optimize_then_evaluate(tmp_path):
    out = tmp_path / "p"
    r = _cli("plan", _one_start(tmp_path), "--optimize", "--output", out, "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    o = doc["optimization"]
    assert set(o["gains"]) == set(PARTS) and o["evaluations"] >= 1
    assert o["probability"] >= o["initial_probability"] and o["probability"] >= o["best_candidate_probability"]
    assert doc["prediction"]["exact"] == pytest.approx(o["probability"], abs=1e-12)
    for f in ("optimized.png", "gains.png", "trajectory.csv", "scenario.toml", "plan.json"):
        assert (out / f).is_file() and f in doc["files"]
    # The trajectory carries the weights found; the scenario written has them too.
    from vsplan import report

    assert report.read_tracker(out / "trajectory.csv") == {"alpha": o["alpha"], "beta": o["beta"]}
    sc = vsplan.scenario.load(out / "scenario.toml")
    assert (sc.alpha, sc.beta) == (o["alpha"], o["beta"])
    # evaluate with the ORIGINAL scenario: the tracker line of the trajectory is what it uses.
    r = _cli("evaluate", SMALL, "--trajectory", out / "trajectory.csv", "--output", tmp_path / "e", "--json")
    assert r.returncode == 0, r.stderr
    ev = json.loads(r.stdout)
    assert ev["tracker_from_trajectory"] == {"alpha": o["alpha"], "beta": o["beta"]}
    assert ev["prediction"]["exact"] == pytest.approx(o["probability"], abs=1e-9)
    r = _cli("validate", SMALL, "--trajectory", out / "trajectory.csv", "--runs", "50", "--output", tmp_path / "v",
             "--json")
    assert r.returncode == 0, r.stderr
    va = json.loads(r.stdout)
    assert va["tracker_from_trajectory"] == ev["tracker_from_trajectory"]
    assert va["prediction"]["exact"] == pytest.approx(o["probability"], abs=1e-9)
    # A [optimize] budget of 0 is refused by the scenario reader (exit 2).
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL.read_text() + "\n[optimize]\nmax_evaluations = 0\n")
    r = _cli("plan", bad, "--optimize", "--output", tmp_path / "b")
    assert r.returncode == 2 and "max_evaluations" in r.stderr


def test_demo_report_has_the_optimisation_and_an_offline_3d_view(tmp_path, monkeypatch):
    import matplotlib.text

    from vsplan import figures

    sc = vsplan.scenario.load(_one_start(tmp_path))
    tmp_path = tmp_path / "demo"
    drawn, views = {}, []
    save, view = figures._save, figures.view3d_figure

    def keep(fig, path):
        drawn[Path(path).name] = fig
        return save(fig, path)

    def keep_view(*args, **kw):
        views.append(view(*args, **kw))
        return views[-1]

    monkeypatch.setattr(figures, "_save", keep)
    monkeypatch.setattr(figures, "view3d_figure", keep_view)
    doc = vsplan.run_demo(sc, output=tmp_path, runs=100)
    o = doc["optimization"]
    assert o["probability"] >= o["initial_probability"] and o["montecarlo"]["runs"] == 100
    js = tmp_path / "plotly.min.js"
    assert js.is_file() and js.stat().st_size > 100_000 and "plotly.min.js" in doc["files"]
    html = (tmp_path / "report.html").read_text()
    assert '<script src="plotly.min.js"></script>' in html        # relative: the page works offline
    assert "cdn" not in html.lower().split("<body>")[0]
    assert 'id="view3d"' in html and "tolerance box" in html and "3-sigma tube" in html
    for f in ("optimized.png", "gains.png"):
        assert f'src="{f}"' in html and (tmp_path / f).is_file()
    # gains.png: title and caption name the same path, the optimised one; its marks carry their values.
    gains = drawn["gains.png"].axes[0]
    assert gains.get_title().endswith("on the optimised path") and "for the optimised path" in html
    legend = [t.get_text() for t in gains.get_legend().get_texts()]
    assert legend[1] == f"optimised weights: {100 * o['probability']:.1f} %", legend
    assert legend[0].startswith("start weights: ")
    assert not any("chosen" in t.get_text() for t in drawn["gains.png"].findobj(matplotlib.text.Text))
    # The 3-D view opens on the capture (the box centre), zoomed in, with everything in its ranges.
    (fig,) = views
    focus, height = figures.scene_view(fig.layout.scene.to_plotly_json())
    np.testing.assert_allclose(focus, 1e3 * np.asarray(sc.box_center), atol=1e-6)
    assert 4 * 1e3 * max(sc.box_half_width) <= height <= 100.0
    assert vsplan.report.read_tracker(tmp_path / "trajectory_optimized.csv") == {"alpha": o["alpha"],
                                                                                 "beta": o["beta"]}
