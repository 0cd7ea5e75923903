"""vsplan.stats: the one success test, the one Wilson interval, the seed hash; and the PBVS
controller's choice on a lost target (vsplan.control.PbvsController's docstring)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vsplan
from vsplan import stats
from vsplan.arm import SimulatedArm


@pytest.mark.parametrize("k, n", [(0, 1), (1, 1), (0, 50), (50, 50), (1, 3), (17, 40), (713, 1000), (5, 2000)])
def test_wilson_interval_solves_the_score_equation(k, n):
    """Independent of the formula's rearrangement: each bound p that is not clamped at 0 or 1
    solves the score equation (k/n - p)^2 n = z^2 p (1 - p), the lower below k/n, the upper above."""
    lo, hi = stats.wilson_interval(k, n)
    z = stats.Z95
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    for p, inner in ((lo, k > 0), (hi, k < n)):
        if inner:
            assert (k / n - p) ** 2 * n == pytest.approx(z * z * p * (1 - p), rel=1e-9, abs=1e-15)
    assert (lo == 0.0) == (k == 0) and (hi == 1.0) == (k == n)
    assert stats.wilson_interval(k, 0) == (0.0, 1.0)


def test_wilson_interval_is_the_engines(scene):
    """The Python interval (the experiment's and the re-planning Monte Carlo's) is the one the
    engine's Monte Carlo reports (Simulation.confidence_interval)."""
    sc, model, q = scene
    for runs, seed in ((40, 1), (300, 2)):
        sim = vsplan.simulate(model, q, sc.box(), runs, seed=seed, settings=sc.tracker_settings())
        assert stats.wilson_interval(int(sim.successes), int(sim.runs)) == pytest.approx(
            tuple(sim.confidence_interval), abs=1e-12)


def test_captured_is_pose_aware_and_fails_an_aborted_run():
    c = np.array([0.2, 0.6, 0.3])
    flat = vsplan.ToleranceBox(c, np.full(3, 0.002))
    angled = vsplan.ToleranceBox(c, np.full(3, 0.002), half_angle=np.full(3, math.radians(1.0)))
    T = np.eye(4)
    T[:3, 3] = c + 0.001
    tilted = T.copy()
    a = math.radians(3.0)
    tilted[:3, :3] = [[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]]
    assert stats.captured(flat, T) and stats.captured(angled, T)
    assert stats.captured(flat, tilted) and not stats.captured(angled, tilted)   # the rotation error counts
    assert not stats.captured(flat, T, aborted=True)
    far = T.copy()
    far[0, 3] += 0.01
    assert not stats.captured(flat, far)
    with pytest.raises(ValueError, match="tool_pose"):
        stats.captured(flat, np.eye(3))


def test_splitmix64_is_the_maps_seed_hash():
    # The reference value of splitmix64's first output from state 0 (Vigna's splitmix64.c).
    assert stats.splitmix64(0) == 0xE220A8397B1DCDAF
    assert vsplan.mapping.target_seed(3, 5) == stats.splitmix64(stats.splitmix64(3 ^ 0x6D61705F73656564) + 5) >> 1


def test_pbvs_holds_still_without_a_measurement_and_the_watchdog_ends_a_lost_run(scene):
    """PbvsController's choice (its docstring): a period without a measurement commands zero and
    counts; losing the target for good is execute's watchdog's to end, and such a run fails."""
    sc, model, _ = scene
    arm = SimulatedArm(model, seed=0, q0=sc.q_start)
    pc = vsplan.PbvsController(model, arm, sc.q_start, steps=50, unlimited=True)
    assert isinstance(pc, vsplan.Controller)
    assert np.all(pc.step(None) == 0.0) and pc.t == 1 and not pc.done
    assert np.all(pc.step(np.full(6, np.nan)) == 0.0) and pc.t == 2 and pc.last_status["invalid"]
    # The camera drops every frame from the third on: the watchdog stops the arm after max_stale.
    arm = SimulatedArm(model, seed=0, dropout_steps=range(2, 1000))
    log = vsplan.execute(arm, vsplan.PbvsController(model, arm, sc.q_start, steps=50, unlimited=True), max_stale=4)
    assert log.stop_reason.startswith("watchdog") and log.periods < 50
    assert not stats.captured(sc.box(), arm.tool_pose_from_target(), aborted=log.stop_reason.startswith("watchdog"))
