"""The probability map over targets (vsplan.probability_map, docs/method.md s.17): each target's
number against an independent vsplan.plan call, the engine's threads against a Dask LocalCluster
of two worker processes, the best target against the Monte Carlo, and the bad inputs."""

from __future__ import annotations

import pickle
import time

import numpy as np
import pytest

import vsplan
from vsplan import mapping

CANDIDATES = 4


def _offsets_mm():
    # Around the paper's target: a few centimetres each way, all in view from the start.
    return np.array([[0, 0, 0], [30, 0, 0], [-30, 0, 0], [0, 30, 0], [0, -30, 0], [0, 0, 30], [20, -20, -20]],
                    dtype=float)


@pytest.fixture(scope="module")
def setup():
    sc = vsplan.scenario.load_default()
    model, box = sc.model(), sc.box()
    T = np.repeat(np.asarray(sc.target)[None], len(_offsets_mm()), axis=0)
    T[:, :3, 3] += _offsets_mm() * 1e-3
    # One target no arm of this size reaches: 5 m away.
    far = np.asarray(sc.target).copy()
    far[:3, 3] += [5.0, 0.0, 0.0]
    T = np.concatenate([T, far[None]])
    return sc, model, box, T


@pytest.fixture(scope="module")
def local_map(setup):
    sc, model, box, T = setup
    return vsplan.probability_map(model, sc.q_start, box, T, candidates=CANDIDATES, seed=7, alpha=sc.alpha,
                                  beta=sc.beta, P0=sc.P0, keep_trajectories=True)


def test_each_target_is_the_plan_to_it(setup, local_map):
    """Target k's probability and trajectory are those of vsplan.plan with the model's target
    replaced, the box moved onto it, the seed target_seed(7, k) and the map's IK budget."""
    sc, model, box, T = setup
    pm = local_map
    assert pm.probabilities.shape == (len(T),) and len(pm.trajectories) == len(T)
    for k in (0, 3, 6):
        mk = vsplan.Model(model.robot, model.camera, T[k], model.joint_noise_std, model.tau)
        bk = vsplan.ToleranceBox(T[k][:3, 3], sc.box_half_width)
        s = mapping.target_seed(7, k)
        plan = vsplan.plan(mk, sc.q_start, bk, candidates=CANDIDATES, seed=s, probability_seed=s, alpha=sc.alpha,
                           beta=sc.beta, P0=sc.P0, ik_attempts=mapping.MAP_IK_ATTEMPTS)   # all threads: no matter
        assert pm.probabilities[k] == plan.best_probability
        np.testing.assert_array_equal(pm.trajectories[k], plan.best_trajectory)
        assert pm.reasons[k] == ""
    assert pm.best == int(np.argmax(pm.probabilities))
    np.testing.assert_array_equal(pm.best_target, T[pm.best])
    assert 0.0 < pm.best_probability <= 1.0


def test_unreachable_target_is_zero_with_a_reason(local_map):
    pm = local_map
    assert pm.probabilities[-1] == 0.0 and pm.trajectories[-1] is None
    assert "unreachable" in pm.reasons[-1] or "invalid" in pm.reasons[-1] or "target" in pm.reasons[-1]
    assert not pm.reachable[-1] and pm.reachable[:-1].all()
    d = pm.to_dict()
    assert d["reachable"] == len(pm) - 1 and str(len(pm) - 1) in d["reasons"]


def test_threads_do_not_change_the_map(setup, local_map):
    sc, model, box, T = setup
    one = vsplan.probability_map(model, sc.q_start, box, T[:4], candidates=CANDIDATES, seed=7, alpha=sc.alpha,
                                 beta=sc.beta, P0=sc.P0, threads=1)
    np.testing.assert_array_equal(one.probabilities, local_map.probabilities[:4])
    assert [s for s in one.seeds] == local_map.seeds[:4]


def test_seeds_depend_on_seed_and_index_only():
    s = [mapping.target_seed(3, k) for k in range(1000)]
    assert len(set(s)) == 1000 and all(0 <= x < 2**63 for x in s)
    assert mapping.target_seed(3, 5) == s[5] and mapping.target_seed(4, 5) != s[5]


def test_model_and_robot_pickle_exactly(setup):
    sc, model, box, T = setup
    for robot in (model.robot, vsplan.models.load("ur5").with_tool(vsplan.scenario.transform([0, 0, 0.1])),
                  vsplan.models.load(next(n for n in vsplan.models.names() if "urdf" in n))):
        r2 = pickle.loads(pickle.dumps(robot))
        q = np.linspace(-0.7, 0.9, robot.dof)
        np.testing.assert_array_equal(r2.fk(q), robot.fk(q))
        np.testing.assert_array_equal(r2.jacobian(q), robot.jacobian(q))
        np.testing.assert_array_equal(r2.joint_limits, robot.joint_limits)
        assert r2.name == robot.name and r2.joint_names == robot.joint_names
    m2 = pickle.loads(pickle.dumps(model))
    np.testing.assert_array_equal(m2.target, model.target)
    np.testing.assert_array_equal(m2.camera.hand_eye, model.camera.hand_eye)
    a = vsplan.plan(model, sc.q_start, box, candidates=3, seed=2)
    b = vsplan.plan(m2, sc.q_start, box, candidates=3, seed=2)
    np.testing.assert_array_equal(a.probabilities, b.probabilities)
    with pytest.raises(ValueError, match="recipe"):
        vsplan.Robot.from_recipe("not a recipe")


def test_dask_local_cluster_equals_local(setup, local_map):
    """Two worker processes, one thread each: the same probabilities to the last bit."""
    distributed = pytest.importorskip("distributed")
    sc, model, box, T = setup
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            by_client = vsplan.probability_map(model, sc.q_start, box, T, candidates=CANDIDATES, seed=7,
                                               alpha=sc.alpha, beta=sc.beta, P0=sc.P0, scheduler=client, chunk_size=3,
                                               keep_trajectories=True)
        by_address = vsplan.probability_map(model, sc.q_start, box, T[:3], candidates=CANDIDATES, seed=7,
                                            alpha=sc.alpha, beta=sc.beta, P0=sc.P0,
                                            scheduler=cluster.scheduler_address)
    np.testing.assert_array_equal(by_client.probabilities, local_map.probabilities)
    assert by_client.best == local_map.best and by_client.reasons == local_map.reasons
    for a, b in zip(by_client.trajectories, local_map.trajectories):
        assert (a is None and b is None) or np.array_equal(a, b)
    np.testing.assert_array_equal(by_address.probabilities, local_map.probabilities[:3])
    assert by_address.scheduler.startswith("tcp://")


def test_unreachable_scheduler_is_a_value_error_not_a_hang(setup):
    pytest.importorskip("distributed")
    sc, model, box, T = setup
    t0 = time.monotonic()
    with pytest.raises(ValueError, match=r"scheduler: cannot connect .*tcp://127\.0\.0\.1:9"):
        vsplan.probability_map(model, sc.q_start, box, T[:1], scheduler="tcp://127.0.0.1:9", connect_timeout=2.0)
    assert time.monotonic() - t0 < 30.0   # not a hang (the limit is generous: shared machine)


def test_best_target_beats_the_worst_by_the_predicted_difference(setup, local_map):
    """Monte Carlo of the best target's and the worst reachable target's trajectories: the
    simulated difference is at least the predicted one less 3 standard errors, and each
    prediction agrees with its own simulation (docs/method.md s.15). The tracker is the one
    LQG-MP predicts: the scenario's gains, gate and abort, no command limits (a trajectory
    planned at the speed limits leaves a limit-clipping tracker no room to correct, which the
    prediction does not model)."""
    sc, model, box, T = setup
    pm = local_map
    reach = np.flatnonzero(pm.reachable)
    worst = int(reach[np.argmin(pm.probabilities[reach])])
    best = pm.best
    assert pm.probabilities[best] > pm.probabilities[worst]
    runs = 4000
    rates = {}
    settings = vsplan.TrackerSettings(alpha=sc.alpha, beta=sc.beta, P0=sc.P0, gate_probability=sc.gate_probability,
                                      abort_deviation=sc.abort_deviation)
    for k in (best, worst):
        mk = vsplan.Model(model.robot, model.camera, T[k], model.joint_noise_std, model.tau)
        bk = vsplan.ToleranceBox(T[k][:3, 3], sc.box_half_width)
        sim = vsplan.simulate(mk, pm.trajectories[k], bk, runs, seed=11 + k, settings=settings)
        rates[k] = float(sim.success_rate)
    se = np.sqrt(sum(r * (1 - r) / runs for r in rates.values()))
    predicted = pm.probabilities[best] - pm.probabilities[worst]
    simulated = rates[best] - rates[worst]
    print(f"best {best}: P {pm.probabilities[best]:.4f} MC {rates[best]:.4f}; worst {worst}: "
          f"P {pm.probabilities[worst]:.4f} MC {rates[worst]:.4f}; difference {predicted:.4f} vs {simulated:.4f} "
          f"(SE {se:.4f})")
    assert rates[best] >= rates[worst] + predicted - 3 * se
    for k in (best, worst):
        assert vsplan.prediction_agrees(pm.probabilities[k], rates[k], runs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(candidates=0), r"candidates: expected an integer >= 1, got 0"),
    (dict(candidates=-3), r"candidates: expected an integer >= 1"),
    (dict(targets=np.zeros((2, 4, 3))), r"targets: expected shape \(K, 4, 4\), got \(2, 4, 3\)"),
    (dict(targets=np.zeros((0, 4, 4))), r"targets: expected at least one target"),
    (dict(targets="abc"), r"targets: expected"),
    (dict(targets=np.stack([np.eye(4), np.diag([2.0, 1, 1, 1])])), r"targets\[1\]: expected a rigid transform"),
    (dict(targets=np.stack([np.diag([1.0, 1, -1, 1])])), r"targets\[0\]: expected a rigid transform"),
    (dict(targets=np.stack([np.eye(4) + np.eye(4, k=-3)])), r"targets\[0\]: .*last row"),
    (dict(scheduler=42), r"scheduler: expected None"),
    (dict(seed=-1), r"seed: expected an integer >= 0"),
    (dict(q_start=np.zeros(3)), r"q_start: expected 6"),
    (dict(box="box"), r"box: expected a vsplan.ToleranceBox"),
    (dict(threads=1, keep_beliefs=True), r"keep_beliefs: set by probability_map"),
])
def test_bad_input_names_the_argument(setup, kwargs, match):
    sc, model, box, T = setup
    args = dict(model=model, q_start=sc.q_start, box=box, targets=T[:1]) | kwargs
    with pytest.raises(ValueError, match=match):
        vsplan.probability_map(**args)


# --------------------------------------------------------------------------------------
# The scenario's [map] section


def _scenario(**map_keys):
    sc = vsplan.scenario.load_default()
    return sc.replace(**{f"map__{k}": v for k, v in map_keys.items()})


def test_grid_from_counts_and_step():
    sc = _scenario(lower_mm=[0, 100, 200], upper_mm=[20, 140, 200], counts=[3, 5, 1])
    g = mapping.grid_targets(sc)
    assert g.shape == (3, 5, 1) and g.targets.shape == (15, 4, 4)
    np.testing.assert_allclose(g.axes[0], [0.0, 0.01, 0.02])
    np.testing.assert_allclose(g.axes[2], [0.2])
    np.testing.assert_allclose(g.targets[1, :3, 3], [0.0, 0.11, 0.2])    # C order: z, then y, then x
    np.testing.assert_array_equal(g.targets[:, :3, :3], np.repeat(np.asarray(sc.target)[None, :3, :3], 15, axis=0))
    s = mapping.grid_targets(_scenario(lower_mm=[0, 0, 0], upper_mm=[10, 10, 25], step_mm=[5, 10, 10]))
    assert s.shape == (3, 2, 3)
    np.testing.assert_allclose(s.axes[2], [0.0, 0.01, 0.02])


def test_positions_and_facing():
    sc = _scenario(positions_mm=[[0, 500, 300], [100, 450, 250]], orientation="facing", facing_point_mm=[0, 600, 0])
    g = mapping.grid_targets(sc)
    assert g.shape is None and g.targets.shape == (2, 4, 4)
    for T in g.targets:
        R = T[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) > 0
        d = np.array([0, 0.6, 0]) - T[:3, 3]
        np.testing.assert_allclose(R[:, 2], d / np.linalg.norm(d), atol=1e-12)


@pytest.mark.parametrize("keys, match", [
    (dict(lower_mm=[0, 0, 0], upper_mm=[-10, 10, 10], counts=[2, 2, 2]), r"map.upper_mm: an empty region"),
    (dict(lower_mm=[0, 0, 0], upper_mm=[0, 10, 10], counts=[2, 2, 2]), r"map.upper_mm: an empty region"),
    (dict(lower_mm=[0, 0, 0], upper_mm=[10, 10, 10], counts=[2, 0, 2]), r"map.counts"),
    (dict(lower_mm=[0, 0, 0], upper_mm=[10, 10, 10], counts=[2, 1.5, 2]), r"map.counts: expected whole numbers"),
    (dict(lower_mm=[0, 0, 0], upper_mm=[10, 10, 10], counts=[30, 30, 30]), r"map.max_targets: the grid has 27000"),
    (dict(lower_mm=[0, 0, 0], upper_mm=[10, 10, 10], counts=[3, 3, 3], max_targets=20), r"more than map.max_targets = 20"),
    (dict(lower_mm=[0, 0, 0], upper_mm=[10, 10, 10]), r"map.counts: give exactly one"),
    (dict(lower_mm=[0, 0, 0], counts=[2, 2, 2]), r"map.upper_mm: required"),
    (dict(positions_mm=[[0, 0, 0]], counts=[2, 2, 2]), r"map.positions_mm: give either"),
    (dict(positions_mm=[[0, 0, 0]], orientation="facing"), r"map.facing_point_mm: required"),
    (dict(positions_mm=[[0, 0, 0]], orientation="facing", facing_point_mm=[0, 0, 0]), r"at the facing point"),
    (dict(), r"map: the scenario has no \[map\] region"),
])
def test_bad_regions_are_refused(keys, match):
    with pytest.raises(ValueError, match=match):
        mapping.grid_targets(_scenario(**keys))


def test_force_allows_a_large_grid():
    sc = _scenario(lower_mm=[0, 0, 0], upper_mm=[10, 10, 10], counts=[3, 3, 3], max_targets=20)
    assert mapping.grid_targets(sc, force=True).targets.shape == (27, 4, 4)


def test_shipped_map_scenario_loads_and_round_trips():
    sc = vsplan.scenario.load("map_paper")
    g = mapping.grid_targets(sc)
    assert g.shape is not None and 1 <= g.targets.shape[0] <= 200
    again = vsplan.scenario.loads(sc.to_toml(), source="again.toml")
    assert again.raw["map"] == sc.raw["map"]


# --------------------------------------------------------------------------------------
# vsplan map


def _small_map_file(tmp_path, **changes):
    # A small region around the paper's target, every corner reachable.
    sc = vsplan.scenario.load("map_paper").replace(**({"map__lower_mm": [167, 632, 172], "map__upper_mm": [227, 692, 232],
                                                       "map__counts": [2, 2, 1]} | changes))
    return sc.save(tmp_path / "small_map.toml")


def test_cli_map_writes_the_report(tmp_path, capsys):
    import json

    from vsplan import cli

    path = _small_map_file(tmp_path)
    out = tmp_path / "out"
    assert cli.main(["map", str(path), "--json", "--output", str(out), "--quiet"]) == 0
    doc = json.loads(capsys.readouterr().out)
    m = doc["map"]
    assert m["targets"] == 4 and m["grid"] == [2, 2, 1] and 0 <= m["best"] < 4
    assert m["best_probability"] == max(m["probabilities"])
    for name in ("map.json", "map.csv", "map.html", "trajectory.csv", "scenario.toml", "map_slices.png", "map_3d.png"):
        assert (out / name).is_file(), name
    sc = vsplan.scenario.load(path)
    q = vsplan.report.read_trajectory(out / "trajectory.csv", sc.dof, sc.tau)
    np.testing.assert_allclose(q[-1], m["best_trajectory"]["q_goal_rad"])
    np.testing.assert_allclose(np.asarray(sc.robot().fk(q[-1]))[:3, 3], m["best_position_m"], atol=1e-6)
    page = (out / "map.html").read_text()
    assert f"Best target: <b>{m['best']}</b>" in page
    if (out / "plotly.min.js").is_file():     # plotly installed: the interactive view, offline
        assert '<script src="plotly.min.js"></script>' in page and 'id="mapview3d"' in page
    # Human output names the best target.
    assert cli.main(["map", str(path), "--output", str(tmp_path / "out2"), "--quiet"]) == 0
    assert f"best target {m['best']} at" in capsys.readouterr().out


def test_cli_map_refuses_a_large_grid_without_force(tmp_path, capsys):
    from vsplan import cli

    path = _small_map_file(tmp_path, map__counts=[3, 2, 1], map__max_targets=5)
    assert cli.main(["map", str(path), "--output", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "map.max_targets" in err and "--force" in err and not (tmp_path / "o").exists()
    assert cli.main(["map", str(path), "--output", str(tmp_path / "o"), "--quiet", "--force", "--json"]) == 0
    assert len(np.loadtxt(tmp_path / "o" / "map.csv", delimiter=",", skiprows=1, usecols=(0,))) == 6


def test_cli_map_unreachable_scheduler_exits_2(tmp_path, capsys):
    pytest.importorskip("distributed")
    from vsplan import cli

    path = _small_map_file(tmp_path)
    assert cli.main(["map", str(path), "--output", str(tmp_path / "o"), "--quiet",
                     "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "scheduler: cannot connect" in capsys.readouterr().err


def test_the_c_interface_accepts_a_map_section(tmp_path, c_lib):
    """The C side reads the same schema: a scenario with [map] keys builds a controller (the
    values unused there), and a misspelt map key is refused by both readers alike."""
    from conftest import c_create

    sc = vsplan.scenario.load("map_paper")
    q = vsplan.plan(sc.model(), sc.q_start, sc.box(), candidates=1, seed=1).best_trajectory
    traj = vsplan.report.write_trajectory(tmp_path / "t.csv", q, sc.tau)
    ok, msg = c_create(c_lib, vsplan.scenario.default_path().with_name("map_paper.toml"), traj)
    assert ok, msg
    bad = tmp_path / "bad.toml"
    bad.write_text(sc.to_toml().replace("counts = ", "count = "))
    ok, msg = c_create(c_lib, bad, traj)
    assert not ok and "map.count: unknown key" in msg and "map.counts" in msg
    with pytest.raises(vsplan.ScenarioError, match=r"map.count: unknown key"):
        vsplan.scenario.load(bad)
