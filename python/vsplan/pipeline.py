"""The pipeline every command shares: plan -> predict -> check (docs/method.md s.3-6, s.19).

The scenario resolved from what a caller gives, the planner's and the tracker's settings read
from it, one plan with every candidate's belief, one prediction, one closed-loop Monte Carlo,
and the progress shown while they run. :mod:`vsplan.api` (the commands) and
:mod:`vsplan.experiment` (the physics-arm experiment) both build on these, so a command and the
experiment plan and predict the same way.
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, TypeVar

import numpy as np

from vsplan import _core
from vsplan.scenario import Scenario, resolve
from vsplan.validation import tracker_belief, tracker_simulation

__all__ = ["Progress", "SILENT", "engine_busy", "resolve_scenario", "tracker_settings", "limit_kwargs",
           "check_trajectory", "predict", "validity_summary", "check_summary", "check_verdict",
           "orientation_summary", "gaussian_summary", "simulation_summary", "simulate_plan", "plan_kwargs",
           "plan_options", "target_error", "plan_candidates", "FIGURE_POINTS"]

T = TypeVar("T")

#: End points of a Monte Carlo kept for the figures (the first runs; the statistics use all).
FIGURE_POINTS = 20000

# --------------------------------------------------------------------------------------
# Progress on stderr


def _duration(seconds: float) -> str:
    """A time left in words a bar can hold: 42 s, 3 min 05 s, 2 h 07 min."""
    s = int(round(max(seconds, 0.0)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class Progress:
    """Messages and progress bars on stderr. ``bars``: draw bars (meant for a terminal);
    ``messages``: one line per stage. Both off: silent."""

    def __init__(self, *, bars: bool = False, messages: bool = False, stream: Any = None, width: int = 28,
                 counts: bool = False):
        self.bars, self.messages, self.width, self.counts = bars, messages, width, counts
        self.stream = stream if stream is not None else sys.stderr

    def log(self, msg: str) -> None:
        if self.messages:
            print(msg, file=self.stream, flush=True)

    @staticmethod
    def tail(done: int | None, total: int | None, elapsed: float) -> str:
        """What follows a bar: "done/total  pct %  elapsed, time left" when the count is known
        (the time left from the rate so far, once a run is done), the elapsed time alone else."""
        if done is None or not total:
            return f"{elapsed:6.1f} s"
        frac = min(max(done / total, 0.0), 1.0)
        left = "   ? left" if done <= 0 else f"{_duration(elapsed * (total - done) / done):>5s} left"
        return f"{done}/{total} {100 * frac:5.1f} % {elapsed:6.1f} s, {left}"

    def _draw(self, label: str, done: int | None, total: int | None, elapsed: float, tick: int) -> None:
        if done is None or not total:  # indeterminate: a block bouncing along the bar
            pos = tick % (2 * (self.width - 4))
            pos = pos if pos < self.width - 4 else 2 * (self.width - 4) - pos
            bar = " " * pos + "####" + " " * (self.width - 4 - pos)
        else:
            n = int(round(min(max(done / total, 0.0), 1.0) * self.width))
            bar = "#" * n + "." * (self.width - n)
        self.stream.write(f"\r{label[:40]:40s} [{bar}] {self.tail(done, total, elapsed)}\033[K")
        self.stream.flush()

    def _end(self, label: str, elapsed: float) -> None:
        self.stream.write(f"\r{label[:40]:40s} [{'#' * self.width}] done {elapsed:6.1f} s\n")
        self.stream.flush()

    def task(self, label: str, fn: Callable[..., T], *args: Any, stoppable: bool = False, counted: bool = False,
             **kwargs: Any) -> T:
        """Run fn(*args, **kwargs); while it runs (the engine releases the GIL), animate a bar.
        ``stoppable``: fn takes ``stop=`` (a vsplan.StopToken), requested on Ctrl-C so that
        the engine returns within about a second. ``counted``: fn takes ``progress=`` and calls it
        as progress(done, total): the bar fills with it, and without bars (``counts``) a line
        every 10 s says how far it is."""
        self.log(f"{label} ...") if not self.bars else None
        t0 = time.perf_counter()
        state: dict[str, Any] = {"count": (None, None), "said": t0}
        if counted:
            def on_progress(done: int, total: int) -> None:
                state["count"] = (int(done), int(total))
                now = time.perf_counter()
                if not self.bars and self.counts and (now - state["said"] >= 10.0 or done == total):
                    state["said"] = now
                    print(f"{label}: {done} of {total} done, {now - t0:.0f} s", file=self.stream, flush=True)

            kwargs["progress"] = on_progress
        if not self.bars:
            # In the calling thread the engine call itself turns Ctrl-C into a stop.
            out = fn(*args, **kwargs)
            return out
        stop = None
        if stoppable:
            stop = kwargs["stop"] = _core.StopToken()
        box: dict[str, Any] = {}
        # Its own "finished" flag: Thread.join interrupted by Ctrl-C can mark a thread that is still
        # running as stopped (CPython 3.11's tstate-lock handling), so join / is_alive cannot be
        # trusted after a KeyboardInterrupt.
        finished = threading.Event()

        def work() -> None:
            try:
                box["out"] = fn(*args, **kwargs)
            except BaseException as e:  # re-raised in the calling thread
                box["err"] = e
            finally:
                finished.set()

        th = threading.Thread(target=work, daemon=True)
        th.start()
        _ENGINE_CALLS.add(finished)
        tick = 0
        try:
            while not finished.wait(0.1):
                if stop is not None and not counted:   # the engine counts its runs on the token
                    done, total = stop.progress
                    state["count"] = (done, total) if total else (None, None)
                self._draw(label, *state["count"], time.perf_counter() - t0, tick)
                tick += 1
        except KeyboardInterrupt:
            if stop is not None:
                stop.request()
                finished.wait(10.0)   # the engine stops between runs, within about a second
            self.stream.write("\n")
            raise
        finally:
            if finished.is_set():
                _ENGINE_CALLS.discard(finished)
        if "err" in box:
            self.stream.write("\n")
            raise box["err"]
        self._end(label, time.perf_counter() - t0)
        return box["out"]

    def each(self, label: str, items: Iterable[T], *, total: int | None = None) -> Iterator[T]:
        """Iterate with a bar that fills item by item."""
        items = list(items) if total is None else items
        n = total if total is not None else len(items)  # type: ignore[arg-type]
        self.log(f"{label} ...") if not self.bars else None
        t0 = time.perf_counter()
        for i, it in enumerate(items):
            if self.bars:
                self._draw(label, i, n, time.perf_counter() - t0, i)
            yield it
        if self.bars:
            self._end(label, time.perf_counter() - t0)


SILENT = Progress()

# Engine calls still running in a progress bar's worker thread (a Ctrl-C left them behind). The
# interpreter must not shut down under them: its finalisation unwinds such a thread through the
# engine's own threads and the C++ runtime aborts the process (SIGABRT), so the command line ends
# the process at once instead (engine_busy).
_ENGINE_CALLS: set[threading.Event] = set()


def engine_busy() -> bool:
    """Whether an engine call interrupted by Ctrl-C is still running in a worker thread."""
    return any(not done.is_set() for done in _ENGINE_CALLS)


# --------------------------------------------------------------------------------------

# --------------------------------------------------------------------------------------
# The scenario and the shared stages


def resolve_scenario(scenario: Scenario | str | Path | None, *, seed: int | None = None, runs: int | None = None,
                     candidates: int | None = None) -> Scenario:
    """The scenario (vsplan.scenario.resolve) with a command's overrides: its seed, Monte Carlo
    runs and planner candidates where given."""
    sc = resolve(scenario)
    changes: dict[str, Any] = {}
    if seed is not None:
        changes["scenario__seed"] = seed
    if runs is not None:
        changes["montecarlo__runs"] = runs
    if candidates is not None:
        changes["planner__candidates"] = candidates
    return sc.replace(**changes) if changes else sc


def gaussian_summary(mean: np.ndarray, cov: np.ndarray) -> dict:
    return {"final_mean_m": np.asarray(mean), "final_cov_m2": np.asarray(cov),
            "final_std_mm": np.sqrt(np.clip(np.diag(cov), 0, None)) * 1e3}


def simulation_summary(sim: Any, seed: int) -> dict:
    return {
        "runs": int(sim.runs),
        "seed": int(seed),
        "steps": int(sim.steps),
        "successes": int(sim.successes),
        "success_rate": float(sim.success_rate),
        "confidence_interval": list(sim.confidence_interval),
        "diverged": int(sim.diverged),
        "aborted": int(sim.aborted),
        "final_mean_m": np.asarray(sim.final_mean),
        "final_cov_m2": np.asarray(sim.final_cov),
        "final_std_mm": np.sqrt(np.clip(np.diag(np.asarray(sim.final_cov)), 0, None)) * 1e3,
    }


def limit_kwargs(sc: Scenario, *, check_limits: bool = True) -> dict:
    """The arm's limits that every given trajectory is checked against and the tracker
    clips its command to (Scenario.motion_limits), as keywords."""
    speed, accel = sc.motion_limits()
    return {"max_joint_speed": speed, "max_joint_accel": accel, "check_limits": bool(check_limits)}


def tracker_settings(sc: Scenario, *, check_limits: bool = True) -> Any:
    """The scenario's tracker (vsplan.TrackerSettings): Scenario.tracker_settings, kept here by name."""
    return sc.tracker_settings(check_limits=check_limits)


def check_trajectory(sc: Scenario, model: Any, q: np.ndarray, source: str, check_limits: bool) -> None:
    """A given trajectory the arm cannot follow is refused before any work (ValueError
    naming the file, the row, the joint and the limit)."""
    if not check_limits:
        return
    kw = limit_kwargs(sc)
    try:
        _core.check_trajectory_limits(model.robot, q, sc.tau, kw["max_joint_speed"], kw["max_joint_accel"])
    except ValueError as e:
        raise ValueError(f"{source}: {e} (check_limits=False / --no-limit-check to analyse it anyway)") from None


def predict(sc: Scenario, model: Any, box: Any, q_traj: np.ndarray,
             *, check_limits: bool = True, belief: Any = None) -> tuple[Any, dict, list]:
    """LQG-MP along q_traj (docs/method.md s.3-5), or the belief already computed for it (the
    plan's), and the final success probability both ways."""
    if belief is None:
        belief = tracker_belief(model, q_traj, tracker_settings(sc, check_limits=check_limits),
                                check_limits=check_limits)
    mean = np.asarray(belief.ee_mean[-1])
    cov = np.asarray(belief.ee_cov[-1])
    position_box = _core.ToleranceBox(box.center, box.half_width)
    steps = _core.truncation_steps(mean, cov, position_box)
    pred = {
        "steps": int(q_traj.shape[0] - 1),
        "duration_s": float((q_traj.shape[0] - 1) * sc.tau),
        # 3-D or 6-D as the box says (docs/method.md s.11)
        "truncation": float(_core.success_probability(belief, box, method="truncation")),
        "exact": float(_core.success_probability(belief, box, method="exact", seed=sc.seed)),
        "truncation_steps": [{"axis": "xyz"[s.axis], "side": "<= upper" if s.side > 0 else ">= lower",
                              "probability": float(s.probability)} for s in steps],
        "final_state_std_rad": np.sqrt(np.clip(np.diag(np.asarray(belief.state_cov[-1])), 0, None)),
        # docs/method.md s.19: how likely the tracker's corrections clip, abort or gate along the path.
        "validity": validity_summary(belief),
    } | gaussian_summary(mean, cov)
    if box.has_angles:
        pred |= orientation_summary(belief, box, sc.seed)
    if model.has_target_prior:
        # docs/method.md s.12: what the same trajectory predicts when the target is taken as known.
        blind = _core.Model(model.robot, model.camera, model.target, model.joint_noise_std, model.tau)
        b0 = _core.propagate(blind, q_traj, alpha=belief.alpha, beta=belief.beta, P0=sc.P0, check_limits=False)
        pred["target_prior_std"] = np.asarray(model.target_prior_std)
        pred["target_blind_exact"] = float(_core.success_probability(b0, box, method="exact", seed=sc.seed))
    return belief, pred, steps


def validity_summary(belief: Any) -> dict:
    """The prediction's validity for the scenario's tracker (docs/method.md s.19)."""
    v = belief.validity
    return {} if v is None else dict(v.as_dict())


def check_summary(check: dict | None) -> dict:
    """The closed-loop check of a plan (docs/method.md s.19) as the reports carry it."""
    if check is None:
        return {"runs": 0}
    return dict(check) | {"confidence_interval": list(check["confidence_interval"])}


def check_verdict(check: dict) -> str:
    """One line: predicted against simulated, and whether they agree (docs/method.md s.15, s.19)."""
    if not check or not check.get("runs"):
        return "closed-loop check: off (--check 0)"
    lo, hi = check["confidence_interval"]
    verdict = "AGREES" if check["agrees"] else "DOES NOT AGREE: the prediction does not hold for this plan"
    line = (f"closed-loop check: predicted {100 * check['predicted']:.1f} %, simulated {100 * check['success_rate']:.1f} % "
            f"({check['successes']} of {check['runs']} runs, 95 % {100 * lo:.1f} to {100 * hi:.1f} %, seed "
            f"{check['seed']}): {verdict}")
    if len(check.get("tries", [])) > 1 or not check["agrees"]:
        line += f"\n    what the planner did: {check.get('summary', '')}" if check.get("summary") else ""
    return line


def orientation_summary(belief: Any, box: Any, seed: int) -> dict:
    """The 6-D numbers of a box with angle limits (docs/method.md s.11): the position-only
    probabilities beside them, the final rotation error's mean and spread against the limits."""
    position_box = _core.ToleranceBox(box.center, box.half_width)
    m6, c6 = belief.pose_stats(-1, box.orientation)
    m6, c6 = np.asarray(m6), np.asarray(c6)
    steps6 = _core.truncation_steps(m6, c6, box)
    axes = ["x", "y", "z", "rx", "ry", "rz"]
    return {
        "exact_position": float(_core.success_probability(belief, position_box, method="exact", seed=seed)),
        "truncation_position": float(_core.success_probability(belief, position_box, method="truncation")),
        "half_angle_rad": np.asarray(box.half_angle),
        "final_rotation_error_mean_rad": m6[3:],
        "final_rotation_error_std_rad": np.sqrt(np.clip(np.diag(c6)[3:], 0, None)),
        "final_pose_cov": c6,
        "truncation_steps_pose": [{"axis": axes[s.axis], "side": "<= upper" if s.side > 0 else ">= lower",
                                   "probability": float(s.probability)} for s in steps6],
    }


def simulate_plan(sc: Scenario, model: Any, box: Any, belief: Any, runs: int, seed: int, traces: bool,
              *, check_limits: bool = True, stop: Any = None):
    """The Monte Carlo of the scenario's tracker on the belief's trajectory, with its gains."""
    # Only what is reported is kept: the traces drawn and a bounded sample of end points.
    # An uncertain target (docs/method.md s.12): each run's true target drawn from the prior, or the
    # scenario's fixed [target] offset.
    return tracker_simulation(model, belief, box, runs, seed, tracker_settings(sc, check_limits=check_limits),
                              threads=sc.threads, keep_traces=sc.traces if traces else False,
                              keep_runs=FIGURE_POINTS, stop=stop, target_offset=sc.target_offset_transform())


def plan_kwargs(sc: Scenario, *, check_runs: int | None = None) -> dict:
    kw: dict[str, Any] = dict(candidates=sc.candidates, seed=sc.seed, alpha=sc.alpha, beta=sc.beta,
                              threads=sc.threads, probability_seed=sc.seed, keep_beliefs=True,
                              check_runs=sc.check_runs if check_runs is None else int(check_runs),
                              settings=tracker_settings(sc), **plan_options(sc))
    if sc.goal == "goal_deg":
        kw["q_goal"] = sc.q_goal
    return kw


def target_error(sc: Scenario, message: str) -> str:
    """An engine message about the model's target ("model.target: ...", e.g. an unreachable
    capture pose) said of the scenario: its file and the [target] keys that set the target.
    Other messages are returned as they are."""
    head = "model.target: "
    if not message.startswith(head):
        return message
    given = [f"target.{k}" for k in ("xyz_m", "rpy_deg", "goal_deg") if k in sc.raw.get("target", {})]
    return f"{sc.source}: {' and '.join(given) or 'target'}: {message[len(head):]}"


def plan_candidates(sc: Scenario, model: Any, box: Any, progress: Progress,
             *, check_runs: int | None = None) -> tuple[Any, dict, list, list]:
    """Plan and rank; every candidate's belief and both probabilities; the chosen plan checked in
    closed loop (docs/method.md s.19; check_runs None: the scenario's planner.check_runs)."""
    kw = plan_kwargs(sc, check_runs=check_runs)
    label = f"planning {sc.candidates} candidates" + (f", checking in {kw['check_runs']} runs" if kw["check_runs"] else "")
    try:
        plan = progress.task(label, _core.plan, model, sc.q_start, box, **kw)
    except ValueError as e:
        raise ValueError(target_error(sc, str(e))) from None
    cands = [np.asarray(c) for c in plan.candidates]
    probs = np.asarray(plan.probabilities, dtype=float)
    beliefs = list(plan.beliefs)
    other_method = "truncation" if sc.method == "exact" else "exact"
    other = [float(_core.success_probability(b, box, method=other_method, seed=sc.seed)) for b in beliefs]
    best = int(plan.best)
    ranking = [int(i) for i in plan.ranking]
    info = {
        "count": len(cands),
        "best": best,
        "method": sc.method,
        "probabilities": probs,
        f"probabilities_{other_method}": np.asarray(other),
        "ranking": ranking,
        "steps": [int(c.shape[0] - 1) for c in cands],
        "durations_s": [float((c.shape[0] - 1) * sc.tau) for c in cands],
        "path_lengths_rad": [float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum()) for c in cands],
        "q_goal_rad": cands[best][-1],
    }
    info |= {"sources": list(plan.sources), "goal_index": [int(g) for g in plan.goal_index],
             "goals_rad": np.asarray(plan.goals), "planner_runs": int(plan.planner_runs),
             "planner_failures": int(plan.planner_failures), "duplicates": int(plan.duplicates),
             "visibility_refused": int(plan.visibility_refused),
             "rejected": list(plan.rejected),
             # docs/method.md s.19: room to correct, and the prediction's own validity
             "limit_fraction": sc.limit_fraction,
             "speed_fraction": np.asarray(plan.speed_fraction), "accel_fraction": np.asarray(plan.accel_fraction),
             "clip_probabilities": np.asarray(plan.clip_probabilities),
             "no_room": [bool(x) for x in plan.no_room],
             "check": check_summary(plan.check),
             # docs/method.md s.20: the actuator and the hold at the goal the prediction covers
             "actuator": sc.actuator_kind, "hold_steps": int(plan.hold_steps),
             "hold_s": float(plan.hold_steps * sc.tau)}
    return plan, info, cands, beliefs


def plan_options(sc: Scenario) -> dict:
    """The scenario's planner settings (planner, method, P0, visibility, the arm's limits): what
    `vsplan plan` gives vsplan.plan and vsplan.probability_map gives each target's plan."""
    kw: dict[str, Any] = dict(planner=sc.planner, method=sc.method, P0=sc.P0, limit_fraction=sc.limit_fraction)
    if sc.require_visible_s > 0:
        kw["require_visible_s"] = sc.require_visible_s
    if sc.hold_s is not None:
        kw["hold_s"] = sc.hold_s
    if sc.max_joint_speed is not None:
        kw["max_joint_speed"] = sc.max_joint_speed
    if sc.max_joint_accel is not None:
        kw["max_joint_accel"] = sc.max_joint_accel
    return kw
