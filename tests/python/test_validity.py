"""A number that holds (docs/method.md s.15, s.19): the agreement rule two-sided on the
prediction, the prediction's validity against the closed loop, candidates timed with room to
correct, and every chosen plan checked in closed loop from Python, the CLI and the reports."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan import api, pipeline, scenario


def test_agreement_rule_is_two_sided_on_the_prediction():
    # The C++ example of docs/cpp.md: 198 of 200 against 0.968 agrees, as 189 of 200 does.
    assert vsplan.prediction_agrees(0.968, 0.99, 200)
    assert vsplan.prediction_agrees(0.968, 0.946, 200)
    p, n = 0.9, 400
    tol = vsplan.agreement_tolerance(p, n)
    assert tol == pytest.approx(max(0.01, 3 * math.sqrt(p * (1 - p) / n)), rel=1e-15)
    for sign in (+1, -1):
        assert vsplan.prediction_agrees(p, p + sign * (tol - 1e-9), n)
        assert not vsplan.prediction_agrees(p, p + sign * (tol + 1e-9), n)
    # the one-point floor at both tails
    assert vsplan.agreement_tolerance(0.0, 10**6) == 0.01
    assert vsplan.agreement_tolerance(1.0, 10**6) == 0.01
    assert vsplan.prediction_agrees(1.0, 0.991, 1000) and not vsplan.prediction_agrees(1.0, 0.989, 1000)
    with pytest.raises(ValueError, match="predicted"):
        vsplan.agreement_tolerance(1.2, 10)


@pytest.fixture(scope="module")
def paper():
    sc = scenario.load("paper")
    return sc, sc.model(), sc.box()


def test_validity_counts_the_closed_loops_clips(paper):
    """The correction's spread per step against the commands an unlimited tracker sends on the
    simulated arm (vsplan.execute), and the expected clips against the count."""
    sc, model, box = paper
    speed, accel = vsplan.default_motion_limits(sc.dof)
    speed, accel = np.asarray(speed), np.asarray(accel)
    q = vsplan.time_parameterize(np.vstack([sc.q_start, sc.q_goal if sc.q_goal is not None else sc.q_start + 0.2]),
                                 sc.tau, max_joint_speed=speed, max_joint_accel=accel)
    settings = vsplan.TrackerSettings(alpha=sc.alpha, beta=sc.beta, max_joint_speed=speed, max_joint_accel=accel)
    belief = vsplan.propagate(model, q, alpha=sc.alpha, beta=sc.beta, settings=settings)
    v = belief.validity
    assert isinstance(v, vsplan.Validity)
    assert belief.clip_probability == v.clip_probability
    assert v.speed_clip.shape == (belief.steps, sc.dof)
    free = vsplan.TrackerSettings(alpha=sc.alpha, beta=sc.beta, gate_threshold=math.inf, abort_deviation=math.inf,
                                  check_limits=False)
    runs = 300
    ub = np.zeros((runs, belief.steps, sc.dof))
    clips = 0
    u_nom = np.diff(q, axis=0) / sc.tau
    for r in range(runs):
        arm = vsplan.arm.SimulatedArm(model, seed=11, run=r)
        log = vsplan.execute(arm, vsplan.CaptureController(model, q, settings=free, unlimited=True))
        u = np.asarray(log.u)[: belief.steps]
        ub[r] = u - u_nom
        du = np.diff(np.vstack([np.zeros(sc.dof), u]), axis=0)
        clips += int(np.sum((np.abs(u) > speed) | (np.abs(du) > accel * sc.tau)))
    sd = ub.std(axis=0)
    ref = np.asarray(v.correction_std)
    mask = ref > 1e-9
    assert mask.sum() > ref.size // 2
    ratio = sd[mask] / ref[mask]
    assert np.median(np.abs(ratio - 1)) < 0.06 and np.percentile(np.abs(ratio - 1), 95) < 0.2
    assert clips / runs == pytest.approx(v.expected_clips, rel=0.15)


def test_plan_leaves_room_and_checks_the_chosen_plan(paper):
    sc, model, box = paper
    kw = pipeline.plan_kwargs(sc, check_runs=1000) | {"candidates": 6}
    p = vsplan.plan(model, sc.q_start, box, **kw)
    assert np.all(np.asarray(p.accel_fraction) <= 0.75 + 1e-12)
    assert len(p.validity) == len(p.candidates) == len(p.clip_probabilities)
    c = p.check
    assert c["runs"] == 1000 and c["candidate"] == p.best
    assert c["agrees"] == vsplan.prediction_agrees(c["predicted"], c["success_rate"], c["runs"])
    assert c["agrees"], c["summary"]
    # Ranking: no candidate likely to clip above one that fits.
    clipping = [p.late_clip_probabilities[i] > 0.5 for i in p.ranking]
    assert clipping == sorted(clipping)
    # The check off: no Monte Carlo, the same candidates.
    q = vsplan.plan(model, sc.q_start, box, **(kw | {"check_runs": 0}))
    assert q.check is None
    np.testing.assert_array_equal(np.asarray(q.candidates[0]), np.asarray(p.candidates[0]))


def test_a_fixed_limit_fraction_is_the_nominal_peak(paper):
    sc, model, box = paper
    p = vsplan.plan(model, sc.q_start, box, **(pipeline.plan_kwargs(sc, check_runs=0) | {"candidates": 3,
                                                                                    "limit_fraction": 0.5}))
    np.testing.assert_allclose(np.asarray(p.accel_fraction), 0.5)
    for v in p.validity:
        assert np.max(v.peak_accel_fraction) <= 0.5 + 1e-6
        assert np.max(v.peak_speed_fraction) <= 0.5 + 1e-6
    with pytest.raises(ValueError, match="limit_fraction"):
        vsplan.plan(model, sc.q_start, box, candidates=2, limit_fraction=1.5, check_runs=0)


def test_cli_plan_prints_the_verdict_and_writes_the_check(tmp_path, capsys):
    from vsplan.cli import main

    assert main(["plan", "paper", "--seed", "5", "--candidates", "4", "--check", "800", "-o", str(tmp_path / "p"),
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "closed-loop check: predicted" in out
    doc = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert doc["check"]["runs"] == 800 and isinstance(doc["check"]["agrees"], bool)
    assert "clip_probability" in doc["prediction"]["validity"]
    assert main(["plan", "paper", "--check", "-1", "-o", str(tmp_path / "q"), "--quiet"]) == 2


def test_evaluate_checks_a_given_trajectory(tmp_path):
    sc = scenario.load("paper")
    q = vsplan.plan(sc.model(), sc.q_start, sc.box(), **(pipeline.plan_kwargs(sc, check_runs=0) | {"candidates": 2}))
    doc = api.run_evaluate(sc, tmp_path / "e", trajectory=np.asarray(q.best_trajectory), check=500)
    assert doc["check"]["runs"] == 500
    assert doc["check"]["agrees"] == vsplan.prediction_agrees(doc["check"]["predicted"], doc["check"]["success_rate"],
                                                              500)
    assert api.run_evaluate(sc, tmp_path / "f", trajectory=np.asarray(q.best_trajectory), check=0)["check"] == {"runs": 0}


def test_report_flags_a_disagreement_in_red():
    from vsplan import report

    doc = {"check": {"runs": 1000, "predicted": 0.97, "success_rate": 0.75, "agrees": False, "summary": "x"}}
    page = report.verdict_html(doc)
    assert "disagrees" in page and "DOES NOT AGREE" in page
    ok = report.verdict_html({"check": {"runs": 1000, "predicted": 0.97, "success_rate": 0.968, "agrees": True}})
    assert "agrees" in ok and "DOES NOT" not in ok


def test_the_execution_log_records_the_tracker_it_ran(paper, tmp_path):
    """What ran on the arm is in the log (docs/method.md s.19: the experiment reads it back)."""
    sc, model, box = paper
    q = vsplan.plan(model, sc.q_start, box, **(pipeline.plan_kwargs(sc, check_runs=0) | {"candidates": 2}))
    settings = api.tracker_settings(sc)
    log = vsplan.execute(vsplan.arm.SimulatedArm(model, seed=1),
                         vsplan.CaptureController(model, np.asarray(q.best_trajectory), settings=settings),
                         log_path=tmp_path / "run.csv")
    t = log.tracker
    np.testing.assert_allclose(t["max_joint_speed_rad_s"], np.broadcast_to(settings.max_joint_speed, (sc.dof,)))
    np.testing.assert_allclose(t["max_joint_accel_rad_s2"], np.broadcast_to(settings.max_joint_accel, (sc.dof,)))
    assert t["abort_deviation_rad"] == settings.abort_deviation and t["alpha"] == sc.alpha
    assert vsplan.ExecutionLog.read_tracker(tmp_path / "run.csv") == t


def test_the_seed_sweep_script_runs(tmp_path):
    """scripts/sweep_seeds.py, the check of the note's tables, in a quick mode (2 seeds, few runs)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scripts" / "sweep_seeds.py"
    spec = importlib.util.spec_from_file_location("sweep_seeds", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.seeds_from("1-3,7") == [1, 2, 3, 7]
    out = mod.sweep("paper", [1, 2], runs=2000, check=500, candidates=4)
    assert out["seeds"] == 2 and len(out["rows"]) == 2
    for r in out["rows"]:
        assert r["agrees"] == vsplan.prediction_agrees(r["predicted"], r["simulated"], 2000)
        assert r["check_runs"] == 500
    assert out["disagree_unflagged"] == []


SWEEPS = sorted((Path(__file__).resolve().parents[1] / "data" / "scenarios" / "sweeps").glob("*.toml"))


@pytest.mark.parametrize("path", SWEEPS, ids=lambda p: p.stem)
def test_scenarios_not_shipped_plan_and_agree_with_their_check(path):
    """Other arms, cameras and boxes (the note's seed sweeps ran them at 20000 runs): each plans, and
    its chosen plan agrees with a short closed-loop check."""
    sc = scenario.load(path)
    p = vsplan.plan(sc.model(), sc.q_start, sc.box(), **(pipeline.plan_kwargs(sc, check_runs=600) | {"candidates": 3}))
    assert p.check["agrees"], p.check["summary"]


def test_scenario_tracker_settings_is_the_api_one():
    """API.md: sc.tracker_settings() is the scenario's tracker; vsplan.api.tracker_settings(sc) stays."""
    sc = scenario.load("uncertain_target")
    a, b = sc.tracker_settings(), api.tracker_settings(sc)
    for f in ("alpha", "beta", "gate_threshold", "abort_deviation"):
        assert getattr(a, f) == getattr(b, f)
    np.testing.assert_array_equal(np.broadcast_to(a.max_joint_speed, (sc.dof,)), np.radians([20, 20, 20, 30, 30, 30]))
    np.testing.assert_array_equal(np.broadcast_to(a.max_joint_accel, (sc.dof,)), np.radians([60, 60, 60, 90, 90, 90]))
    assert a.abort_deviation == pytest.approx(sc.abort_deviation)
