"""The planner's visibility requirement (docs/method.md s.7, s.10): with require_visible_s the
target must be visible at the nominal over the last seconds of every candidate; a candidate
that loses it there is refused and replaced, the plan counts the refusals; with the option
off (0, the default) nothing changes. Through vsplan.plan, the scenario key
planner.require_visible_s and `vsplan plan`."""

from __future__ import annotations

import json

import numpy as np
import pytest

import vsplan
from vsplan.scenario import ScenarioError

from test_point_scenario import points_text

TURN = np.radians([12.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # joint 1 turned: the marker starts out of the image


@pytest.fixture(scope="module")
def vscene():
    sc = vsplan.scenario.loads(points_text(), source="points.toml")
    model = sc.model()
    box = vsplan.ToleranceBox(sc.box_center, np.full(3, 0.0015))
    kw = dict(q_goal=sc.q_goal, candidates=6, seed=1, threads=2, max_joint_speed=sc.max_joint_speed, alpha=sc.alpha,
              beta=sc.beta)
    return sc, model, box, sc.q_goal + TURN, kw


def _seen(model, q_traj):
    return np.array([model.camera.visible(model.robot, q, model.target) for q in q_traj])


def _tail_seen(model, q_traj, seconds):
    l = len(q_traj) - 1
    first = max(1, l - int(np.floor(seconds / model.tau + 1e-9)))
    return bool(_seen(model, q_traj)[first:].all())


def _same(a, b):
    assert len(a) == len(b) and a.sources == b.sources and a.best == b.best
    np.testing.assert_array_equal(a.probabilities, b.probabilities)
    for x, y in zip(a.candidates, b.candidates):
        np.testing.assert_array_equal(x, y)


def test_off_changes_nothing(vscene):
    sc, model, box, q_start, kw = vscene
    base = vsplan.plan(model, q_start, box, **kw)
    off = vsplan.plan(model, q_start, box, require_visible_s=0.0, **kw)
    _same(base, off)
    assert base.visibility_refused == 0 and off.visibility_refused == 0
    assert not any("require_visible_s" in r for r in base.rejected)
    # The straight line sees the marker over its last k steps only: a requirement of k - 1
    # periods refuses nothing and changes nothing either.
    seen = _seen(model, base.candidates[0])
    k = len(seen) - 1 - int(np.flatnonzero(~seen)[-1])
    assert base.sources[0] == "straight" and 2 <= k < len(seen)
    met = vsplan.plan(model, q_start, box, require_visible_s=(k - 1) * sc.tau, **kw)
    assert met.visibility_refused == 0
    _same(base, met)


def test_a_candidate_that_loses_the_target_near_the_end_is_refused(vscene):
    sc, model, box, q_start, kw = vscene
    need = 1.0  # s
    base = vsplan.plan(model, q_start, box, **kw)
    losing = [c for c in base.candidates if not _tail_seen(model, c, need)]
    assert len(losing) >= 2, "the unconstrained plan should have candidates without the target in their last 1 s"
    # One of them loses the marker on the way and finds it again before the end.
    gaps = [c for c in losing if np.diff(_seen(model, c).astype(int)).min() < 0]
    assert gaps, "expected a candidate that loses the target after having seen it"

    p = vsplan.plan(model, q_start, box, require_visible_s=need, **kw)
    assert len(p) == kw["candidates"]
    assert all(_tail_seen(model, c, need) for c in p.candidates)
    assert p.visibility_refused >= len(losing)
    refusals = [r for r in p.rejected if "refused: the target is not visible" in r]
    assert len(refusals) == p.visibility_refused
    assert refusals[0].startswith("candidate from straight to goal 0") and "require_visible_s" in refusals[0]
    for c in losing:  # none of the refused trajectories is returned
        assert not any(x.shape == c.shape and np.array_equal(x, c) for x in p.candidates)
    # The plan's own beliefs agree: updates at every step of the required tail.
    b = vsplan.plan(model, q_start, box, require_visible_s=need, keep_beliefs=True, **kw).beliefs
    k = int(np.floor(need / sc.tau + 1e-9))
    assert all(np.asarray(x.visible)[-k - 1:].all() for x in b)
    # Deterministic, whatever the thread count.
    _same(p, vsplan.plan(model, q_start, box, require_visible_s=need, **(kw | {"threads": 1})))


def test_nothing_left_and_bad_values_are_named(vscene):
    _, model, box, q_start, kw = vscene
    # Longer than every candidate: each must see the target from step 1, which none does.
    with pytest.raises(RuntimeError, match="require_visible_s"):
        vsplan.plan(model, q_start, box, require_visible_s=100.0, max_attempts=4, **kw)
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="require_visible_s"):
            vsplan.plan(model, q_start, box, require_visible_s=bad, **kw)


def test_the_scenario_key_reaches_the_planner(tmp_path):
    from vsplan import api, pipeline

    sc = vsplan.scenario.loads(points_text(), source="points.toml")
    assert sc.require_visible_s == 0.0 and "require_visible_s" not in pipeline.plan_kwargs(sc)
    assert sc.raw["planner"]["require_visible_s"] == 0.0
    start = [round(float(np.degrees(v)), 6) for v in sc.q_goal + TURN]
    on = sc.replace(planner__require_visible_s=1.0, planner__candidates=4, planner__goal="goal_deg",
                    start__q_deg=start)
    assert on.require_visible_s == 1.0 and pipeline.plan_kwargs(on)["require_visible_s"] == 1.0
    # Written back out and read again.
    again = vsplan.scenario.loads(on.to_toml(), source="again.toml")
    assert again.require_visible_s == 1.0
    for bad in (-1.0, "soon"):
        with pytest.raises(ScenarioError, match="planner.require_visible_s"):
            sc.replace(planner__require_visible_s=bad)
    # `vsplan plan` through the scenario file: the refusals in plan.json.
    path = tmp_path / "points.toml"
    on.save(path)
    from vsplan import cli

    out = tmp_path / "out"
    assert cli.main(["plan", str(path), "--output", str(out), "--quiet", "--json"]) == 0
    doc = json.loads((out / "plan.json").read_text())
    assert doc["plan"]["visibility_refused"] >= 1 and doc["plan"]["count"] == 4
    off = api.run_plan(on.replace(planner__require_visible_s=0.0), output=tmp_path / "off")
    assert off["plan"]["visibility_refused"] == 0
