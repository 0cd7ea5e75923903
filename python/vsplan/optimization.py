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

LQG-MP is linear and holds while the tracker's speed and acceleration limits are inactive, so
the result is finally run through the closed-loop Monte Carlo (the tracker that ships, with its
limits and gate): where high gains are clipped and the simulated rate disagrees with the
prediction, the path is re-timed with acceleration headroom, else the weights are backed off,
until it agrees (``Optimized.checks``).
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from vsplan import _core

__all__ = ["optimize", "Optimized", "PARTS", "probability_grid", "waypoints_of", "command_jump"]

#: The parts optimize can change, in the order it changes them.
PARTS = ("gains", "timing", "shape")

# Search ranges (docs/method.md s.16).
_RATIO_SPAN = (-3.0, 6.0)       # log10(alpha / beta) searched, absolute
_RATIO_GRID_STEP = 0.5          # decades between grid points
_RATIO_TOL = 0.01               # decades, Brent's tolerance
_MIN_FRACTION = 0.5             # slowest speed / acceleration, a fraction of the arm's limit
_SHAPE_STEP = 0.2               # rad, the largest move of an interior waypoint
_SHAPE_SIMPLEX = 0.05           # rad, the initial simplex's size
_RESOLUTION = 0.02              # rad, the motion validity check's step (as the planner's)
_BISECTIONS = 5                 # steps of the limit check's bisection
_HEADROOM = (0.7, 0.5)          # acceleration fractions the limit check tries first
_JUMP_PENALTY = 10.0            # objective penalty per unit of command_jump beyond its limit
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
    duration / initial_duration s; evaluations used; history the best predicted probability
    after each evaluation of the search (before the closed-loop check); checks: that check's
    Monte Carlo runs (weights, predicted, simulated, agrees); command_jump: the result's
    (:func:`command_jump`); stopped: "converged", "max_evaluations" or "max_seconds".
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
    command_jump: float = 0.0
    initial_command_jump: float = 0.0
    max_jump: float | None = None
    checks: list = field(default_factory=list)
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
            "command_jump": self.command_jump, "initial_command_jump": self.initial_command_jump,
            "max_jump": self.max_jump, "checks": list(self.checks),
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


def waypoints_of(q_traj: np.ndarray, *, tol: float = 1e-7) -> np.ndarray:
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
                 max_seconds: float | None, speed: np.ndarray, accel: np.ndarray, max_jump: float | None,
                 min_gain: float):
        self.model, self.P0, self.probability = model, P0, probability
        self.max_jump, self.min_gain = max_jump, min_gain
        self.M_diag = np.asarray(model.joint_noise_std, dtype=float) ** 2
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

    def __call__(self, q: np.ndarray, ratio_log10: float, beta: float, state: dict[str, Any],
                 start: bool = False) -> float:
        """The objective of q tracked with alpha = beta 10^ratio_log10: its predicted success
        probability, less a penalty where the predicted command jumps break the linear regime
        (command_jump above max_jump); raises _Budget when the budget (or the stage's share of
        it) is spent. The best feasible candidate seen is kept (the start always is)."""
        if self.spent() or self.count >= self.stage_cap:
            raise _Budget
        self.count += 1
        alpha = beta * 10.0 ** ratio_log10
        jump = 0.0
        try:
            belief = _core.propagate(self.model, q, alpha=alpha, beta=beta, P0=self.P0,
                                     max_joint_speed=self.speed, max_joint_accel=self.accel, check_limits=True)
            p = self.probability(belief)
            if self.max_jump is not None:
                jump = command_jump(belief, self.accel, self.M_diag)
        except (ValueError, RuntimeError):
            p = 0.0   # outside the limits, or a covariance that is not finite: never chosen
        if not math.isfinite(p):
            p = 0.0
        excess = 0.0 if self.max_jump is None else max(0.0, jump - self.max_jump)
        if start or (excess == 0.0 and p > self.best_p):
            self.best_p = p
            self.best = dict(state, trajectory=q, ratio=ratio_log10, alpha=alpha, beta=beta, probability=p,
                             command_jump=jump)
        self.history.append(self.best_p)
        return p - _JUMP_PENALTY * excess


def command_jump(belief: Any, max_joint_accel: Any, joint_noise_var: Any = None) -> float:
    """The largest predicted standard deviation of the tracker's command jump, per period, as a
    fraction of the acceleration limit's step max_joint_accel tau (docs/method.md s.16).

    The command's correction is ub_t = lambda_t xt_t (s.3) and the estimate moves by
    xt_t = xt_{t-1} + tau ub_{t-1} + K_t y_t with the innovation y_t independent of xt_{t-1},
    so ub_t - ub_{t-1} = c_t xt_{t-1} + lambda_t K_t y_t, c_t = lambda_t - lambda_{t-1} +
    tau lambda_t lambda_{t-1}, whose covariance is c_t^2 Cov(xt_{t-1}) + lambda_t^2 K_t H_t P-_t
    (K S K' = K H P-, P-_t = P_{t-1} + M). LQG-MP holds while the tracker's limits are inactive;
    a jump of several standard deviations beyond max_joint_accel tau is clipped, and then the
    closed loop ends less accurate than predicted. joint_noise_var: diag(M) (default from the
    belief's model is not known here: pass it), rad^2."""
    if int(getattr(belief, "joint_state_size", belief.dof)) != int(belief.dof):
        # A lagged actuator (docs/method.md s.20): the engine's validity has the jump's spread
        # with the actuator's F_t = A + B L_{t-1} (s.19), which is the same quantity.
        v = _core.assess_validity(belief)
        step = np.asarray(max_joint_accel, dtype=float) * float(belief.tau)
        jump = np.asarray(v.correction_jump_std)
        return float(np.max(jump[1:] / step[None, :])) if jump.shape[0] > 1 else 0.0
    L = np.asarray(belief.L)
    lam = L[:, 0, 0] if L.ndim == 3 and L.shape[0] else np.zeros(0)
    steps = lam.size
    if steps < 2:
        return 0.0
    dof = int(belief.dof)
    n = int(belief.state_size)
    tau = float(belief.tau)
    K, H, P, R = (np.asarray(belief.K), np.asarray(belief.H), np.asarray(belief.P), np.asarray(belief.R))
    M = np.zeros(n)
    if joint_noise_var is not None:
        M[:dof] = np.asarray(joint_noise_var, dtype=float)
    t = np.arange(1, steps)
    Pm = P[t - 1] + np.eye(n)[None] * M[None, None, :]
    if n == dof:
        khp = np.einsum("tij,tjk,tki->ti", K[t], H[t], Pm)
        sx = np.einsum("tii->ti", R[t - 1][:, dof:, dof:])
        c = lam[t] - lam[t - 1] + tau * lam[t] * lam[t - 1]
        var = (c * c)[:, None] * sx + (lam[t] ** 2)[:, None] * khp
    else:
        # An uncertain target (docs/method.md s.12): ub = L_t xt with L_t = lambda_t [I, -Gamma]
        # and xt_t = F xt_{t-1} + K_t y_t, F = I + B L_{t-1}: the jump is C xt_{t-1} + L_t K_t y_t
        # with C = L_t F - L_{t-1}.
        F = np.broadcast_to(np.eye(n), (t.size, n, n)).copy()
        F[:, :dof, :] += tau * L[t - 1]
        C = np.einsum("tij,tjk->tik", L[t], F) - L[t - 1]
        Ecov = R[t - 1][:, n:, n:]
        KHP = np.einsum("tij,tjk,tkl->til", K[t], H[t], Pm)
        var = (np.einsum("tij,tjk,tik->ti", C, Ecov, C) + np.einsum("tij,tjk,tik->ti", L[t], KHP, L[t]))
    step = np.asarray(max_joint_accel, dtype=float) * tau
    return float(np.max(np.sqrt(np.clip(var, 0.0, None)) / step[None, :]))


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


def _shape_stage(ev: _Evaluator, checker: Any, limits: np.ndarray, rows_checked: bool) -> None:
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
        if rows_checked and not all(checker.valid(row) for row in q):
            ev.reject()   # a commanded row between the check's steps touches an obstacle
            return 1.0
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
             parts: Sequence[str] = PARTS, method: str = "exact", max_jump: float | None = None,
             min_gain: float = 1e-4, check_runs: int = 1000, settings: Any = None) -> Optimized:
    """Maximise the predicted success probability of tracking ``q_traj`` into ``box`` over the
    LQR weights, the timing and the shape of the path (docs/method.md s.16).

    model: vsplan.Model; q_traj (l+1, dof) rad, one row per control period, within the joint
    limits and max_joint_speed / max_joint_accel (rad/s, rad/s^2, a number or (dof,); default
    the engine's, vsplan.default_motion_limits, raised per joint to what q_traj itself
    commands); box: vsplan.ToleranceBox (3-D, or 6-D where the
    engine has orientation limits); alpha, beta: the start's LQR weights (> 0); seed: of the
    exact probability; max_evaluations (>= 1): propagations + probabilities at most, the start's
    included; max_seconds: wall-clock limit (None: none; with it the result depends on the
    machine's speed). path: the waypoints q_traj was parameterised from (default: its corners);
    obstacles, link_radius, fov_half_angle: as vsplan.plan, for the shape's validity check; P0:
    as vsplan.propagate; parts: which of "gains", "timing", "shape" to change; method: "exact" or
    "truncation". max_jump: the linear-regime constraint, the largest predicted standard
    deviation of the command's jump per period as a fraction of max_joint_accel tau
    (:func:`command_jump`; None: unconstrained); min_gain: a part's change is kept only when it
    adds at least this much probability. check_runs: closed-loop Monte Carlo runs that check the
    result where the tracker's limits may bind (0: no check), with the tracker ``settings`` (a
    vsplan.TrackerSettings: its gate, abort and limits; default: max_joint_speed and
    max_joint_accel; its alpha, beta and P0 are replaced). Returns an :class:`Optimized`; its
    probability is never below the start's. Raises ValueError naming the argument for bad input.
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
    if max_jump is not None:
        max_jump = _positive(max_jump, "max_jump")
    check_runs = _count(check_runs, "check_runs", 0)
    if settings is not None and not isinstance(settings, _core.TrackerSettings):
        raise ValueError(f"settings: expected a vsplan.TrackerSettings or None, got {type(settings).__name__}")
    try:
        min_gain = float(min_gain)
    except (TypeError, ValueError):
        min_gain = float("nan")
    if not (math.isfinite(min_gain) and min_gain >= 0):
        raise ValueError(f"min_gain: expected a finite probability >= 0, got {min_gain!r}")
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
    # Limits not given: the engine's defaults, raised to what q_traj itself commands (a
    # trajectory planned under faster limits is the arm's own evidence of them).
    if max_joint_speed is None and q0.shape[0] > 1:
        speed = np.maximum(speed, np.abs(np.diff(q0, axis=0)).max(axis=0) / tau)
    if max_joint_accel is None and q0.shape[0] > 2:
        accel = np.maximum(accel, np.abs(np.diff(q0, 2, axis=0)).max(axis=0) / tau ** 2)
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
    ev = _Evaluator(model, P0m, probability, max_evaluations, max_seconds, speed, accel, max_jump, min_gain)
    nseg = wp.shape[0] - 1
    x0 = math.log10(alpha / beta)
    start = {"path": wp, "fractions": np.ones(nseg), "accel_fraction": 1.0, "hold": 0}
    ev(q0, x0, beta, start, start=True)
    p_start = ev.best_p
    jump_start = float(ev.best["command_jump"]) if max_jump is not None else None
    gains: dict[str, float] = {p: 0.0 for p in PARTS}
    max_hold = max(10, (q0.shape[0] - 1) // 2)   # the duration grows at most about 2.5 times

    def staged(name: str, fn: Callable[[], None], share: float) -> None:
        before, incumbent, first = ev.best_p, ev.best, len(ev.history)
        ev.stage_cap = min(max_evaluations, ev.count + int(math.ceil(share * max_evaluations)))
        _run(fn)
        ev.stage_cap = max_evaluations
        if ev.best_p - before < min_gain:   # too little to be worth the change: keep the incumbent
            ev.best_p, ev.best = before, incumbent
            ev.history[first:] = [before] * (len(ev.history) - first)
        gains[name if name != "polish" else "gains"] += max(0.0, ev.best_p - before)

    if "gains" in parts:
        staged("gains", lambda: _gains_stage(ev, x0, polish_only=False), _SHARE["gains"])
    if "timing" in parts:
        staged("timing", lambda: _timing_stage(ev, max_hold), _SHARE["timing"])
    if "shape" in parts:
        share = _SHARE["shape"] + (0.0 if "gains" in parts else _SHARE["polish"])
        staged("shape", lambda: _shape_stage(ev, checker, limits, bool(obstacles)), share)
    if "gains" in parts and ("timing" in parts or "shape" in parts):
        staged("polish", lambda: _gains_stage(ev, ev.best["ratio"], polish_only=True), 1.0)
    ev.spent()   # records why it stopped, if a budget ran out

    checks: list[dict] = []
    if check_runs > 0 and ev.best["probability"] > p_start:
        _limit_check(ev, model, box, q0, x0, dict(start), p_start, gains, check_runs, seed,
                     settings, speed, accel, checks, "timing" in parts)
    b = ev.best
    best_q = np.asarray(b["trajectory"], dtype=float)
    if b["probability"] <= p_start:   # nothing better: the start, exactly
        best_q, b = q0, dict(start, trajectory=q0, ratio=x0, alpha=alpha, beta=beta, probability=p_start)
        ev.history = [p_start] * len(ev.history)
    belief = _core.propagate(model, best_q, alpha=b["alpha"], beta=b["beta"], P0=P0m,
                             max_joint_speed=speed, max_joint_accel=accel)
    if jump_start is None:
        jump_start = command_jump(_core.propagate(model, q0, alpha=alpha, beta=beta, P0=P0m, max_joint_speed=speed,
                                                  max_joint_accel=accel), accel, ev.M_diag)
    fr = np.asarray(b["fractions"], dtype=float)
    timing = {"speed_fractions": fr.tolist(), "accel_fraction": float(b["accel_fraction"]),
              "hold_s": float(b["hold"] * tau), "headroom": bool(b.get("headroom", False))}
    return Optimized(trajectory=best_q, alpha=float(b["alpha"]), beta=float(b["beta"]),
                     probability=float(b["probability"]), initial_probability=float(p_start),
                     initial_trajectory=q0, initial_alpha=alpha, initial_beta=beta,
                     path=np.asarray(b["path"], dtype=float), tau=tau, gains=gains, timing=timing,
                     evaluations=ev.count, seconds=time.perf_counter() - ev.t0,
                     history=np.asarray(ev.history, dtype=float), stopped=ev.stopped, seed=seed, method=method,
                     max_joint_speed=speed, max_joint_accel=accel, P0=P0m, belief=belief,
                     command_jump=command_jump(belief, accel, ev.M_diag), initial_command_jump=jump_start,
                     max_jump=max_jump, checks=checks)


def _limit_check(ev: _Evaluator, model: Any, box: Any, q0: np.ndarray, x0: float, start: dict, p_start: float,
                 gains: dict[str, float], runs: int, seed: int, settings: Any, speed: np.ndarray,
                 accel: np.ndarray, checks: list[dict], retime: bool) -> None:
    """The prediction holds while the tracker's speed and acceleration limits stay inactive
    (docs/method.md s.16). The result is run through the closed-loop Monte Carlo (``runs``
    runs, the tracker with its limits and gate); if the simulated rate does not agree with the
    prediction (docs/method.md s.15), the result's path is tried with headroom (the nominal's
    acceleration at 0.7 and 0.5 of the limit, the result's weights; ``retime``: only where the
    timing may change); if none of those agrees,
    log10(alpha / beta) is bisected back towards the start's (five steps, fewer once within
    min_gain of the trajectory's best), first on the result's trajectory, then on the start's.
    Of the candidates predicted more likely than the start that agree, the one with the highest
    simulated rate is kept; if none, the start stays."""
    base = settings if settings is not None else _core.TrackerSettings(max_joint_speed=speed, max_joint_accel=accel)
    best = dict(ev.best)

    def predict(q: np.ndarray, x: float) -> float:
        belief = _core.propagate(model, q, alpha=best["beta"] * 10.0 ** x, beta=best["beta"], P0=ev.P0,
                                 max_joint_speed=speed, max_joint_accel=accel)
        return float(ev.probability(belief))

    def check(q: np.ndarray, x: float) -> tuple[float, bool, float]:
        alpha = best["beta"] * 10.0 ** x
        p = predict(q, x)
        sim = _core.simulate(model, q, box, runs, seed=seed,
                             settings=base.replace(alpha=alpha, beta=best["beta"], P0=ev.P0))
        rate = float(sim.success_rate)
        ok = bool(_core.prediction_agrees(p, rate, runs))
        checks.append({"log10_ratio": x, "steps": int(q.shape[0] - 1), "predicted": p, "simulated": rate,
                       "agrees": ok})
        return p, ok, rate

    p, ok, _ = check(best["trajectory"], best["ratio"])
    if ok:
        return
    # Of the candidates that agree and are predicted more likely than the start, the one the
    # closed loop rates best (near the edge of agreement the clipping already costs; the earlier
    # on a tie). First the result's weights on its path with headroom: the nominal accelerating
    # and decelerating at a fraction of the limit leaves the tracker room to correct.
    found = None
    for f in (_HEADROOM if retime else ()):
        af = float(best["accel_fraction"]) * f
        q = _parameterize(best["path"], float(model.tau), speed, accel, best["fractions"], af, int(best["hold"]))
        p, ok, rate = check(q, best["ratio"])
        if ok and p > p_start and (found is None or rate > found[4]):
            found = (dict(best, accel_fraction=af, headroom=True), q, best["ratio"], p, rate)
    for state, q in ((best, np.asarray(best["trajectory"])), (dict(start, trajectory=q0), q0)):
        if found is not None:
            break
        lo, hi = min(x0, best["ratio"]), max(x0, best["ratio"])
        if state is best and lo == best["ratio"]:
            continue   # the result's own weights are the lower end: nothing to bisect on it
        p, ok, rate = check(q, lo)
        if not ok:
            continue   # not even the lower end agrees on this trajectory
        if p > p_start:
            found = (state, q, lo, p, rate)
        top = predict(q, hi)   # the most this trajectory could give: stop once within min_gain of it
        for _ in range(_BISECTIONS):
            mid = 0.5 * (lo + hi)
            p, ok, rate = check(q, mid)
            if ok:
                lo = mid
                if p > p_start and (found is None or rate > found[4]):
                    found = (state, q, mid, p, rate)
                if p >= top - ev.min_gain:
                    break
            else:
                hi = mid
        if found is not None:
            break
    before = ev.best_p
    if found is None:
        ev.best_p, ev.best = p_start, dict(start, trajectory=q0, ratio=x0, alpha=start.get("alpha"),
                                           beta=best["beta"], probability=p_start)
    else:
        state, q, x, p, _ = found
        ev.best_p = p
        ev.best = dict(state, trajectory=q, ratio=x, alpha=best["beta"] * 10.0 ** x, beta=best["beta"],
                       probability=p)
    if found is not None and found[0] is not best and found[1] is q0:   # the start's: all the gain is the weights'
        gains.update({k: 0.0 for k in gains}, gains=ev.best_p - p_start)
        return
    loss = before - ev.best_p   # taken from the parts' gains, the gains' first
    for k in ("gains", "timing", "shape"):
        take = min(loss, gains[k])
        gains[k] -= take
        loss -= take


def probability_grid(model: Any, q_traj: Any, box: Any, alphas: Sequence[float], betas: Sequence[float],
                     *, seed: int = 0, P0: Any = None, method: str = "exact",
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
