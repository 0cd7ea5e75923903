"""Re-planning online, simulated (vsplan.simulate_replanning, docs/method.md s.18).

The controller itself is :class:`vsplan.control.ReplanningController` (re-exported here): a
capture controller that re-plans every ``period`` seconds from its current estimate. This module
runs it on simulated arms, beside the fixed first plan on the same arms, and scores both as the
engine's Monte Carlo does (vsplan.stats.captured, vsplan.stats.wilson_interval).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vsplan import _core
from vsplan.arm import SimulatedArm
from vsplan.control import ReplanningController, Switch
from vsplan.execution import execute
from vsplan.stats import captured, wilson_interval

__all__ = ["ReplanningController", "Switch", "ReplanningSimulation", "simulate_replanning"]


@dataclass
class ReplanningSimulation:
    """A Python-level Monte Carlo of the re-planning controller beside the fixed plan it starts
    from, on the same simulated arms (vsplan.simulate_replanning)."""

    runs: int
    successes: int
    success_rate: float
    confidence_interval: tuple
    fixed_successes: int
    fixed_success_rate: float
    fixed_confidence_interval: tuple
    replans: np.ndarray            # (runs,) switches in each run
    switch_steps: list             # per run, the steps at which it switched
    final_positions: np.ndarray    # (runs, 3) tool positions at the end, re-planning
    fixed_final_positions: np.ndarray
    initial_probability: float     # the first plan's prediction

    @property
    def paired_difference(self) -> tuple[float, float]:
        """(mean, standard error) of re-planning's success minus the fixed plan's, run by run."""
        d = self._diff
        return float(d.mean()), float(d.std(ddof=1) / np.sqrt(d.size)) if d.size > 1 else 0.0

    _diff: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]


def simulate_replanning(model: Any, q_start: Any, box: Any, runs: int, *, seed: int = 0, plan_seed: int = 0,
                        target_offset: Any = None, progress: Any = None, stop: Any = None,
                        **controller: Any) -> ReplanningSimulation:
    """Run ``runs`` captures with a ReplanningController (seed ``plan_seed``, keywords ``controller``; wait=True) on
    vsplan.arm.SimulatedArm(model, seed, run=r, target_offset=target_offset) through vsplan.execute, and the
    same arms with a CaptureController on the controller's first plan: the simulated success of both, paired
    (docs/method.md s.18). Both are judged against the run's true target (s.12; drawn from the model's target
    prior unless target_offset (4, 4) fixes it). Slow (a re-plan every period of every run): meant for hundreds
    of runs. ``progress(done, total)`` is called after each run; a requested ``stop`` (a
    vsplan.StopToken) ends it between runs with KeyboardInterrupt, as the engine's Monte Carlos."""
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ValueError(f"runs: expected an integer >= 1, got {runs!r}")
    if "seed" in controller:
        raise ValueError("seed: the Monte Carlo's; give the controller's as plan_seed")
    # A simulation, as vsplan.simulate: it runs without limits when the settings give none.
    controller = {"wait": True, "unlimited": True} | controller | {"seed": plan_seed}
    ok, fixed_ok, replans, steps, ends, fixed_ends = [], [], [], [], [], []
    first = None
    for r in range(int(runs)):
        if stop is not None and stop.requested:
            raise KeyboardInterrupt("stopped on request")
        if progress is not None:
            progress(r, int(runs))
        rc = ReplanningController(model, q_start, box, **controller)
        first = rc if first is None else first
        arm = SimulatedArm(model, seed=seed, run=r, target_offset=target_offset)
        execute(arm, rc)
        rc.close()
        T = arm.tool_pose_from_target()   # the true pose, as the Monte Carlo scores it; an aborted run fails
        ok.append(captured(box, T, aborted=rc.aborted))
        ends.append(T[:3, 3].copy())
        replans.append(rc.replans)
        steps.append([s.step for s in rc.switches])
        cc = _core.CaptureController(model, rc.initial_trajectory, rc.alpha, rc.beta, settings=rc.settings,
                                     unlimited=rc.unlimited)
        arm = SimulatedArm(model, seed=seed, run=r, target_offset=target_offset)
        execute(arm, cc)
        T = arm.tool_pose_from_target()
        fixed_ok.append(captured(box, T, aborted=cc.aborted))
        fixed_ends.append(T[:3, 3].copy())
    if progress is not None:
        progress(int(runs), int(runs))
    n, k, kf = int(runs), int(sum(ok)), int(sum(fixed_ok))
    out = ReplanningSimulation(runs=n, successes=k, success_rate=k / n, confidence_interval=wilson_interval(k, n),
                               fixed_successes=kf, fixed_success_rate=kf / n,
                               fixed_confidence_interval=wilson_interval(kf, n), replans=np.asarray(replans),
                               switch_steps=steps, final_positions=np.asarray(ends),
                               fixed_final_positions=np.asarray(fixed_ends),
                               initial_probability=first.initial_probability)
    out._diff = np.asarray(ok, dtype=float) - np.asarray(fixed_ok, dtype=float)
    return out
