"""Optimisation of a capture trajectory and its tracker for the predicted success probability
(docs/method.md s.16).

Best-of-N planning picks among random paths; what decides the capture is mostly the tracker's
LQR weights and, less, the path's timing and shape. :func:`optimize` starts from one trajectory
(the plan's best) and maximises the predicted success probability (LQG-MP, then
``vsplan.success_probability`` of the final pose for the box, by the exact method) over, in turn,

1. **gains**: the LQR weights. The gains L_t depend on alpha and beta only through alpha / beta
   (docs/method.md s.3, s.16), so the search is one-dimensional in log10(alpha / beta): a grid,
   then SciPy's bounded Brent search about its best point; beta stays as given, alpha moves;
2. **timing**: the speed of each segment of the path and the acceleration, as fractions of the
   arm's limits (so the trajectory stays within them), and a hold at the goal, through the
   engine's own time parameterisation (vsplan.time_parameterize); SciPy's Powell with bounds;
3. **shape**: the interior waypoints of the path (the midpoint of a straight line), within the
   joint limits and collision-free for the planner's own check (vsplan.WorkspaceChecker:
   joint limits, the target in view, the obstacles); SciPy's Nelder-Mead with bounds;

then the gains once more for the final trajectory. The budget is in evaluations (one LQG-MP
propagation and one probability each) and, optionally, in seconds. Each candidate is kept only
if it is more likely than the best so far, so the result is never below the start (the start
itself when nothing improves); ``Optimized.gains`` says what each part added.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from vsplan import _core

__all__ = ["optimize", "Optimized", "PARTS", "probability_grid", "waypoints_of"]

#: The parts optimize can change, in the order it changes them.
PARTS = ("gains", "timing", "shape")

# Search ranges (docs/method.md s.16).
_RATIO_SPAN = (-3.0, 6.0)       # log10(alpha / beta) searched, absolute
_RATIO_GRID_STEP = 0.5          # decades between grid points
_RATIO_TOL = 0.01               # decades, Brent's tolerance
_MIN_FRACTION = 0.25            # slowest speed / acceleration, a fraction of the arm's limit
_SHAPE_STEP = 0.2               # rad, the largest move of an interior waypoint
_SHAPE_SIMPLEX = 0.05           # rad, the initial simplex's size
_RESOLUTION = 0.02              # rad, the motion validity check's step (as the planner's)
# Share of the evaluation budget each stage may use at most (unused evaluations pass on).
_SHARE = {"gains": 0.1, "timing": 0.15, "shape": 0.65, "polish": 0.1}


class _Budget(Exception):
    """The evaluation or time budget is spent."""


@dataclass
class Optimized:
    """The result of :func:`optimize`.

    trajectory (l'+1, dof) rad, one row per control period; alpha, beta the LQR weights found;
    probability its predicted success probability, initial_probability the start's (same
    method and seed); path the waypoints it was parameterised from; gains: what each part
    added, {"gains", "timing", "shape"} in probability (0 where it found nothing better);
    duration / initial_duration s; evaluations used; history the best probability after each
    evaluation; stopped: "converged", "max_evaluations" or "max_seconds".
    """

    trajectory: np.ndarray
    alpha: float
    beta: float
    probability: float
    initial_probability: float
    initial_trajectory: np.ndarray
    initial_alpha: float
    initial_beta: float
    path: np.ndarray
    tau: float
    gains: dict[str, float]
    timing: dict[str, Any]
    evaluations: int
    seconds: float
    history: np.ndarray
    stopped: str
    seed: int
    method: str
    max_joint_speed: np.ndarray
    max_joint_accel: np.ndarray
    P0: np.ndarray | None = None
    belief: Any = field(default=None, repr=False)

    @property
    def duration(self) -> float:
        """Duration of the optimised trajectory, s."""
        return float((self.trajectory.shape[0] - 1) * self.tau)

    @property
    def initial_duration(self) -> float:
        return float((self.initial_trajectory.shape[0] - 1) * self.tau)

    @property
    def gain(self) -> float:
        """probability - initial_probability (>= 0)."""
        return float(self.probability - self.initial_probability)

    @property
    def improved(self) -> bool:
        return self.probability > self.initial_probability

    @property
    def settings(self) -> Any:
        """The tracker found (vsplan.TrackerSettings): alpha, beta, P0 and the arm's limits; what
        CaptureController, vsplan.simulate and vsplan.execute take as ``settings=``."""
        return _core.TrackerSettings(alpha=self.alpha, beta=self.beta, P0=self.P0,
                                     max_joint_speed=self.max_joint_speed, max_joint_accel=self.max_joint_accel)

    tracker_settings = settings

    def with_settings(self, base: Any) -> Any:
        """A copy of ``base`` (a vsplan.TrackerSettings, e.g. a scenario's, with its gate and
        abort bound) with this result's alpha and beta."""
        return base.replace(alpha=self.alpha, beta=self.beta)

    def to_dict(self) -> dict:
        """The numbers for a JSON report (SI units)."""
        return {
            "alpha": self.alpha, "beta": self.beta,
            "initial_alpha": self.initial_alpha, "initial_beta": self.initial_beta,
            "probability": self.probability, "initial_probability": self.initial_probability,
            "gain": self.gain, "gains": dict(self.gains),
            "duration_s": self.duration, "initial_duration_s": self.initial_duration,
            "steps": int(self.trajectory.shape[0] - 1), "waypoints": int(self.path.shape[0]),
            "timing": dict(self.timing), "evaluations": self.evaluations, "seconds": self.seconds,
            "stopped": self.stopped, "seed": self.seed, "method": self.method,
        }

    def __repr__(self) -> str:
        return (f"Optimized(probability={self.probability:.6f}, initial_probability={self.initial_probability:.6f}, "
                f"alpha={self.alpha:.6g}, beta={self.beta:.6g}, duration={self.duration:.2f} s, "
                f"evaluations={self.evaluations}, gains={ {k: round(v, 6) for k, v in self.gains.items()} })")


# --------------------------------------------------------------------------------------
# Input checks


def _positive(x: Any, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a finite number > 0, got {x!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name}: expected a finite number > 0, got {x!r}")
    return v


def _count(x: Any, name: str, minimum: int) -> int:
    if isinstance(x, bool) or not isinstance(x, numbers.Integral) or int(x) < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {x!r}")
    return int(x)


def _limit(v: Any, default: np.ndarray, dof: int, name: str) -> np.ndarray:
    if v is None:
        return np.asarray(default, dtype=float)
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        a = np.full(dof, float(a))
    if a.shape != (dof,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name}: expected a finite number > 0 or ({dof},) of them, got {v!r}")
    return a


def _trajectory(q_traj: Any, dof: int, name: str = "q_traj") -> np.ndarray:
    try:
        q = np.array(q_traj, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected an (l+1, {dof}) array of joint angles, got {type(q_traj).__name__}") from None
    if q.ndim != 2 or q.shape[1] != dof or q.shape[0] < 2:
        raise ValueError(f"{name}: expected an (l+1, {dof}) array with l >= 1, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{name}: expected finite values, got NaN or inf")
    return q


# --------------------------------------------------------------------------------------
# Paths and their timing


def waypoints_of(q_traj: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """The corners of a piecewise-linear joint trajectory (k, dof): the rows where it leaves a
    straight line by more than ``tol`` rad (Ramer-Douglas-Peucker), first and last included."""
    q = np.asarray(q_traj, dtype=float)
    keep = np.zeros(len(q), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(q) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = q[i], q[j]
        d = b - a
        n2 = float(d @ d)
        seg = q[i + 1:j]
        if n2 == 0.0:
            dist = np.linalg.norm(seg - a, axis=1)
        else:
            s = np.clip((seg - a) @ d / n2, 0.0, 1.0)
            dist = np.linalg.norm(seg - (a + s[:, None] * d), axis=1)
        k = int(np.argmax(dist))
        if dist[k] > tol:
            m = i + 1 + k
            keep[m] = True
            stack += [(i, m), (m, j)]
    idx = list(np.flatnonzero(keep))
    out = [q[idx[0]]]
    n = 1
    while n < len(idx) - 1:
        a = idx[n]
        # A corner between two samples (the rest-to-rest stop falls between periods): the two
        # samples around it are kept; the corner is where their segments' lines meet.
        if n + 1 < len(idx) - 1 and idx[n + 1] == a + 1:
            b = idx[n + 1]
            p1, d1 = q[a], q[a] - q[idx[n - 1]]
            p2, d2 = q[b], q[idx[n + 2]] - q[b]
            st, *_ = np.linalg.lstsq(np.column_stack([d1, -d2]), p2 - p1, rcond=None)
            c1, c2 = p1 + st[0] * d1, p2 + st[1] * d2
            if np.linalg.norm(c1 - c2) <= 10 * tol and 0 <= st[0] <= 1.5 and -1.5 <= st[1] <= 0:
                out.append(0.5 * (c1 + c2))
                n += 2
                continue
        out.append(q[a])
        n += 1
    out.append(q[idx[-1]])
    return np.asarray(out)


def _parameterize(path: np.ndarray, tau: float, speed: np.ndarray, accel: np.ndarray,
                  speed_fractions: np.ndarray, accel_fraction: float, hold_periods: int) -> np.ndarray:
    """The engine's time parameterisation (rest-to-rest per segment) with each segment's speed
    limit scaled by its fraction and the acceleration limit by accel_fraction, then a hold of
    hold_periods at the goal."""
    f = np.asarray(speed_fractions, dtype=float)
    if np.all(f == f[0]):
        q = np.asarray(_core.time_parameterize(path, tau, speed * f[0], accel * accel_fraction))
    else:
        pieces = []
        for i in range(path.shape[0] - 1):
            if np.array_equal(path[i], path[i + 1]):
                continue
            seg = np.asarray(_core.time_parameterize(path[i:i + 2], tau, speed * f[i], accel * accel_fraction))
            pieces.append(seg if not pieces else seg[1:])
        q = np.vstack(pieces) if pieces else np.repeat(path[:1], 2, axis=0)
    if hold_periods > 0:
        q = np.vstack([q, np.repeat(q[-1:], hold_periods, axis=0)])
    return q


# --------------------------------------------------------------------------------------
# The objective


def _probability_function(box: Any, method: str, seed: int) -> Callable[[Any], float]:
    """success_probability of a belief's final pose for the box: the belief form
    (success_probability(belief, box, ...), 3-D or 6-D as the box says) where the engine has it,
    else the final tool position's mean and covariance (3-D)."""
    forms: list[Callable[[Any], float]] = [
        lambda b: _core.success_probability(b, box, method=method, t=-1, seed=seed),
        lambda b: _core.success_probability(b, box, method=method, t=-1),
        lambda b: _core.success_probability(np.asarray(b.ee_mean[-1]), np.asarray(b.ee_cov[-1]), box,
                                            method=method, seed=seed),
    ]
    chosen: list[Callable[[Any], float]] = []

    def probability(belief: Any) -> float:
        if chosen:
            return float(chosen[0](belief))
        for i, f in enumerate(forms):
            try:
                p = float(f(belief))
            except TypeError:
                if i == len(forms) - 1:
                    raise
                continue
            chosen.append(f)
            return p
        raise AssertionError("unreachable")

    return probability


class _Evaluator:
    """Counts evaluations against the budget and keeps the best trajectory seen."""

    def __init__(self, model: Any, P0: Any, probability: Callable[[Any], float], max_evaluations: int,
                 max_seconds: float | None, speed: np.ndarray, accel: np.ndarray):
        self.model, self.P0, self.probability = model, P0, probability
        self.max_evaluations, self.max_seconds = max_evaluations, max_seconds
        self.speed, self.accel = speed, accel
        self.t0 = time.perf_counter()
        self.count = 0
        self.history: list[float] = []
        self.best_p = -math.inf
        self.best: dict[str, Any] = {}
        self.stopped = "converged"
        self.stage_cap = max_evaluations

    def spent(self) -> bool:
        if self.count >= self.max_evaluations:
            self.stopped = "max_evaluations"
            return True
        if self.max_seconds is not None and time.perf_counter() - self.t0 >= self.max_seconds:
            self.stopped = "max_seconds"
            return True
        return False

    def reject(self) -> None:
        """A candidate refused before its evaluation (an invalid path): it counts."""
        if self.spent() or self.count >= self.stage_cap:
            raise _Budget
        self.count += 1
        self.history.append(self.best_p)

    def __call__(self, q: np.ndarray, ratio_log10: float, beta: float, state: dict[str, Any]) -> float:
        """The predicted success probability of q tracked with alpha = beta 10^ratio_log10;
        raises _Budget when the budget (or the stage's share of it) is spent."""
        if self.spent() or self.count >= self.stage_cap:
            raise _Budget
        self.count += 1
        alpha = beta * 10.0 ** ratio_log10
        try:
            belief = _core.propagate(self.model, q, alpha=alpha, beta=beta, P0=self.P0,
                                     max_joint_speed=self.speed, max_joint_accel=self.accel, check_limits=True)
            p = self.probability(belief)
        except (ValueError, RuntimeError):
            p = 0.0   # outside the limits, or a covariance that is not finite: never chosen
        if not math.isfinite(p):
            p = 0.0
        if p > self.best_p:
            self.best_p = p
            self.best = dict(state, trajectory=q, ratio=ratio_log10, alpha=alpha, beta=beta, probability=p)
        self.history.append(self.best_p)
        return p


# --------------------------------------------------------------------------------------
# The stages


def _run(stage: Callable[[], Any]) -> None:
    try:
        stage()
    except _Budget:
        pass


def _gains_stage(ev: _Evaluator, x0: float, polish_only: bool) -> None:
    from scipy.optimize import minimize_scalar

    b = ev.best
    beta = b["beta"]

    def f(x: float) -> float:
        return -ev(b["trajectory"], float(x), beta, {k: b[k] for k in ("path", "fractions", "accel_fraction",
                                                                      "hold")})

    lo, hi = _RATIO_SPAN
    lo, hi = min(lo, x0), max(hi, x0)
    if polish_only:
        centre = x0
    else:
        grid = np.arange(lo, hi + 1e-9, _RATIO_GRID_STEP)
        values = [f(x) for x in grid]
        centre = float(grid[int(np.argmin(values))])
    a, c = max(lo, centre - _RATIO_GRID_STEP), min(hi, centre + _RATIO_GRID_STEP)
    minimize_scalar(f, bounds=(a, c), method="bounded", options={"xatol": _RATIO_TOL, "maxiter": 40})


def _timing_stage(ev: _Evaluator, max_hold: int) -> None:
    from scipy.optimize import minimize

    b = dict(ev.best)
    path = b["path"]
    nseg = path.shape[0] - 1

    def f(x: np.ndarray) -> float:
        fr, af, hold = x[:nseg], float(x[nseg]), int(round(float(x[nseg + 1]) * max_hold))
        q = _parameterize(path, ev.model.tau, ev.speed, ev.accel, fr, af, hold)
        return -ev(q, b["ratio"], b["beta"], {"path": path, "fractions": fr.copy(), "accel_fraction": af,
                                               "hold": hold})

    x0 = np.concatenate([b["fractions"], [b["accel_fraction"], b["hold"] / max(max_hold, 1)]])
    bounds = [(_MIN_FRACTION, 1.0)] * (nseg + 1) + [(0.0, 1.0)]
    minimize(f, x0, method="Powell", bounds=bounds, options={"xtol": 1e-2, "ftol": 1e-7, "maxfev": 10**9})


def _shape_stage(ev: _Evaluator, checker: Any, limits: np.ndarray) -> None:
    from scipy.optimize import minimize

    b = dict(ev.best)
    path = b["path"]
    fractions = np.asarray(b["fractions"], dtype=float)
    if path.shape[0] == 2:   # a straight line: its midpoint is the shape's one free point
        path = np.vstack([path[0], 0.5 * (path[0] + path[1]), path[1]])
        fractions = np.repeat(fractions, 2)
    inner = path[1:-1]
    dof = path.shape[1]
    lo = np.maximum(inner - _SHAPE_STEP, limits[:, 0] + 1e-6).ravel()
    hi = np.minimum(inner + _SHAPE_STEP, limits[:, 1] - 1e-6).ravel()
    x0 = np.clip(inner.ravel(), lo, hi)

    def f(x: np.ndarray) -> float:
        p = path.copy()
        p[1:-1] = np.clip(x, lo, hi).reshape(-1, dof)
        if not all(checker.motion_valid(p[i], p[i + 1], _RESOLUTION) for i in range(p.shape[0] - 1)):
            ev.reject()   # an invalid path is never propagated, but counts against the budget
            return 1.0
        q = _parameterize(p, ev.model.tau, ev.speed, ev.accel, fractions, b["accel_fraction"], b["hold"])
        return -ev(q, b["ratio"], b["beta"], {"path": p, "fractions": fractions.copy(),
                                               "accel_fraction": b["accel_fraction"], "hold": b["hold"]})

    n = x0.size
    simplex = np.vstack([x0] + [x0 + _SHAPE_SIMPLEX * e for e in np.eye(n)])
    simplex = np.clip(simplex, lo, hi)
    minimize(f, x0, method="Nelder-Mead", bounds=list(zip(lo, hi)),
             options={"initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-7, "maxfev": 10**9})


# --------------------------------------------------------------------------------------
# The call


def optimize(model: Any, q_traj: Any, box: Any, alpha: float = 1.0, beta: float = 1.0, seed: int = 0,
             max_evaluations: int = 2000, *, max_seconds: float | None = None, path: Any = None,
             max_joint_speed: Any = None, max_joint_accel: Any = None, P0: Any = None,
             obstacles: Sequence[Any] | None = None, link_radius: float = 0.05, fov_half_angle: float | None = None,
             parts: Sequence[str] = PARTS, method: str = "exact") -> Optimized:
    """Maximise the predicted success probability of tracking ``q_traj`` into ``box`` over the
    LQR weights, the timing and the shape of the path (docs/method.md s.16).

    model: vsplan.Model; q_traj (l+1, dof) rad, one row per control period, within the joint
    limits and max_joint_speed / max_joint_accel (rad/s, rad/s^2, a number or (dof,); default
    the engine's, vsplan.default_motion_limits); box: vsplan.ToleranceBox (3-D, or 6-D where the
    engine has orientation limits); alpha, beta: the start's LQR weights (> 0); seed: of the
    exact probability; max_evaluations (>= 1): propagations + probabilities at most, the start's
    included; max_seconds: wall-clock limit (None: none; with it the result depends on the
    machine's speed). path: the waypoints q_traj was parameterised from (default: its corners);
    obstacles, link_radius, fov_half_angle: as vsplan.plan, for the shape's validity check; P0:
    as vsplan.propagate; parts: which of "gains", "timing", "shape" to change; method: "exact" or
    "truncation". Returns an :class:`Optimized`; its probability is never below the start's.
    Raises ValueError naming the argument for bad input.
    """
    if not isinstance(model, _core.Model):
        raise ValueError(f"model: expected a vsplan.Model, got {type(model).__name__}")
    if not isinstance(box, _core.ToleranceBox):
        raise ValueError(f"box: expected a vsplan.ToleranceBox, got {type(box).__name__}")
    alpha = _positive(alpha, "alpha")
    beta = _positive(beta, "beta")
    seed = _count(seed, "seed", 0)
    max_evaluations = _count(max_evaluations, "max_evaluations", 1)
    if max_seconds is not None:
        max_seconds = _positive(max_seconds, "max_seconds")
    if method not in ("exact", "truncation"):
        raise ValueError(f"method: expected 'exact' or 'truncation', got {method!r}")
    if isinstance(parts, str):
        parts = (parts,)
    bad = [p for p in parts if p not in PARTS]
    if bad:
        raise ValueError(f"parts: expected some of {', '.join(PARTS)}, got {bad[0]!r}")
    dof, tau = int(model.dof), float(model.tau)
    q0 = _trajectory(q_traj, dof)
    default_speed, default_accel = _core.default_motion_limits(dof)
    speed = _limit(max_joint_speed, default_speed, dof, "max_joint_speed")
    accel = _limit(max_joint_accel, default_accel, dof, "max_joint_accel")
    _core.check_trajectory_limits(model.robot, q0, tau, speed, accel)   # ValueError naming q_traj
    if path is None:
        wp = waypoints_of(q0)
    else:
        wp = _trajectory(path, dof, "path")
        if not (np.allclose(wp[0], q0[0], atol=1e-9) and np.allclose(wp[-1], q0[-1], atol=1e-9)):
            raise ValueError("path: expected the waypoints of q_traj, from q_traj[0] to q_traj[-1]")
    P0m = None if P0 is None else np.asarray(P0, dtype=float)
    checker = _core.WorkspaceChecker(model, obstacles=obstacles, link_radius=link_radius,
                                     fov_half_angle=fov_half_angle)
    limits = np.asarray(model.robot.joint_limits, dtype=float)

    probability = _probability_function(box, method, seed)
    ev = _Evaluator(model, P0m, probability, max_evaluations, max_seconds, speed, accel)
    nseg = wp.shape[0] - 1
    x0 = math.log10(alpha / beta)
    start = {"path": wp, "fractions": np.ones(nseg), "accel_fraction": 1.0, "hold": 0}
    p_start = ev(q0, x0, beta, start)
    gains: dict[str, float] = {p: 0.0 for p in PARTS}
    max_hold = max(10, q0.shape[0] - 1)

    def staged(name: str, fn: Callable[[], None], share: float) -> None:
        before = ev.best_p
        ev.stage_cap = min(max_evaluations, ev.count + int(math.ceil(share * max_evaluations)))
        _run(fn)
        ev.stage_cap = max_evaluations
        gains[name if name != "polish" else "gains"] += max(0.0, ev.best_p - before)

    if "gains" in parts:
        staged("gains", lambda: _gains_stage(ev, x0, polish_only=False), _SHARE["gains"])
    if "timing" in parts:
        staged("timing", lambda: _timing_stage(ev, max_hold), _SHARE["timing"])
    if "shape" in parts:
        share = _SHARE["shape"] + (0.0 if "gains" in parts else _SHARE["polish"])
        staged("shape", lambda: _shape_stage(ev, checker, limits), share)
    if "gains" in parts and ("timing" in parts or "shape" in parts):
        staged("polish", lambda: _gains_stage(ev, ev.best["ratio"], polish_only=True), 1.0)
    ev.spent()   # records why it stopped, if a budget ran out

    b = ev.best
    best_q = np.asarray(b["trajectory"], dtype=float)
    if b["probability"] <= p_start:   # nothing better: the start, exactly
        best_q, b = q0, dict(start, trajectory=q0, ratio=x0, alpha=alpha, beta=beta, probability=p_start)
    belief = _core.propagate(model, best_q, alpha=b["alpha"], beta=b["beta"], P0=P0m,
                             max_joint_speed=speed, max_joint_accel=accel)
    fr = np.asarray(b["fractions"], dtype=float)
    timing = {"speed_fractions": fr.tolist(), "accel_fraction": float(b["accel_fraction"]),
              "hold_s": float(b["hold"] * tau)}
    return Optimized(trajectory=best_q, alpha=float(b["alpha"]), beta=float(b["beta"]),
                     probability=float(b["probability"]), initial_probability=float(p_start),
                     initial_trajectory=q0, initial_alpha=alpha, initial_beta=beta,
                     path=np.asarray(b["path"], dtype=float), tau=tau, gains=gains, timing=timing,
                     evaluations=ev.count, seconds=time.perf_counter() - ev.t0,
                     history=np.asarray(ev.history, dtype=float), stopped=ev.stopped, seed=seed, method=method,
                     max_joint_speed=speed, max_joint_accel=accel, P0=P0m, belief=belief)


def probability_grid(model: Any, q_traj: Any, box: Any, alphas: Sequence[float], betas: Sequence[float],
                     seed: int = 0, P0: Any = None, method: str = "exact",
                     max_joint_speed: Any = None, max_joint_accel: Any = None) -> np.ndarray:
    """The predicted success probability of q_traj for every (alpha, beta) of a grid:
    (len(betas), len(alphas)), row i for betas[i] (for a contour plot)."""
    dof = int(model.dof)
    q = _trajectory(q_traj, dof)
    a = [_positive(x, "alphas") for x in alphas]
    bs = [_positive(x, "betas") for x in betas]
    probability = _probability_function(box, method, seed)
    kw = {} if max_joint_speed is None else {"max_joint_speed": max_joint_speed}
    if max_joint_accel is not None:
        kw["max_joint_accel"] = max_joint_accel
    out = np.empty((len(bs), len(a)))
    for i, be in enumerate(bs):
        for j, al in enumerate(a):
            out[i, j] = probability(_core.propagate(model, q, alpha=al, beta=be, P0=P0, **kw))
    return out
