"""The controllers of the online loop: one :class:`Controller` protocol and its three shipped
implementations.

- :class:`vsplan.CaptureController` (the engine's): the planned trajectory tracked by the LQG
  tracker (docs/method.md s.4-5);
- :class:`PbvsController`: plain PBVS (docs/method.md s.7), the baseline;
- :class:`ReplanningController`: a capture controller that re-plans online (docs/method.md s.18).

:func:`vsplan.execute` drives any :class:`Controller` on any :class:`vsplan.arm.Arm`.

Re-planning: every ``period`` seconds, plan ``candidates`` continuations of the capture from the
current estimate and covariance in a worker thread, and switch to the best of them at the next
period boundary when its predicted success beats that of the trajectory being followed by
``margin``. A step never plans; with ``wait=False`` (for an arm) it never waits either: a plan
that is not ready at its boundary is dropped. ``wait=True`` (simulated arms, the tests) waits at
the boundary, so the runs are reproducible.

vsplan's trajectories move rest to rest between waypoints (vsplan.time_parameterize), so a new
plan cannot take over in mid-motion without a jump in velocity. A re-plan therefore keeps the
current trajectory up to its next point of (near) rest after the switching boundary and plans
from there: the spliced trajectory has the current one's velocities up to that point and the new
plan's after it.
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from vsplan import _core
from vsplan._core import CaptureController
from vsplan.stats import splitmix64

__all__ = ["Controller", "CaptureController", "PbvsController", "ReplanningController", "Switch",
           "REPLAN_PERIOD_S", "REPLAN_CANDIDATES", "REPLAN_MARGIN"]

# The re-planning controller's defaults (API.md), written once: vsplan replan and run_replan use them.
REPLAN_PERIOD_S = 0.1      # s between re-plans
REPLAN_CANDIDATES = 16     # trajectories planned at the start and at every re-plan
REPLAN_MARGIN = 0.01       # predicted success a re-plan must add to be taken


@runtime_checkable
class Controller(Protocol):
    """What :func:`vsplan.execute` needs of a controller (units rad, rad/s, s).

    ``step(z)`` takes the camera's pose6 of the target (6,), or None, and returns the joint
    velocity command (dof,) for the next period. ``done``: the capture is over; ``finished``:
    nothing more to send (after an abort a controller may still ramp its command down);
    ``aborted``: the tracker gave up. ``t``: periods stepped; ``tau``: the control period;
    ``q_nominal`` (l+1, dof): the trajectory (its first row is where the arm must start);
    ``estimate`` (dof,): the joints as the controller believes them; ``last_status`` (a dict with
    "rejected" and "invalid") and ``last_flags`` (the engine's STEP_* bits) describe the last
    step; ``rejected`` counts measurements refused. A controller that rejects measurements also
    has ``last_mahalanobis2`` and ``gate_threshold``.
    """

    tau: float
    dof: int
    t: int
    q_nominal: Any
    done: bool
    finished: bool
    aborted: bool
    estimate: Any
    last_status: Any
    last_flags: int
    rejected: int

    def step(self, z: Any) -> Any: ...


class PbvsController:
    """The plain PBVS law (:class:`vsplan.PbvsLaw`, the law of :func:`vsplan.predict_pbvs`) as a
    controller for :func:`vsplan.execute`: each period the command for the measured pose6 at
    the arm's encoder joints. Done after ``steps`` periods or at convergence.

    A period without a measurement (or with an invalid one) commands zero velocity and counts
    towards ``steps``: on an arm the safe command is to hold still, and one dropped frame must not
    end a capture. Losing the target for good is :func:`vsplan.execute`'s to decide: its watchdog
    stops the arm after ``max_stale`` periods without a usable measurement, and such a run is
    scored a failure (vsplan.stats.captured via the log's stop reason), as the engine's PBVS
    Monte Carlo (vsplan.simulate_pbvs) ends a run that loses the target as diverged.
    """

    def __init__(self, model: Any, arm: Any, q_start: np.ndarray, gain: float = 0.5, steps: int = 200,
                 max_joint_speed: np.ndarray | None = None, *, unlimited: bool = False) -> None:
        if max_joint_speed is None and not unlimited:
            # The robot description's limits (a URDF's <limit velocity>), as CaptureController.
            max_joint_speed = model.robot.joint_speed_limits
        if max_joint_speed is None and not unlimited:
            raise ValueError("max_joint_speed: none given, and the robot description gives none; the controller "
                             "drives an arm: give the arm's limit (Scenario.motion_limits()[0]), or unlimited=True "
                             "to run without (simulation only)")

        self._law_args = dict(gain=gain, steps=steps, max_joint_speed=max_joint_speed)
        self._model = model
        self._law = _core.PbvsLaw(model, **self._law_args)
        self._arm = arm
        self.dof = int(model.dof)
        self.tau = float(model.tau)
        self.steps = int(steps)
        q = np.asarray(q_start, dtype=float)
        if q.shape != (self.dof,):
            raise ValueError(f"q_start: expected shape ({self.dof},), got {q.shape}")
        self.q_nominal = q[None, :].copy()
        self.reset()

    def reset(self) -> None:
        self._law = _core.PbvsLaw(self._model, **self._law_args)
        self.t = 0
        self.converged = False
        self.aborted = False
        self.rejected = 0
        self.last_flags = 0
        self.last_mahalanobis2 = 0.0
        self.last_status = {"rejected": False, "invalid": False}
        self.estimate = np.zeros(self.dof)

    @property
    def done(self) -> bool:
        return self.converged or self.t >= self.steps

    @property
    def finished(self) -> bool:
        """Nothing more to send (PBVS does not abort: the same as done)."""
        return self.done

    def step(self, z: np.ndarray | None) -> np.ndarray:
        if self.done:
            return np.zeros(self.dof)
        self.t += 1
        if z is None:
            return np.zeros(self.dof)
        zz = np.asarray(z, dtype=float)
        if zz.shape != (6,) or not np.all(np.isfinite(zz)):
            self.rejected += 1
            self.last_status = {"rejected": False, "invalid": True}
            return np.zeros(self.dof)
        self.last_status = {"rejected": False, "invalid": False}
        qd, conv = self._law.command(np.asarray(self._arm.joint_positions(), dtype=float), zz)
        self.converged = bool(conv)
        return np.asarray(qd, dtype=float)


# --------------------------------------------------------------------------------------
# Re-planning online (docs/method.md s.18)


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
    does not see.

    The tracker's law with its full gain matrices, as the engine's step (cpp/include/vsplan/
    tracker.hpp): u_t = u*_t + L_t xt_t, L_t (dof, n) from ``belief.L``, xt_t the estimate's
    deviation [joints; target error d_est] (n = dof + 6 with an uncertain target, dof without;
    docs/method.md s.4, s.12). No scalar gain is assumed (for the integrator L_t's joint block is
    lambda_t I and its target block -lambda_t Gamma, the special form this once used). The
    engine has no binding for its mean step yet, so the step is re-run here.
    """
    L = np.asarray(belief.L)
    tau = float(model.tau)
    u_nom = np.diff(traj, axis=0) / tau
    dof = traj.shape[1]
    n = L.shape[2]
    if n not in (dof, dof + 6):
        raise ValueError(f"belief: expected gains over the joints (and the target), n = {dof} or {dof + 6}, got {n} "
                         "(an actuator's states: re-planning supports the integrator only, docs/method.md s.20)")
    d = np.asarray(d_est, dtype=float)
    speed = None if settings.max_joint_speed is None else np.broadcast_to(np.asarray(settings.max_joint_speed), (dof,))
    accel = None if settings.max_joint_accel is None else np.broadcast_to(np.asarray(settings.max_joint_accel), (dof,))
    x = np.array(est, dtype=float)
    u_last = np.array(u_prev, dtype=float)
    if row > 0:
        x += tau * (u_last - u_nom[row - 1])    # xt- = xt + tau ub
    for t in range(row, L.shape[0]):
        u = u_nom[t] + L[t] @ (x if n == dof else np.concatenate([x, d]))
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

    def __init__(self, model: Any, q_start: Any, box: Any, period: float = REPLAN_PERIOD_S,
                 candidates: int = REPLAN_CANDIDATES, alpha: float = 1.0, beta: float = 1.0, seed: int = 0, *,
                 margin: float = REPLAN_MARGIN,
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
        seed = splitmix64(splitmix64(self.seed ^ 0x7265706C616E) + start) >> 1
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
