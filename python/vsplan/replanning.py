"""Re-planning online (vsplan.ReplanningController, docs/method.md s.18).

A capture controller that, every ``period`` seconds, plans ``candidates`` continuations of the
capture from its current estimate and covariance in a worker thread, and switches to the best of
them at the next period boundary when its predicted success beats that of the trajectory it is
following by ``margin``. A step never plans; with ``wait=False`` (for an arm) it never waits either:
a plan that is not ready at its boundary is dropped. ``wait=True`` (simulated arms, the tests)
waits at the boundary, so the runs are reproducible.

vsplan's trajectories move rest to rest between waypoints (vsplan.time_parameterize), so a new
plan cannot take over in mid-motion without a jump in velocity. A re-plan therefore keeps the
current trajectory up to its next point of (near) rest after the switching boundary and plans
from there: the spliced trajectory has the current one's velocities up to that point and the new
plan's after it.
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vsplan import _core
from vsplan.mapping import _splitmix64

__all__ = ["ReplanningController", "Switch", "ReplanningSimulation", "simulate_replanning"]


@dataclass(frozen=True)
class Switch:
    """One switch to a re-planned trajectory."""

    step: int              # control period at which the new trajectory took over
    time_s: float
    probability_before: float   # predicted success of the rest of the old trajectory
    probability_after: float    # predicted success of the new one (same start, same covariance)
    splice_step: int       # the old trajectory's row (near rest) where the new plan starts, in periods from the switch


@dataclass
class _Proposal:
    start: int                 # global step at which it may take over
    q_traj: np.ndarray | None  # the spliced trajectory from that step, None: nothing better to offer
    p_new: float
    p_cur: float
    splice: int
    error: str = ""
    model: Any = None          # an uncertain target: the model re-centred on the believed target
    estimate: np.ndarray | None = None   # the estimate [joints; target error] it was planned from


def _moved_box(box: Any, D: np.ndarray) -> Any:
    """The tolerance box carried by the rigid motion D (4, 4): its centre and its orientation."""
    c = D[:3, :3] @ np.asarray(box.center) + D[:3, 3]
    if getattr(box, "half_angle", None) is None:
        return _core.ToleranceBox(c, np.asarray(box.half_width))
    return _core.ToleranceBox(c, np.asarray(box.half_width), half_angle=np.asarray(box.half_angle),
                              orientation=D[:3, :3] @ np.asarray(box.orientation))


def _mean_end_pose(model: Any, belief: Any, traj: np.ndarray, row: int, est: np.ndarray, d_est: np.ndarray,
                   u_prev: np.ndarray, settings: Any) -> np.ndarray:
    """Where a plan's tracker is expected to put the tool (4, 4), seen from the believed target
    placed at model.target (docs/method.md s.18): the tracker's step on its mean, innovations at
    zero, along traj from its row ``row`` on, from the estimate (est joints, d_est target) of the
    step before it and the command u_prev issued there, with the settings' speed and acceleration
    limits clipping the command; ``belief``: LQG-MP along traj (its gains: any P0). The linear goal
    shift Gamma dt asks for motion beyond a trajectory already timed at those limits, which LQG-MP
    does not see."""
    lam = np.asarray(belief.L)[:, 0, 0]
    gamma = belief.goal_shift
    shift = np.zeros(traj.shape[1]) if gamma is None else np.asarray(gamma) @ d_est
    tau = float(model.tau)
    u_nom = np.diff(traj, axis=0) / tau
    dof = traj.shape[1]
    speed = None if settings.max_joint_speed is None else np.broadcast_to(np.asarray(settings.max_joint_speed), (dof,))
    accel = None if settings.max_joint_accel is None else np.broadcast_to(np.asarray(settings.max_joint_accel), (dof,))
    x = np.array(est, dtype=float)
    u_last = np.array(u_prev, dtype=float)
    if row > 0:
        x += tau * (u_last - u_nom[row - 1])    # xt- = xt + tau ub
    for t in range(row, lam.size):
        u = u_nom[t] + lam[t] * (x - shift)
        if accel is not None:
            u = np.clip(u, u_last - accel * tau, u_last + accel * tau)
        if speed is not None:
            u = np.clip(u, -speed, speed)
        x += tau * (u - u_nom[t])
        u_last = u
    T = np.asarray(model.robot.fk(traj[-1] + x))
    believed = np.asarray(model.target) @ np.asarray(_core.target_offset_transform(d_est))
    return np.asarray(model.target) @ np.linalg.inv(believed) @ T


def _well_inside(box: Any, T: np.ndarray) -> bool:
    """Whether the pose T (4, 4) is within half the box's half widths (and half angles) of its centre."""
    if np.any(np.abs(T[:3, 3] - np.asarray(box.center)) > 0.5 * np.asarray(box.half_width)):
        return False
    if getattr(box, "half_angle", None) is not None:
        e = np.asarray(box.rotation_error(np.ascontiguousarray(T[:3, :3])))
        return bool(np.all(np.abs(e) <= 0.5 * np.asarray(box.half_angle)))
    return True


def _recentred(model: Any, d: np.ndarray) -> tuple[Any, np.ndarray]:
    """The model with its target moved to the believed one, target @ T(d), the same prior; and
    the motion D (4, 4) that carries the old target onto it (docs/method.md s.12, s.18)."""
    target = np.asarray(model.target)
    new = target @ np.asarray(_core.target_offset_transform(d))
    m = _core.Model(model.robot, model.camera, new, np.asarray(model.joint_noise_std), float(model.tau),
                    target_prior_std=np.asarray(model.target_prior_std))
    return m, new @ np.linalg.inv(target)


def _rest_rows(q: np.ndarray, tau: float, accel: np.ndarray) -> np.ndarray:
    """Rows of q_traj where the nominal speed is at most one period of acceleration (the rest
    points of a rest-to-rest profile, up to sampling), and the last row."""
    v = np.zeros_like(q)
    v[1:] = np.diff(q, axis=0) / tau
    nxt = np.vstack([v[1:], np.zeros((1, q.shape[1]))])
    slow = np.all(np.abs(v) <= accel * tau * 1.0001, axis=1) & np.all(np.abs(nxt) <= accel * tau * 1.0001, axis=1)
    slow[-1] = True
    return np.flatnonzero(slow)


class ReplanningController:
    """A CaptureController that re-plans every ``period`` s (docs/method.md s.18).

    model, q_start, box: as vsplan.plan; period (s, at least model.tau; rounded to whole control
    periods); candidates: trajectories planned at the start and at every re-plan; alpha, beta: the
    LQR weights; seed: the first plan's, and each re-plan's is derived from it and the boundary.
    margin: the predicted success a re-plan must add to be taken (negative: a re-plan is taken even
    when it predicts up to -margin less, for tests); settings: a vsplan.TrackerSettings
    (gate, limits, P0; its P0 is the first plan's); wait: see the module doc; plan_options: further
    keywords of vsplan.plan (planner, max_joint_speed, ik_attempts, ...). With a known target the
    re-plans reuse the first plan's goal configurations (plan.goals: the target does not move);
    with an uncertain one (a model with target_prior_std, docs/method.md s.12) each re-plan goes to
    the target as now believed (the controller's estimate of its error), a switch re-centres the
    model on it (.model_in_use, .believed_target), and the box moves with it. They run on one thread.

    .step(z), .done, .finished, .aborted, .t, .estimate, ... as CaptureController's (of the
    trajectory being followed); .trajectory the current trajectory (from the step it took over,
    .trajectory_start); .replans the number of switches, .switches their log, .plans the
    re-plans computed.
    """

    def __init__(self, model: Any, q_start: Any, box: Any, period: float = 0.1, candidates: int = 16,
                 alpha: float = 1.0, beta: float = 1.0, seed: int = 0, *, margin: float = 0.01,
                 settings: Any = None, wait: bool = False, unlimited: bool = False, **plan_options: Any):
        if not isinstance(model, _core.Model):
            raise ValueError(f"model: expected a vsplan.Model, got {type(model).__name__}")
        if model.actuator.lagged:
            # A re-plan starts its trajectory at rest where the arm is believed to be (s.18); a lagging
            # arm mid-motion is not at rest (its servo targets or drive velocities), which the plans
            # do not model yet (docs/method.md s.20).
            raise ValueError(f"model: re-planning supports the integrator actuator only, got "
                             f"{model.actuator.kind!r} (docs/method.md s.18, s.20); run the plan with "
                             "vsplan.CaptureController instead")
        tau = float(model.tau)
        if not (isinstance(period, (int, float)) and math.isfinite(period)) or period < tau * (1 - 1e-9):
            raise ValueError(f"period: expected a re-planning period of at least the control period tau = {tau:g} s, "
                             f"got {period!r}")
        if isinstance(candidates, bool) or not isinstance(candidates, (int, np.integer)) or candidates < 1:
            raise ValueError(f"candidates: expected an integer >= 1, got {candidates!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
        if not (isinstance(margin, (int, float)) and not isinstance(margin, bool) and -1.0 <= margin <= 1.0):
            raise ValueError(f"margin: expected a probability difference in [-1, 1], got {margin!r}")
        if settings is not None and not isinstance(settings, _core.TrackerSettings):
            raise ValueError(f"settings: expected None or a vsplan.TrackerSettings, got {type(settings).__name__}")
        for name in ("threads", "seed", "candidates", "P0", "keep_beliefs"):
            if name in plan_options:
                raise ValueError(f"{name}: set by ReplanningController itself, not a plan option")
        self.model, self.box = model, box
        self.period_steps = max(1, int(round(period / tau)))
        self.period = self.period_steps * tau
        self.candidates, self.seed = int(candidates), int(seed)
        self.alpha, self.beta, self.margin, self.wait = float(alpha), float(beta), float(margin), bool(wait)
        self.settings = settings if settings is not None else _core.TrackerSettings(alpha=alpha, beta=beta)
        for name in ("max_joint_speed", "max_joint_accel"):   # the plan's limits are the controller's too
            if getattr(self.settings, name) is None and plan_options.get(name) is not None:
                self.settings = self.settings.replace(**{name: np.asarray(plan_options[name], dtype=float)})
        no_limit = self.settings.max_joint_speed is None and self.settings.max_joint_accel is None
        if no_limit and not unlimited and model.robot.joint_speed_limits is not None:
            # The robot description's limits (a URDF's <limit velocity>), as CaptureController.
            self.settings = self.settings.replace(max_joint_speed=model.robot.joint_speed_limits)
        elif no_limit and not unlimited:
            raise ValueError("settings: no joint speed or acceleration limit, and the robot description gives "
                             "none; the controller drives an arm: give settings with the arm's limits "
                             "(Scenario.tracker_settings()), max_joint_speed= and max_joint_accel=, or "
                             "unlimited=True to run without (simulation only)")
        self.unlimited = bool(unlimited)
        self._plan_options = {"check_runs": 0} | dict(plan_options)   # re-plans are not checked in closed loop
        limits = _core.default_motion_limits(model.dof)
        speed = plan_options.get("max_joint_speed", self.settings.max_joint_speed)
        accel = plan_options.get("max_joint_accel", self.settings.max_joint_accel)
        if speed is not None and "max_joint_speed" not in self._plan_options:
            self._plan_options["max_joint_speed"] = np.asarray(speed)
        if accel is not None and "max_joint_accel" not in self._plan_options:
            self._plan_options["max_joint_accel"] = np.asarray(accel)
        self._accel = np.broadcast_to(np.asarray(accel if accel is not None else limits[1], dtype=float),
                                      (model.dof,)).copy()
        P0 = self.settings.P0
        plan = _core.plan(model, q_start, box, candidates=self.candidates, seed=self.seed, alpha=self.alpha,
                          beta=self.beta, P0=P0, **self._plan_options)
        self.initial_probability = float(plan.best_probability)
        # The capture's goal configurations do not change with a known target: the re-plans reuse
        # the first plan's instead of solving the inverse kinematics again.
        self._replan_options = dict(self._plan_options)
        if not self._replan_options.get("limit_fraction"):
            # docs/method.md s.19: a re-plan is timed once, at the smallest part of the limits the first
            # plan's corrections needed (the automatic room would time every candidate twice, s.18's budget).
            best = int(plan.best)
            self._replan_options["limit_fraction"] = float(min(np.min(plan.speed_fraction[best]),
                                                               np.min(plan.accel_fraction[best])))
        self._uncertain = bool(model.has_target_prior)
        if not self._uncertain:
            self._replan_options.setdefault("q_goal", np.asarray(plan.goals))
        self._model_now, self._box_now = model, box   # re-centred on the believed target at a switch
        self._traj = np.asarray(plan.best_trajectory)
        self._start = 0
        self._ctrl = _core.CaptureController(model, self._traj, self.alpha, self.beta, settings=self.settings,
                                             unlimited=self.unlimited)
        self.initial_trajectory = self._traj
        self.switches: list[Switch] = []
        self.plans = 0
        self.plan_errors: list[str] = []
        self._t = 0
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vsplan-replan")
        self._pending: Future | None = None

    # -- the CaptureController interface -------------------------------------------------

    @property
    def t(self) -> int:
        """Steps taken so far."""
        return self._t

    @property
    def trajectory(self) -> np.ndarray:
        """The trajectory being followed, from step trajectory_start on, (l'+1, dof)."""
        return self._traj

    @property
    def trajectory_start(self) -> int:
        return self._start

    @property
    def replans(self) -> int:
        """Times a re-planned trajectory took over."""
        return len(self.switches)

    @property
    def q_nominal(self) -> np.ndarray:
        """The first plan's trajectory (where the arm starts)."""
        return self.initial_trajectory

    @property
    def steps(self) -> int:
        return self._start + int(self._ctrl.steps)

    def __getattr__(self, name: str) -> Any:
        # done, finished, aborted, estimate, covariance, last_status, ... of the current controller.
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._ctrl, name)

    def reset(self) -> None:
        raise ValueError("ReplanningController: make a new one rather than reset (the plans depend on the run)")

    @property
    def model_in_use(self) -> Any:
        """The model of the trajectory being followed (re-centred on the believed target after a
        switch, with an uncertain target)."""
        return self._model_now

    @property
    def believed_target(self) -> np.ndarray:
        """The target as now believed (4, 4)."""
        return np.asarray(self._ctrl.believed_target)

    def step(self, z: Any) -> np.ndarray:
        """One control period, as CaptureController.step; at each period boundary a pending
        re-plan may take over and the next one is started."""
        u = np.asarray(self._ctrl.step(z))
        self._t += 1
        if self._t % self.period_steps == 0 and not (self._ctrl.done or self._ctrl.aborted):
            self._consider(u)
            if not (self._ctrl.done or self._ctrl.aborted):
                self._launch()
        return u

    def close(self) -> None:
        """Stop the worker thread (also when garbage-collected)."""
        if self._pending is not None:
            self._pending.cancel()
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __del__(self) -> None:
        try:
            self._pool.shutdown(wait=False, cancel_futures=True)
        except Exception:
            pass

    # -- re-planning ----------------------------------------------------------------------

    def _launch(self) -> None:
        c = self._ctrl
        local = int(c.t)
        snapshot = (self._t, local, self._traj, np.asarray(c.estimate).copy(), np.asarray(c.covariance).copy(),
                    np.asarray(c.estimated_target_offset).copy(), np.asarray(c.command).copy())
        self._pending = self._pool.submit(self._propose, *snapshot)

    def _consider(self, u: np.ndarray) -> None:
        fut, self._pending = self._pending, None
        if fut is None:
            return
        if not self.wait and not fut.done():
            fut.cancel()
            self.plan_errors.append(f"step {self._t}: the re-plan was not ready at its boundary; dropped")
            return
        prop: _Proposal = fut.result()
        self.plans += 1
        if prop.error:
            self.plan_errors.append(f"step {prop.start}: {prop.error}")
        if prop.q_traj is None or prop.start != self._t or not (prop.p_new > prop.p_cur + self.margin):
            return
        c = self._ctrl
        e = np.asarray(c.estimate)
        model = self._model_now
        if prop.model is not None:
            # Planned from the estimate at the launch (the joints' offset carried, the model
            # re-centred on the believed target): what the estimate has moved since then stays an
            # offset (docs/method.md s.12, s.18).
            e = np.concatenate([e, np.asarray(c.estimated_target_offset)]) - prop.estimate
            model = prop.model
        P = np.asarray(c.covariance) + np.outer(e, e)   # the known offset, as uncertainty (docs/method.md s.18)
        P = 0.5 * (P + P.T)
        self._ctrl = _core.CaptureController(model, prop.q_traj, self.alpha, self.beta, settings=self.settings, P0=P,
                                             initial_command=u, check_limits=False, unlimited=self.unlimited)
        if prop.model is not None:
            D = np.asarray(prop.model.target) @ np.linalg.inv(np.asarray(self._model_now.target))
            self._model_now, self._box_now = prop.model, _moved_box(self._box_now, D)
        self.switches.append(Switch(step=self._t, time_s=self._t * self.model.tau, probability_before=prop.p_cur,
                                    probability_after=prop.p_new, splice_step=prop.splice))
        self._traj, self._start = prop.q_traj, self._t

    def _propose(self, t_global: int, local: int, traj: np.ndarray, est: np.ndarray, cov: np.ndarray,
                 d_est: np.ndarray, u_now: np.ndarray) -> _Proposal:
        s = local + self.period_steps          # the boundary where it may take over (local row)
        start = t_global + self.period_steps
        if s >= traj.shape[0] - 1:
            return _Proposal(start, None, 0.0, 0.0, 0)
        rest = _rest_rows(traj, self.model.tau, self._accel)
        rest = rest[rest >= s]
        r = int(rest[0])
        if r >= traj.shape[0] - 1:
            return _Proposal(start, None, 0.0, 0.0, r - s)   # no rest point before the goal: nothing to re-route
        seed = _splitmix64(_splitmix64(self.seed ^ 0x7265706C616E) + start) >> 1
        model, box = self._model_now, self._box_now
        cov = 0.5 * (cov + cov.T)
        try:
            if not self._uncertain:
                P = cov + np.outer(est, est)   # the estimated offset, as uncertainty, for both plans
                plan = _core.plan(model, traj[r], box, candidates=self.candidates, seed=seed, alpha=self.alpha,
                                  beta=self.beta, P0=P, threads=1, **self._replan_options)
                new = np.vstack([traj[s:r], np.asarray(plan.best_trajectory)])
                p_new = self._score(self._belief(model, new, P), box)
                p_cur = self._score(self._belief(model, traj[s:], P), box)
                return _Proposal(start, new, p_new, p_cur, r - s)
            # docs/method.md s.12, s.18. The re-plan goes to the believed target (the model re-centred
            # there, the box carried along) from where the arm is believed to be: the rows to the
            # point of rest and the new plan's start moved by the joints' estimate, from which
            # nothing is then off. Both plans are scored from the same covariance, each with its mean
            # end pose from the tracker's mean step (_mean_end_pose): the current plan's goal shift
            # is linear in dt and, on a trajectory timed at the limits, clipped.
            gains = self._belief(model, traj, cov)
            bias = _mean_end_pose(model, gains, traj, local, est, d_est, u_now, self.settings)
            if _well_inside(box, bias):
                # The current plan is expected to end well inside the box: a re-plan would only
                # trade paths whose predictions differ by less than LQG-MP resolves.
                return _Proposal(start, None, 0.0, 0.0, r - s)
            new_model, D = _recentred(model, d_est)
            new_box = _moved_box(box, D)
            options = self._replan_options
            if "q_goal" not in options:
                # The believed target's capture configuration, by inverse kinematics from the current
                # goal moved by its linear shift (one local solve, no restarts); planning's own goal
                # search only when that fails.
                ik = model.robot.ik(np.asarray(new_model.target), traj[-1] + np.asarray(gains.goal_shift) @ d_est,
                                    max_restarts=0)
                if ik.success:
                    options = options | {"q_goal": np.asarray(ik.q)[None, :]}
            plan = _core.plan(new_model, traj[r] + est, new_box, candidates=self.candidates, seed=seed,
                              alpha=self.alpha, beta=self.beta, P0=cov, threads=1, **options)
            new = np.vstack([traj[s:r] + est, np.asarray(plan.best_trajectory)])
            b_new = self._belief(new_model, new, cov)
            u_before = (traj[s] - traj[s - 1]) / self.model.tau if s > 0 else np.zeros(new.shape[1])
            end_new = _mean_end_pose(new_model, b_new, new, 0, np.zeros(new.shape[1]), np.zeros(6), u_before,
                                     self.settings)
            p_new = self._score(b_new, new_box, end_new)
            p_cur = self._score(self._belief(model, traj[s:], cov), box, bias)
        except (ValueError, RuntimeError) as e:
            return _Proposal(start, None, 0.0, 0.0, r - s, error=str(e).splitlines()[0])
        return _Proposal(start, new, p_new, p_cur, r - s, model=new_model, estimate=np.concatenate([est, d_est]))

    def _belief(self, model: Any, q: np.ndarray, P0: np.ndarray) -> Any:
        return _core.propagate(model, q, alpha=self.alpha, beta=self.beta, P0=P0, check_limits=False)

    @staticmethod
    def _score(b: Any, box: Any, end_pose: Any = None) -> float:
        """The success probability of belief b; end_pose (4, 4): the mean end pose instead of the
        belief's (a known bias), the spread LQG-MP's."""
        six = getattr(box, "half_angle", None) is not None   # an orientation tolerance: the 6-D test
        if end_pose is None:
            if six:
                return float(_core.success_probability(b, box, method="exact"))
            return float(_core.success_probability(np.asarray(b.ee_mean[-1]), np.asarray(b.ee_cov[-1]), box,
                                                   method="exact"))
        T = np.asarray(end_pose)
        if six:
            _, cov = b.pose_stats(-1, box.orientation)
            mean = np.concatenate([T[:3, 3], np.asarray(box.rotation_error(np.ascontiguousarray(T[:3, :3])))])
            return float(_core.success_probability(mean, np.asarray(cov), box, method="exact"))
        return float(_core.success_probability(T[:3, 3].copy(), np.asarray(b.ee_cov[-1]), box, method="exact"))

    def __repr__(self) -> str:
        return (f"ReplanningController(t={self._t}, period={self.period:g} s, candidates={self.candidates}, "
                f"replans={self.replans})")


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


def _success(box: Any, T: np.ndarray) -> bool:
    if getattr(box, "half_angle", None) is not None:
        return bool(box.contains(T))
    return bool(box.contains(np.ascontiguousarray(T[:3, 3])))


def simulate_replanning(model: Any, q_start: Any, box: Any, runs: int, seed: int = 0, plan_seed: int = 0,
                        target_offset: Any = None, progress: Any = None, stop: Any = None,
                        **controller: Any) -> ReplanningSimulation:
    """Run ``runs`` captures with a ReplanningController (seed ``plan_seed``, keywords ``controller``; wait=True) on
    vsplan.arm.SimulatedArm(model, seed, run=r, target_offset=target_offset) through vsplan.execute, and the
    same arms with a CaptureController on the controller's first plan: the simulated success of both, paired
    (docs/method.md s.18). Both are judged against the run's true target (s.12; drawn from the model's target
    prior unless target_offset (4, 4) fixes it). Slow (a re-plan every period of every run): meant for hundreds
    of runs. ``progress(done, total)`` is called after each run; a requested ``stop`` (a
    vsplan.StopToken) ends it between runs with KeyboardInterrupt, as the engine's Monte Carlos."""
    from vsplan.arm import SimulatedArm
    from vsplan.execution import execute
    from vsplan.experiment import wilson_interval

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
        ok.append(_success(box, T) and not rc.aborted)
        ends.append(T[:3, 3].copy())
        replans.append(rc.replans)
        steps.append([s.step for s in rc.switches])
        cc = _core.CaptureController(model, rc.initial_trajectory, rc.alpha, rc.beta, settings=rc.settings,
                                     unlimited=rc.unlimited)
        arm = SimulatedArm(model, seed=seed, run=r, target_offset=target_offset)
        execute(arm, cc)
        T = arm.tool_pose_from_target()
        fixed_ok.append(_success(box, T) and not cc.aborted)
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
