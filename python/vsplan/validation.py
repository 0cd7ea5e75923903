"""Validation of the predicted success probability against the closed loop (docs/method.md s.15).

The prediction of LQG-MP (``vsplan.propagate`` then the box probability by truncation and
exactly) is compared with a Monte Carlo of the full nonlinear closed loop (``vsplan.simulate``),
and the plain PBVS loop's linearised prediction (``vsplan.predict_pbvs``) with its own Monte
Carlo (``vsplan.simulate_pbvs``). :func:`validate_trajectory` is the core the command line
calls for one scenario; :func:`default_suite` and :func:`run_suite` make the table of
``scripts/validate.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, asdict
from typing import Any, Sequence

import numpy as np

from vsplan import _core, models
from vsplan.scenario import transform

__all__ = [
    "ValidationScenario",
    "ValidationResult",
    "validate_trajectory",
    "timed_for_tracker",
    "default_tracker",
    "tracker_belief",
    "tracker_simulation",
    "default_suite",
    "build_scenario",
    "validate_scenario",
    "run_suite",
    "format_table",
]

_DEG = math.pi / 180.0


def _transform(xyz: Sequence[float], rpy_deg: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 from a translation (m) and roll-pitch-yaw (deg), the scenario files' convention."""
    return transform(xyz, np.radians(np.asarray(rpy_deg, dtype=float)))


@dataclass
class ValidationResult:
    """One row of the validation table; probabilities in [0, 1], covariances in m^2."""

    name: str
    runs: int
    steps: int
    predicted_truncation: float
    predicted_exact: float
    simulated: float
    ci_low: float
    ci_high: float
    diverged: int
    cov_rel_error: float            # |Sigma_sim - Sigma_pred|_F / |Sigma_pred|_F
    predicted_cov: np.ndarray = field(repr=False)
    simulated_cov: np.ndarray = field(repr=False)
    pbvs_runs: int = 0
    pbvs_predicted: float = float("nan")
    pbvs_simulated: float = float("nan")
    pbvs_ci_low: float = float("nan")
    pbvs_ci_high: float = float("nan")
    pbvs_diverged: int = 0
    pbvs_cov_rel_error: float = float("nan")
    pbvs_mean_error: float = float("nan")   # |mean final position - target|, m

    @property
    def difference(self) -> float:
        """predicted_exact - simulated."""
        return self.predicted_exact - self.simulated

    @property
    def standard_error(self) -> float:
        """Binomial standard error of the simulated rate."""
        r = self.simulated
        return math.sqrt(r * (1 - r) / self.runs)

    @property
    def agrees(self) -> bool:
        """The one agreement rule (vsplan.prediction_agrees, docs/method.md s.15)."""
        return bool(_core.prediction_agrees(self.predicted_exact, self.simulated, self.runs))

    @property
    def pbvs_difference(self) -> float:
        return self.pbvs_predicted - self.pbvs_simulated

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["predicted_cov"] = self.predicted_cov.tolist()
        d["simulated_cov"] = self.simulated_cov.tolist()
        d.update(difference=self.difference, standard_error=self.standard_error, agrees=self.agrees,
                 pbvs_difference=self.pbvs_difference)
        return d


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def default_tracker(model: Any, *, alpha: float = 1.0, beta: float = 1.0, P0: Any = None) -> Any:
    """The tracker of a model that has no scenario (the suite's): these LQR weights and P0, the
    engine's gate and abort, and the engine's default motion limits -- what a scenario that gives
    no limits gets (Scenario.motion_limits, Scenario.tracker_settings)."""
    speed, accel = _core.default_motion_limits(model.dof)
    return _core.TrackerSettings(alpha=float(alpha), beta=float(beta), P0=P0, max_joint_speed=np.asarray(speed),
                                 max_joint_accel=np.asarray(accel))


def tracker_belief(model: Any, q_traj: np.ndarray, settings: Any, *, check_limits: bool = True) -> Any:
    """LQG-MP along ``q_traj`` for the tracker ``settings`` (a vsplan.TrackerSettings): its LQR
    weights, P0 and limits, its validity assessed against it (docs/method.md s.3-5, s.19). The one
    prediction the commands (vsplan.pipeline.predict) and the validation suite make."""
    return _core.propagate(model, q_traj, alpha=settings.alpha, beta=settings.beta, P0=settings.P0,
                           max_joint_speed=settings.max_joint_speed, max_joint_accel=settings.max_joint_accel,
                           check_limits=bool(check_limits), settings=settings.replace(check_limits=bool(check_limits)))


def tracker_simulation(model: Any, belief: Any, box: Any, runs: int, seed: int, settings: Any, **kw: Any) -> Any:
    """The closed-loop Monte Carlo of the tracker ``settings`` on the belief's trajectory with its
    gains (vsplan.simulate, docs/method.md s.15): the one the commands (vsplan.pipeline.simulate_plan)
    and the validation suite run. ``kw``: vsplan.simulate's other keywords (threads, keep_runs, ...)."""
    return _core.simulate(model, belief, box, runs, seed=seed, settings=settings, **kw)


def validate_trajectory(model, q_traj, box, runs: int = 10000, seed: int = 0, threads: int = 0,
                        alpha: float = 1.0, beta: float = 1.0, P0=None, name: str = "scenario",
                        q_start=None, pbvs_runs: int = 0, pbvs_gain: float = 0.5,
                        pbvs_steps: int = 200, *, settings: Any = None) -> ValidationResult:
    """Prediction of LQG-MP along ``q_traj`` against ``runs`` closed-loop runs, and (with
    ``pbvs_runs`` > 0) the PBVS loop from ``q_start`` (default ``q_traj[0]``) against its
    Monte Carlo. ``box`` is a ``vsplan.ToleranceBox``.

    ``settings``: the tracker validated (a vsplan.TrackerSettings: a scenario's
    Scenario.tracker_settings()); default :func:`default_tracker` with ``alpha``, ``beta`` and
    ``P0``: the engine's default limits, gate and abort. The prediction and the Monte Carlo are
    those of the commands (:func:`tracker_belief`, :func:`tracker_simulation`), limits included."""
    q_traj = np.asarray(q_traj, dtype=float)
    if settings is None:
        settings = default_tracker(model, alpha=alpha, beta=beta, P0=P0)
    belief = tracker_belief(model, q_traj, settings)
    cov = np.array(belief.ee_cov[-1])
    p_trunc = _core.success_probability(belief, box, method="truncation")
    p_exact = _core.success_probability(belief, box, method="exact", seed=seed)
    # Only the summary is read: no per-run output is kept, so memory does not grow with runs.
    sim = tracker_simulation(model, belief, box, runs, seed, settings, threads=threads, keep_runs=False)
    lo, hi = sim.confidence_interval
    res = ValidationResult(
        name=name, runs=runs, steps=q_traj.shape[0] - 1, predicted_truncation=p_trunc, predicted_exact=p_exact,
        simulated=sim.success_rate, ci_low=lo, ci_high=hi, diverged=sim.diverged,
        cov_rel_error=_rel(np.array(sim.final_cov), cov), predicted_cov=cov, simulated_cov=np.array(sim.final_cov))
    if pbvs_runs > 0:
        P0 = settings.P0
        q0 = q_traj[0] if q_start is None else np.asarray(q_start, dtype=float)
        pred = _core.predict_pbvs(model, q0, gain=pbvs_gain, steps=pbvs_steps, P0=P0)
        psim = _core.simulate_pbvs(model, q0, box, pbvs_runs, seed=seed + 1, gain=pbvs_gain, steps=pbvs_steps,
                                   threads=threads, P0=P0, keep_runs=False)
        res.pbvs_runs = pbvs_runs
        res.pbvs_predicted = pred.probability(box, method="exact", seed=seed)
        res.pbvs_simulated = psim.success_rate
        res.pbvs_ci_low, res.pbvs_ci_high = psim.confidence_interval
        res.pbvs_diverged = psim.diverged
        res.pbvs_cov_rel_error = _rel(np.array(psim.final_cov), np.array(pred.ee_cov[-1]))
        res.pbvs_mean_error = float(np.linalg.norm(np.array(psim.final_mean) - np.asarray(box.center)))
    return res


# ------------------------------------------------------------------------------ the suite

@dataclass
class ValidationScenario:
    """A capture built from the Python API: the target is the tool pose at ``q_goal_deg``
    (so the capture pose is reachable), the start is the inverse kinematics of the capture pose
    backed off by ``back_off_m`` along the tool's -z and turned by ``start_rpy_deg``, and the
    nominal trajectory interpolates the joints straight from the start to the IK goal."""

    name: str
    robot: str                              # a shipped model name
    q_goal_deg: Sequence[float]
    hand_eye_xyz_m: Sequence[float]
    hand_eye_rpy_deg: Sequence[float] = (0.0, 0.0, 0.0)
    joint_noise_std_deg: Sequence[float] = (0.01, 0.05, 0.03, 0.02, 0.01, 0.02)
    camera_noise: dict = field(default_factory=dict)   # CameraNoise keyword arguments
    half_width_mm: Sequence[float] = (2.5, 2.5, 2.5)
    tau: float = 0.05
    back_off_m: float = 0.2
    start_rpy_deg: Sequence[float] = (4.0, -3.0, 5.0)
    max_joint_speed: float = 0.25            # rad/s, sets the number of steps
    min_steps: int = 40


def build_scenario(sc: ValidationScenario) -> dict[str, Any]:
    """Model, box, start, goal and nominal trajectories of a suite scenario: ``q_traj`` the
    constant-speed line (for a tracker without limits), ``q_timed`` the same path rest to rest
    with room for the limited tracker (:func:`timed_for_tracker`)."""
    robot = _load_shipped(sc.robot)
    q_goal = np.asarray(sc.q_goal_deg, dtype=float) * _DEG
    bTo = robot.fk(q_goal)
    camera = _core.EyeInHandCamera(_transform(sc.hand_eye_xyz_m, sc.hand_eye_rpy_deg),
                                   _core.CameraNoise(**sc.camera_noise))
    model = _core.Model(robot, camera, bTo, np.asarray(sc.joint_noise_std_deg, dtype=float) * _DEG, sc.tau)
    T_start = bTo @ _transform((0.0, 0.0, -sc.back_off_m), sc.start_rpy_deg)
    # No random restarts: the start stays on the goal's IK branch, next to it.
    ik_start = robot.ik(T_start, q_goal, seed=1, max_restarts=0)
    if not ik_start.success:
        raise ValueError(f"scenario {sc.name!r}: no IK solution for the start pose next to q_goal")
    q_start = ik_start.q
    ik_goal = robot.ik(bTo, q_start, seed=2, max_restarts=0)
    if not ik_goal.success:
        raise ValueError(f"scenario {sc.name!r}: no IK solution for the capture pose from the start")
    q_end = ik_goal.q
    span = float(np.max(np.abs(q_end - q_start)))
    steps = max(sc.min_steps, int(math.ceil(span / (sc.max_joint_speed * sc.tau))))
    s = np.linspace(0.0, 1.0, steps + 1)[:, None]
    q_traj = q_start[None, :] + s * (q_end - q_start)[None, :]
    box = _core.ToleranceBox(bTo[:3, 3], np.asarray(sc.half_width_mm, dtype=float) * 1e-3)
    return dict(model=model, box=box, q_start=q_start, q_goal=q_end, q_traj=q_traj, target=bTo,
                q_timed=timed_for_tracker(model, q_start, q_end, sc.max_joint_speed))


#: The part of each of the tracker's limits a suite trajectory's nominal uses (docs/method.md s.19:
#: room for the corrections, as the planner's limit_fraction leaves).
SUITE_LIMIT_FRACTION = 0.5


def timed_for_tracker(model: Any, q_start: np.ndarray, q_end: np.ndarray, max_speed: float) -> np.ndarray:
    """The straight joint path from q_start to q_end, rest to rest (vsplan.time_parameterize) at
    SUITE_LIMIT_FRACTION of the default tracker's limits (and at most ``max_speed`` rad/s): a
    trajectory the limited tracker (:func:`default_tracker`) can follow with room to correct. The
    constant-speed line ``q_traj`` of :func:`build_scenario` starts and stops with a jump in velocity
    that only a tracker without acceleration limits follows."""
    speed, accel = (np.asarray(v, dtype=float) for v in _core.default_motion_limits(model.dof))
    return np.asarray(_core.time_parameterize(np.vstack([q_start, q_end]), float(model.tau),
                                              np.minimum(speed, max_speed) * SUITE_LIMIT_FRACTION,
                                              accel * SUITE_LIMIT_FRACTION))


def _load_shipped(name: str):
    return models.load(name)


def default_suite() -> list[ValidationScenario]:
    """Five captures over four arms, hand-eye transforms, box sizes and noise levels."""
    return [
        ValidationScenario("puma560-paper", "puma560", (86.0, 52.17, -158.17, -8.0, -82.0, 0.0),
                           (0.0, 0.05, -0.15), back_off_m=0.15),
        ValidationScenario("ur5-tilted-cam", "ur5", (10.0, -100.0, 100.0, -90.0, -90.0, 30.0),
                           (0.03, 0.0, -0.12), (5.0, -4.0, 90.0), half_width_mm=(2.0, 2.0, 2.0),
                           joint_noise_std_deg=(0.02, 0.04, 0.04, 0.03, 0.02, 0.02)),
        ValidationScenario("ur10-noisy-cam", "ur10", (-30.0, -80.0, 90.0, -100.0, -90.0, 0.0),
                           (0.0, -0.06, -0.2), (0.0, 3.0, 0.0), half_width_mm=(3.0, 3.0, 4.0),
                           camera_noise=dict(k_xy=0.01, k_z=0.016, k_rxy=0.07, k_rz=0.084),
                           joint_noise_std_deg=(0.015, 0.03, 0.03, 0.02, 0.02, 0.02)),
        ValidationScenario("ur3-small-box", "ur3", (45.0, -90.0, 80.0, -80.0, -90.0, 10.0),
                           (0.0, 0.04, -0.1), half_width_mm=(1.5, 1.5, 2.0),
                           joint_noise_std_deg=(0.02, 0.03, 0.03, 0.02, 0.02, 0.02), tau=0.04,
                           back_off_m=0.1),
        ValidationScenario("puma560-quiet-flat-box", "puma560", (60.0, 40.0, -150.0, 10.0, -70.0, 20.0),
                           (0.02, 0.0, -0.18), (-3.0, 0.0, 0.0), half_width_mm=(2.0, 3.0, 1.5),
                           joint_noise_std_deg=(0.005, 0.025, 0.015, 0.01, 0.005, 0.01),
                           camera_noise=dict(k_xy=0.0025, k_z=0.004), tau=0.1, back_off_m=0.25),
    ]


def validate_scenario(sc: ValidationScenario, *, runs: int = 10000, seed: int = 0, threads: int = 0,
                      pbvs_runs: int = 2000, pbvs_gain: float = 0.5, pbvs_steps: int = 200) -> ValidationResult:
    """Build one suite scenario and validate it (:func:`validate_trajectory`): the default tracker,
    limits included, on the rest-to-rest trajectory timed for it (``q_timed``)."""
    b = build_scenario(sc)
    # The shipped tracker (its limits, gate and abort) on a trajectory timed for it.
    return validate_trajectory(b["model"], b["q_timed"], b["box"], runs=runs, seed=seed, threads=threads,
                               name=sc.name, q_start=b["q_start"], pbvs_runs=pbvs_runs, pbvs_gain=pbvs_gain,
                               pbvs_steps=pbvs_steps)


def run_suite(*, scenarios: Sequence[ValidationScenario] | None = None, runs: int = 10000, seed: int = 0,
              threads: int = 0, pbvs_runs: int = 2000, pbvs_gain: float = 0.5,
              pbvs_steps: int = 200) -> list[ValidationResult]:
    """Validate every scenario (default: :func:`default_suite`)."""
    return [validate_scenario(sc, runs=runs, seed=seed + 1000 * i, threads=threads, pbvs_runs=pbvs_runs,
                              pbvs_gain=pbvs_gain, pbvs_steps=pbvs_steps)
            for i, sc in enumerate(scenarios if scenarios is not None else default_suite())]


def format_table(results: Sequence[ValidationResult]) -> str:
    """The validation table: probabilities in %, differences in points and standard errors."""
    head = (f"{'scenario':<24} {'steps':>5} {'trunc %':>8} {'exact %':>8} {'sim %':>7} {'95% CI':>15} "
            f"{'diff pt':>8} {'diff/se':>7} {'cov err':>7} {'div':>4} {'ok':>3}")
    lines = ["LQG tracking: prediction (LQG-MP) vs closed-loop Monte Carlo", head, "-" * len(head)]
    for r in results:
        lines.append(
            f"{r.name:<24} {r.steps:>5} {100 * r.predicted_truncation:>8.2f} {100 * r.predicted_exact:>8.2f} "
            f"{100 * r.simulated:>7.2f} {f'[{100 * r.ci_low:.1f}, {100 * r.ci_high:.1f}]':>15} "
            f"{100 * r.difference:>+8.2f} {r.difference / r.standard_error:>+7.2f} {100 * r.cov_rel_error:>6.1f}% "
            f"{r.diverged:>4} {'yes' if r.agrees else 'NO':>3}")
    if any(r.pbvs_runs for r in results):
        head2 = (f"{'scenario':<24} {'runs':>6} {'pred %':>8} {'sim %':>7} {'95% CI':>15} {'diff pt':>8} "
                 f"{'cov err':>7} {'|mean-target| mm':>17} {'div':>4}")
        lines += ["", "PBVS baseline: linearised prediction vs Monte Carlo", head2, "-" * len(head2)]
        for r in results:
            if not r.pbvs_runs:
                continue
            lines.append(
                f"{r.name:<24} {r.pbvs_runs:>6} {100 * r.pbvs_predicted:>8.2f} {100 * r.pbvs_simulated:>7.2f} "
                f"{f'[{100 * r.pbvs_ci_low:.1f}, {100 * r.pbvs_ci_high:.1f}]':>15} {100 * r.pbvs_difference:>+8.2f} "
                f"{100 * r.pbvs_cov_rel_error:>6.1f}% {1e3 * r.pbvs_mean_error:>17.3f} {r.pbvs_diverged:>4}")
    return "\n".join(lines)
