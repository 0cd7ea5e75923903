"""Noise parameters from logs: the camera's measurement noise and the arm's motion noise.

Both fits are maximum likelihood under the models the prediction uses (docs/method.md s.1,
s.9), with 95 % intervals:

- :func:`calibrate_joints`: per-period joint residuals ``r_t = q_t - q_{t-1} - tau qd_{t-1}``,
  ``r ~ N(0, sigma_j^2)``; ``sigma_j^2 = mean(r^2)`` and the exact chi-square interval
  (``T sigma_hat^2 / sigma^2 ~ chi2(T)``).
- :func:`calibrate_camera`, ``model="paper"``: repeated pose6 measurements at K static
  configurations; each configuration's mean is a nuisance parameter, removed by taking the
  likelihood of the deviations from it (each component's sum of squares is
  ``sigma_ki^2 chi2(J_k - 1)``, sigma from the paper's formula at that configuration's distance
  and viewing angle). The six coefficients maximise it; their intervals are Fisher intervals
  (estimate +- 1.96 standard errors from the expected information, clipped at 0).
- :func:`calibrate_camera`, ``model="points"``: the same deviations with the full covariance
  ``pixel_std^2 N1_k``, ``N1_k = (G'G)^-1`` of the PointCamera at the configuration; the
  whitened sum of squares is ``pixel_std^2 chi2(6 sum(J_k - 1))``, so the estimate and its
  interval are exact chi-square ones.

Logs are CSV files (documented in docs/calibration.md, written by :func:`write_joint_log` and
:func:`write_camera_log`; :func:`record_joint_log` and :func:`record_camera_log` make them with a
:class:`vsplan.arm.SimulatedArm`):

- joint log: header ``t_s,q1_rad,...,qn_rad,qd1_rad_s,...,qdn_rad_s``; row t holds the joint
  positions read at period t and the velocity command sent for period t (the last row's command
  is not used); t_s steps by the control period.
- camera log: header ``config,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad`` (optionally followed by
  ``q1_rad,...``, the configuration, not used by the fit); one row per measurement, rows of one
  static configuration sharing the integer ``config``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from vsplan import _core, files, toml_edit
from vsplan.arm import SimulatedArm
from vsplan.toml_edit import toml_value

__all__ = [
    "JointCalibration",
    "CameraCalibration",
    "calibrate_joints",
    "calibrate_camera",
    "read_joint_log",
    "read_camera_log",
    "write_joint_log",
    "write_camera_log",
    "record_joint_log",
    "record_camera_log",
    "calibration_configurations",
    "update_scenario_text",
    "figure",
]

POSE_COLUMNS = ["x_m", "y_m", "z_m", "rx_rad", "ry_rad", "rz_rad"]
PAPER_PARAMETERS = ["k_xy", "k_z", "k_rxy", "k_rz", "floor_t", "floor_r"]
_LEVEL = 0.95
#: The JSON (and scenario file) name of each fitted camera parameter: the scenario's key, with
#: its unit (the scenario summary's doc["scenario"]["camera_noise"] names them so too).
CAMERA_NAMES = {"k_xy": "k_xy", "k_z": "k_z", "k_rxy": "k_rxy", "k_rz": "k_rz", "floor_t": "floor_t_m",
                "floor_r": "floor_r_rad", "pixel_std": "pixel_std_px"}
_UNITS = ("rad", "px", "m", "s")


def interval_name(name: str) -> str:
    """The JSON name of the interval of the quantity ``name``: ``<quantity>_ci_<unit>``
    ("joint_noise_std_rad" -> "joint_noise_std_ci_rad", "k_xy" -> "k_xy_ci")."""
    for unit in _UNITS:
        if name.endswith("_" + unit):
            return f"{name[: -len(unit) - 1]}_ci_{unit}"
    return f"{name}_ci"


# --------------------------------------------------------------------------------------
# Results


@dataclass
class CameraCalibration:
    """Camera noise: ``noise`` (a CameraNoise, model "paper") or ``pixel_std`` (pixels, model
    "points"), and ``ci``: parameter name -> (lo, hi) at 95 %.

    ``distance`` (K,) m, ``angle`` (K,) rad, ``measured_std`` (K, 6) and ``fitted_std`` (K, 6) are
    per configuration (the sample stds of the pose6 components and the fitted model's), for
    :func:`figure`; ``counts`` (K,) the measurements per configuration."""

    model: str
    noise: Any = None
    pixel_std: float | None = None
    ci: dict[str, tuple[float, float]] = field(default_factory=dict)
    estimates: dict[str, float] = field(default_factory=dict)
    distance: np.ndarray = field(default_factory=lambda: np.zeros(0))
    angle: np.ndarray = field(default_factory=lambda: np.zeros(0))
    measured_std: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    fitted_std: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    counts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def configurations(self) -> int:
        return int(len(self.counts))

    @property
    def measurements(self) -> int:
        return int(np.sum(self.counts))

    def to_dict(self) -> dict:
        """The fit for a JSON report: each parameter under its scenario name (CAMERA_NAMES, SI
        units) and its interval beside it (interval_name)."""
        out: dict[str, Any] = {"model": self.model}
        for k in self.estimates:   # the values a scenario gets (to_toml): a floor at 0 is 1e-12
            v = self.pixel_std if self.model == "points" else getattr(self.noise, k)
            out[CAMERA_NAMES[k]] = float(v)
            out[interval_name(CAMERA_NAMES[k])] = [float(x) for x in self.ci[k]]
        return out | {"level": _LEVEL, "configurations": self.configurations, "measurements": self.measurements}

    def scenario_values(self) -> dict[str, dict[str, Any]]:
        """The scenario keys it sets, in file units."""
        if self.model == "points":
            return {"camera": {"pixel_std_px": float(self.pixel_std)}}
        n = self.noise
        return {"camera": {"k_xy": n.k_xy, "k_z": n.k_z, "k_rxy": n.k_rxy, "k_rz": n.k_rz,
                           "floor_t_m": n.floor_t, "floor_r_rad": n.floor_r}}

    def to_toml(self) -> str:
        """A scenario fragment (``[camera]`` keys) with the intervals as comments."""
        lines = [f"# camera noise ({self.model} model) from {self.measurements} measurements at "
                 f"{self.configurations} configurations, maximum likelihood; 95 % intervals:"]
        lines += [f"#   {CAMERA_NAMES[k]}: [{lo:.4g}, {hi:.4g}]" for k, (lo, hi) in self.ci.items()]
        return "\n".join(lines) + "\n" + _fragment(self.scenario_values())

    def __repr__(self) -> str:
        est = ", ".join(f"{k}={v:.4g}" for k, v in self.estimates.items())
        return f"CameraCalibration(model={self.model!r}, {est}, configurations={self.configurations})"


# --------------------------------------------------------------------------------------
# Joints (docs/method.md s.20): the actuator models fitted per joint, compared by likelihood

#: The actuator models calibrate_joints fits, in the order they are listed.
ACTUATORS = ("integrator", "position_servo", "velocity_lag")
#: The residuals' whiteness test: a p-value below this warns.
WHITENESS_LEVEL = 0.01
#: The penalty per fitted parameter of the model comparison, in -2 log-likelihood: a model with
#: more parameters is chosen only when it gains more than this per parameter (the 99 % point of
#: chi-square(1), so an integrator's log is taken for a lagged actuator in about 1 % of logs or less).
PARAMETER_PENALTY = 6.634896601021214
#: A residual this many robust stds out is a seam between motions, not noise.
_SEAM_SIGMAS = 25.0


@dataclass
class JointCalibration:
    """The arm's actuator and per-period joint noise from a joint log (docs/method.md s.20).

    ``actuator`` is the model the log supports ("integrator", "position_servo" or
    "velocity_lag": the smallest -2 log-likelihood + PARAMETER_PENALTY per parameter, summed over
    the joints); ``std`` (dof,) rad and ``ci``
    (dof, 2) its noise stds with 95 % intervals; ``time_constant_s`` (dof,) and
    ``time_constant_ci`` (dof, 2) its time constants (zeros for the integrator);
    ``whiteness_p`` (dof,) the Ljung-Box p-values of its residuals (small: the model leaves them
    correlated); ``models``: every model's fit per joint ({name: {"std", "ci", "time_constant_s",
    "time_constant_ci", "loglik", "criterion", "whiteness_p"}}); ``warnings``: what the user should
    know (correlated residuals, by joint); ``periods`` residuals per joint over ``segments``
    motions."""

    std: np.ndarray
    ci: np.ndarray
    periods: int
    tau: float
    actuator: str = "integrator"
    time_constant_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    time_constant_ci: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    whiteness_p: np.ndarray = field(default_factory=lambda: np.zeros(0))
    models: dict[str, dict[str, Any]] = field(default_factory=dict)
    segments: int = 1
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        """The fit for a JSON report, under the scenario summary's names (joint_noise_std_rad,
        servo_time_constant_s, tau_s), each interval beside its estimate (<quantity>_ci_<unit>);
        every model's fit in ``models`` under the same names."""
        models = {k: {_MODEL_NAMES.get(f, f): (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v)
                      for f, v in m.items()}
                  for k, m in self.models.items()}
        return {"joint_noise_std_rad": self.std.tolist(), "joint_noise_std_ci_rad": self.ci.tolist(),
                "periods": self.periods, "tau_s": self.tau, "level": _LEVEL, "actuator": self.actuator,
                "servo_time_constant_s": self.time_constant_s.tolist(),
                "servo_time_constant_ci_s": self.time_constant_ci.tolist(),
                "whiteness_p": self.whiteness_p.tolist(), "segments": self.segments, "models": models,
                "warnings": list(self.warnings)}

    def actuator_model(self):
        """The fitted actuator as a vsplan.Actuator (for vsplan.Model(..., actuator=))."""
        if self.actuator == "integrator":
            return _core.Actuator("integrator")
        return _core.Actuator(self.actuator, [float(v) for v in self.time_constant_s])

    def scenario_values(self) -> dict[str, dict[str, Any]]:
        """The scenario keys it sets, in file units."""
        motion: dict[str, Any] = {"joint_noise_std_deg": [float(v) for v in np.degrees(self.std)],
                                  "actuator": self.actuator}
        if self.actuator != "integrator":
            motion["servo_time_constant_s"] = [float(v) for v in self.time_constant_s]
        return {"motion": motion}

    def to_toml(self) -> str:
        """A scenario fragment ([motion] actuator, servo_time_constant_s, joint_noise_std_deg) with
        the intervals and the model comparison as comments."""
        lo, hi = np.degrees(self.ci).T
        lines = [f"# joint actuator and noise from {self.periods} periods in {self.segments} motion(s) "
                 f"(tau = {self.tau:g} s), maximum likelihood; the log supports {self.actuator!r}",
                 "# -2 log-likelihood + penalty per model (lower is better): "
                 + ", ".join(f"{k} {m['criterion']:.1f}" for k, m in self.models.items()),
                 "# 95 % intervals of the noise std, deg: " + ", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in zip(lo, hi))]
        if self.actuator != "integrator":
            lines.append("# 95 % intervals of the time constants, s: "
                         + ", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in self.time_constant_ci))
        lines += [f"# warning: {w}" for w in self.warnings]
        return "\n".join(lines) + "\n" + _fragment(self.scenario_values())

    def __repr__(self) -> str:
        tc = "" if self.actuator == "integrator" else f", time_constant_s={np.round(self.time_constant_s, 5).tolist()}"
        return (f"JointCalibration(actuator={self.actuator!r}{tc}, std_deg={np.round(np.degrees(self.std), 5).tolist()}, "
                f"periods={self.periods}, segments={self.segments})")


# The JSON names of a model's fit (JointCalibration.models' fields).
_MODEL_NAMES = {"std": "joint_noise_std_rad", "ci": "joint_noise_std_ci_rad", "time_constant_s": "servo_time_constant_s",
                "time_constant_ci": "servo_time_constant_ci_s"}


def _segment_bounds(segments, rows: int) -> list[tuple[int, int]]:
    """[(first row, end row)) of each motion: rows whose label differs from the row before begin one."""
    if segments is None:
        return [(0, rows)]
    s = np.asarray(segments).reshape(-1)
    if s.shape[0] != rows:
        raise ValueError(f"segments: expected one label per row of q_measured ({rows}), got {s.shape[0]}")
    starts = [0] + [i for i in range(1, rows) if s[i] != s[i - 1]]
    return list(zip(starts, starts[1:] + [rows]))


def _ljung_box(r_segments: list[np.ndarray], fitted: int = 0) -> float:
    """The Ljung-Box p-value of residuals (one array per motion, never correlated across a seam):
    Q = N (N + 2) sum_k rho_k^2 / (N - k), k = 1..h, against chi-square(h - fitted)."""
    from scipy.stats import chi2

    x = [r - r.mean() for r in r_segments if r.size > 2]
    n = sum(r.size for r in x)
    if n < 8:
        return float("nan")
    h = int(min(10, max(2, n // 5)))
    den = sum(float(r @ r) for r in x)
    if den <= 0:
        return float("nan")
    q = 0.0
    for k in range(1, h + 1):
        rho = sum(float(r[k:] @ r[:-k]) for r in x if r.size > k) / den
        q += rho * rho / (n - k)
    q *= n * (n + 2)
    return float(chi2.sf(q, max(1, h - fitted)))


class _JointFit:
    """One joint's log, cut into motions, and the residuals of each actuator model at a time
    constant T (docs/method.md s.20):

    - integrator: e_t = q_t - q_{t-1} - tau u_{t-1};
    - position_servo: the target r_t = q_0 + tau sum u (the arm at rest at each motion's start),
      e_t = (q_t - r_t) - a (q_{t-1} - r_t) - c, a = e^{-tau/T}, c a constant per motion (a
      servo's static offset, e.g. from gravity);
    - velocity_lag: the drive's velocity v_t = b v_{t-1} + (1 - b) u_{t-1} (v_0 = 0),
      e_t = q_t - q_{t-1} - T (1 - b) v_{t-1} - (tau - T (1 - b)) u_{t-1}, b = e^{-tau/T}."""

    def __init__(self, q: np.ndarray, u: np.ndarray, tau: float, bounds: list[tuple[int, int]]):
        self.tau = tau
        self.parts = [(q[a:b], u[a:b - 1]) for a, b in bounds if b - a >= 2]
        self.n = sum(p[0].shape[0] - 1 for p in self.parts)

    def residuals(self, model: str, T: float = 0.0) -> list[np.ndarray]:
        from scipy.signal import lfilter

        tau, out = self.tau, []
        for q, u in self.parts:
            if model == "integrator":
                out.append(q[1:] - q[:-1] - tau * u)
            elif model == "position_servo":
                a = math.exp(-tau / T)
                r = q[0] + tau * np.concatenate([[0.0], np.cumsum(u)])
                e = (q[1:] - r[1:]) - a * (q[:-1] - r[1:])
                out.append(e - e.mean())
            else:
                om = -math.expm1(-tau / T)
                v = lfilter([0.0, om], [1.0, -(1.0 - om)], u)   # v_t = (1 - om) v_{t-1} + om u_{t-1}
                out.append(q[1:] - q[:-1] - T * om * v - (tau - T * om) * u)
        return out

    def ss(self, model: str, T: float = 0.0) -> float:
        return float(sum(float(e @ e) for e in self.residuals(model, T)))

    def extra_parameters(self, model: str) -> int:
        """Parameters besides the noise std: the time constant, and a servo's offset per motion."""
        return 0 if model == "integrator" else 1 + (len(self.parts) if model == "position_servo" else 0)

    def fit(self, model: str) -> dict[str, Any]:
        from scipy.optimize import brentq, minimize_scalar
        from scipy.stats import chi2

        n, tau = self.n, self.tau
        T_hat, T_ci = 0.0, (0.0, 0.0)
        if model != "integrator":
            # The profile likelihood in log T over [tau / 1000, 1000 tau]: a grid, then Brent.
            lo_b, hi_b = math.log(tau * 1e-3), math.log(tau * 1e3)
            grid = np.linspace(lo_b, hi_b, 61)
            vals = [self.ss(model, math.exp(g)) for g in grid]
            k = int(np.argmin(vals))
            a, b = grid[max(0, k - 1)], grid[min(len(grid) - 1, k + 1)]
            res = minimize_scalar(lambda g: self.ss(model, math.exp(g)), bounds=(a, b), method="bounded",
                                  options={"xatol": 1e-7})
            g_hat = float(res.x) if res.fun <= vals[k] else float(grid[k])
            ss_hat = min(float(res.fun), vals[k])
            T_hat = math.exp(g_hat)
            # 95 %: 2 (l_hat - l(T)) = n ln(SS(T) / SS_hat) <= chi2_1(0.95), the other parameters profiled.
            crit = float(chi2.ppf(_LEVEL, 1))
            f = lambda g: n * math.log(self.ss(model, math.exp(g)) / ss_hat) - crit  # noqa: E731
            ends = []
            for edge in (lo_b, hi_b):
                ends.append(math.exp(brentq(f, min(edge, g_hat), max(edge, g_hat), xtol=1e-9))
                            if f(edge) > 0 else math.exp(edge) if edge == hi_b else 0.0)
            T_ci = (ends[0], ends[1])
        else:
            ss_hat = self.ss(model)
        dof_res = max(1, n - self.extra_parameters(model))
        if ss_hat <= 0:
            raise ValueError("q_measured: a joint follows its commands exactly (zero residual); no noise to estimate "
                             "(are the positions the commanded ones?)")
        std = math.sqrt(ss_hat / n)
        ci = (math.sqrt(ss_hat / chi2.ppf(0.5 + _LEVEL / 2, dof_res)), math.sqrt(ss_hat / chi2.ppf(0.5 - _LEVEL / 2, dof_res)))
        loglik = -0.5 * n * (math.log(2 * math.pi * ss_hat / n) + 1.0)
        k = 1 + self.extra_parameters(model)
        return {"std": std, "ci": ci, "time_constant_s": T_hat, "time_constant_ci": T_ci, "loglik": loglik,
                "criterion": PARAMETER_PENALTY * k - 2 * loglik,
                "whiteness_p": _ljung_box(self.residuals(model, T_hat), 0)}


def calibrate_joints(q_measured, qd_commanded, tau: float, segments=None,
                     *, actuators: Sequence[str] = ACTUATORS) -> JointCalibration:
    """The arm's actuator model and per-period joint noise from a joint log (docs/method.md s.20).

    Every model of ``actuators`` is fitted to each joint by maximum likelihood (the noise std
    with an exact chi-square 95 % interval; a lagged model's time constant by its profile
    likelihood, with the likelihood-ratio 95 % interval); the model with the smallest
    -2 log-likelihood + PARAMETER_PENALTY per parameter, summed over the joints, is the one the
    log supports. The chosen model's residuals are tested for
    whiteness (Ljung-Box, 10 lags): a joint left correlated (p < 0.01) is named in ``warnings``.

    Parameters
    ----------
    q_measured : (N, dof) array
        Joint positions read once per control period, rad.
    qd_commanded : (N - 1, dof) or (N, dof) array
        The velocity command held over each period, rad/s (the last row of each motion is not used).
    tau : float
        Control period, s.
    segments : (N,) array, optional
        A label per row: a row whose label differs from the previous row's begins a new motion
        (the arm at rest at its first row). Residuals never span two motions.
    """
    q = _finite_2d(q_measured, "q_measured")
    qd = _finite_2d(qd_commanded, "qd_commanded")
    if q.shape[0] < 2:
        raise ValueError(f"q_measured: expected at least 2 rows (one per control period), got {q.shape[0]}")
    N, dof = q.shape
    if qd.shape[0] == N - 1:
        qd = np.vstack([qd, np.zeros((1, qd.shape[1]))])
    if qd.shape != (N, dof):
        raise ValueError(f"qd_commanded: expected shape ({N - 1}, {dof}) (one command per period between the "
                         f"{N} rows of q_measured), got {qd.shape}")
    if not (np.isfinite(tau) and tau > 0):
        raise ValueError(f"tau: expected a control period > 0 s, got {tau!r}")
    unknown = [a for a in actuators if a not in ACTUATORS]
    if unknown or not actuators:
        raise ValueError(f"actuators: expected some of {', '.join(ACTUATORS)}, got {list(actuators)!r}")
    bounds = _segment_bounds(segments, N)
    fits = [_JointFit(q[:, j], qd[:, j], float(tau), bounds) for j in range(dof)]
    if fits[0].n < 2:
        raise ValueError(f"q_measured: expected at least 2 periods within the motions, got {fits[0].n}")
    # A jump far beyond the noise is a seam between motions fitted as one: refuse it, naming the row.
    for j, fj in enumerate(fits):
        for (a, _), e in zip([b for b in bounds if b[1] - b[0] >= 2], fj.residuals("integrator")):
            mad = float(np.median(np.abs(e - np.median(e)))) * 1.4826
            big = np.flatnonzero(np.abs(e) > _SEAM_SIGMAS * max(mad, 1e-300)) if mad > 0 else np.zeros(0, int)
            if big.size and big.size <= max(1, e.size // 200):
                k = int(big[0])
                raise ValueError(
                    f"q_measured: joint {j + 1} jumps by {math.degrees(e[k]):.4g} deg between rows {a + k} and "
                    f"{a + k + 1}, {abs(e[k]) / mad:.0f} times its usual period-to-period error: a new motion? "
                    "Give each motion its own segment label (a 'segment' column in the log, or a t_s that restarts)")
    for j, fj in enumerate(fits):
        for e in fj.residuals("integrator"):
            if e.size and np.all(e == 0):
                raise ValueError(f"q_measured: joint {j + 1} follows its commands exactly (zero residual); no noise "
                                 "to estimate (are the positions the commanded ones?)")
    per_model = {m: [fj.fit(m) for fj in fits] for m in actuators}
    models = {m: {"std": np.array([f["std"] for f in fs]), "ci": np.array([f["ci"] for f in fs]),
                  "time_constant_s": np.array([f["time_constant_s"] for f in fs]),
                  "time_constant_ci": np.array([f["time_constant_ci"] for f in fs]),
                  "loglik": float(sum(f["loglik"] for f in fs)),
                  "criterion": float(sum(f["criterion"] for f in fs)),
                  "whiteness_p": np.array([f["whiteness_p"] for f in fs])} for m, fs in per_model.items()}
    best = min(models, key=lambda m: models[m]["criterion"])
    b = models[best]
    _check_finite_fit(b["std"], "q_measured")
    warnings = []
    bad = [j + 1 for j, p in enumerate(b["whiteness_p"]) if math.isfinite(p) and p < WHITENESS_LEVEL]
    if bad:
        warnings.append(f"the {best} model leaves the residuals of joint{'s' if len(bad) > 1 else ''} "
                        f"{', '.join(map(str, bad))} correlated (Ljung-Box p < {WHITENESS_LEVEL:g}: "
                        + ", ".join(f"{b['whiteness_p'][j - 1]:.2g}" for j in bad)
                        + "); the arm's dynamics are not all in the model, and the noise std is an approximation")
    return JointCalibration(std=b["std"], ci=b["ci"], periods=fits[0].n, tau=float(tau), actuator=best,
                            time_constant_s=b["time_constant_s"] if best != "integrator" else np.zeros(dof),
                            time_constant_ci=b["time_constant_ci"] if best != "integrator" else np.zeros((dof, 2)),
                            whiteness_p=b["whiteness_p"], models=models, segments=len(fits[0].parts),
                            warnings=warnings)


# --------------------------------------------------------------------------------------
# Camera


def _check_finite_fit(std: np.ndarray, name: str) -> None:
    """A fit whose numbers overflowed (a value too large in magnitude) is refused, not printed as inf."""
    if not np.all(np.isfinite(std)):
        j = int(np.argmax(~np.isfinite(std)))
        raise ValueError(f"{name}: the spread of joint {j + 1} overflows (values too large in magnitude); expected "
                         "positions in rad and speeds in rad/s")


#: Relative spread below which a component counts as not varying at all (floating-point rounding).
_STALE_RELATIVE = 1e-12


def _check_camera_samples(groups: list[np.ndarray], name: str, parameters: int) -> None:
    """Degenerate camera data, refused with what is wrong (issue 26): stale frames (a frame
    repeated instead of a new measurement), a component that does not vary (zero spread: a fit
    would report a perfect camera), too few independent measurements for the parameters fitted."""
    independent = 0
    for k, g in enumerate(groups):
        distinct = np.unique(g, axis=0).shape[0]
        if 2 * (g.shape[0] - distinct) > g.shape[0]:
            raise ValueError(f"{name}[{k}]: {g.shape[0] - distinct} of its {g.shape[0]} measurements repeat an earlier "
                             "one exactly: stale frames (the detector's last result repeated)? expected independent "
                             "measurements")
        spread = g.std(axis=0)
        scale = np.maximum(1.0, np.abs(g).max(axis=0))
        flat = np.flatnonzero(~(spread > _STALE_RELATIVE * scale))
        if flat.size:
            c = POSE_COLUMNS[int(flat[0])]
            raise ValueError(f"{name}[{k}]: {c} does not vary over its {g.shape[0]} measurements (spread "
                             f"{spread[flat[0]]:.3g}): stale frames, or a value written by rounding? a spread "
                             "needs independent measurements")
        independent += distinct - 1
    if independent < parameters + 1:
        raise ValueError(f"{name}: {independent} independent measurements (repeats beyond the first at each "
                         f"configuration, duplicates not counted); expected at least {parameters + 1} to fit "
                         f"{parameters} parameter(s)")


def _group_stats(measurements, name: str = "measurements"):
    if isinstance(measurements, np.ndarray) and measurements.ndim == 2:
        measurements = [measurements]
    try:
        groups = [np.asarray(m, dtype=float) for m in measurements]
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a list of (J_k, 6) arrays of pose6 measurements") from None
    if not groups:
        raise ValueError(f"{name}: expected at least one configuration, got none")
    for k, g in enumerate(groups):
        if g.ndim != 2 or g.shape[1] != 6:
            raise ValueError(f"{name}[{k}]: expected shape (J, 6) (pose6 rows), got {g.shape}")
        if g.shape[0] < 2:
            raise ValueError(f"{name}[{k}]: expected at least 2 repeated measurements at a configuration "
                             f"(a spread needs two), got {g.shape[0]}")
        if not np.all(np.isfinite(g)):
            i, j = np.argwhere(~np.isfinite(g))[0]
            raise ValueError(f"{name}[{k}]: expected finite values, got {g[i, j]} at row {i}, column {j}")
        if not np.all(g[:, 2] > 0):
            raise ValueError(f"{name}[{k}]: expected the target in front of the camera (z > 0)")
    return groups


def _stats(groups):
    mean = np.array([g.mean(0) for g in groups])
    dev = [g - g.mean(0) for g in groups]
    nu = np.array([g.shape[0] - 1 for g in groups], dtype=float)
    ss = np.array([np.sum(d**2, axis=0) for d in dev])
    return groups, mean, dev, nu, ss


def calibrate_camera(measurements: Sequence[np.ndarray], model: str = "paper", camera=None) -> CameraCalibration:
    """Camera noise parameters from repeated measurements at static configurations.

    Parameters
    ----------
    measurements : list of (J_k, 6) arrays
        The pose6 measurements ``[c_t_o (m); theta-u (rad)]`` taken at each of K static
        configurations, J_k >= 2 each.
    model : "paper" or "points"
        "paper": the six CameraNoise coefficients (distance- and angle-dependent diagonal noise;
        needs configurations at several distances and angles). "points": the pixel std of
        ``camera``.
    camera : vsplan.PointCamera
        For model="points": the camera whose intrinsics and target points give N1 = (G'G)^-1.
    """
    groups = _group_stats(measurements)
    if model == "paper" and camera is None:
        _check_camera_samples(groups, "measurements", 6)
    elif model == "points" and camera is not None:
        _check_camera_samples(groups, "measurements", 1)
    groups, mean, dev, nu, ss = _stats(groups)
    distance = np.linalg.norm(mean[:, :3], axis=1)
    angle = np.arctan2(np.hypot(mean[:, 0], mean[:, 1]), mean[:, 2])
    measured_std = np.sqrt(ss / nu[:, None])
    counts = np.array([g.shape[0] for g in groups])
    if model == "points":
        return _calibrate_points(camera, mean, dev, nu, distance, angle, measured_std, counts)
    if model != "paper":
        raise ValueError(f"model: expected 'paper' or 'points', got {model!r}")
    if camera is not None:
        raise ValueError("camera: only used with model='points'")
    return _calibrate_paper(nu, ss, distance, angle, measured_std, counts)


def _calibrate_points(camera, mean, dev, nu, distance, angle, measured_std, counts) -> CameraCalibration:
    from scipy.stats import chi2

    if not isinstance(camera, _core.PointCamera):
        raise ValueError(f"camera: expected the vsplan.PointCamera of the log (model='points'), got "
                         f"{type(camera).__name__}")
    s0 = camera.pixel_std
    S, dof = 0.0, 0.0
    unit = []
    for k, (z, d) in enumerate(zip(mean, dev)):
        try:
            N1 = np.asarray(camera.noise_cov_at(z)) / s0**2
        except ValueError as e:
            raise ValueError(f"measurements[{k}]: {e}") from None
        unit.append(np.sqrt(np.diag(N1)))
        W = np.linalg.inv(N1)
        S += float(np.einsum("ji,ik,jk->", d, W, d))
        dof += 6 * nu[k]
    sigma = math.sqrt(S / dof)
    lo = math.sqrt(S / chi2.ppf(0.5 + _LEVEL / 2, dof))
    hi = math.sqrt(S / chi2.ppf(0.5 - _LEVEL / 2, dof))
    return CameraCalibration(model="points", pixel_std=sigma, ci={"pixel_std": (lo, hi)},
                             estimates={"pixel_std": sigma}, distance=distance, angle=angle,
                             measured_std=measured_std, fitted_std=sigma * np.array(unit), counts=counts)


class _Group:
    """One independent half of the paper model: three coefficients (a, b, floor) with
    std_xy = a * x + floor on two pooled components and std_z = b * x + floor on one, x being
    the distance (translation) or the squared viewing angle (rotation)."""

    def __init__(self, x, ss_ab, nu_ab, ss_c, nu_c, names):
        self.x, self.ss_ab, self.nu_ab, self.ss_c, self.nu_c, self.names = x, ss_ab, nu_ab, ss_c, nu_c, names
        # Scale: a typical std, so that the optimiser works with numbers near 1.
        self.scale = float(np.sqrt(np.sum(ss_ab + ss_c) / np.sum(nu_ab + nu_c)))

    def nll(self, p: np.ndarray) -> float:
        """Negative log-likelihood (constants dropped) at p = (a, b, floor) in units of scale."""
        a, b, f = p
        s1 = (a * self.x + f) * self.scale
        s2 = (b * self.x + f) * self.scale
        if not (np.all(s1 > 0) and np.all(s2 > 0)):
            return 1e300
        v = float(np.sum(self.nu_ab * np.log(s1) + self.ss_ab / (2 * s1**2))
                  + np.sum(self.nu_c * np.log(s2) + self.ss_c / (2 * s2**2)))
        return v if math.isfinite(v) else 1e300

    def fit(self, fixed: dict[int, float] | None = None, start=None, restarts: bool = True):
        from scipy.optimize import minimize

        fixed = fixed or {}
        free = [i for i in range(3) if i not in fixed]
        x0 = np.array(start if start is not None else self._start(), dtype=float)

        def full(v):
            p = np.empty(3)
            for i, val in fixed.items():
                p[i] = val
            p[free] = v
            return p

        best = None
        # Two starts: the given one and one with the floor carrying the noise, so that a
        # boundary optimum (a coefficient at 0) is found as well as an interior one.
        alt = x0.copy()
        alt[:2] *= 0.5
        alt[2] = max(alt[2], 0.5)
        for s in ((x0, alt) if restarts else (x0,)):
            r = minimize(lambda v: self.nll(full(v)), s[free], method="L-BFGS-B",
                         bounds=[(0.0, None)] * len(free), options={"ftol": 1e-13, "gtol": 1e-9, "maxiter": 500})
            if best is None or r.fun < best.fun:
                best = r
        return full(best.x), float(best.fun)

    def _start(self):
        # Least squares of the measured stds on (x, 1), clipped to be positive.
        s1 = np.sqrt(self.ss_ab / self.nu_ab) / self.scale
        s2 = np.sqrt(self.ss_c / self.nu_c) / self.scale
        X = np.column_stack([self.x, np.ones_like(self.x)])
        c1 = np.linalg.lstsq(X, s1, rcond=None)[0]
        c2 = np.linalg.lstsq(X, s2, rcond=None)[0]
        f = max(0.5 * (c1[1] + c2[1]), 0.05)
        return [max(c1[0], 1e-3), max(c2[0], 1e-3), f]

    def intervals(self, p_hat: np.ndarray, nll_hat: float) -> list[tuple[float, float]]:
        """Fisher 95 % interval of each coefficient, in units of scale: p +- 1.96 sqrt(I^-1)_ii
        with the expected information I = sum 2 nu / sigma^2 g g' (g = d sigma / d p), clipped
        at 0 below (the coefficients are >= 0)."""
        a, b, f = p_hat
        s1 = a * self.x + f
        s2 = b * self.x + f
        one = np.ones_like(self.x)
        g1 = np.column_stack([self.x, 0 * one, one])
        g2 = np.column_stack([0 * one, self.x, one])
        info = (np.einsum("k,ki,kj->ij", 2 * self.nu_ab / s1**2, g1, g1)
                + np.einsum("k,ki,kj->ij", 2 * self.nu_c / s2**2, g2, g2))
        se = np.sqrt(np.diag(np.linalg.inv(info)))
        z = 1.959963984540054
        return [(max(c - z * e, 0.0), c + z * e) for c, e in zip(p_hat, se)]


def _calibrate_paper(nu, ss, distance, angle, measured_std, counts) -> CameraCalibration:
    K = len(nu)
    if K < 3 or np.ptp(distance) <= 1e-3 * np.max(distance) or np.ptp(angle**2) <= 1e-6:
        raise ValueError(f"measurements: the paper model needs configurations at several distances and viewing angles "
                         f"(got {K} at distances {np.round(distance, 4).tolist()} m, angles "
                         f"{np.round(angle, 4).tolist()} rad)")
    groups = {
        "t": _Group(distance, ss[:, 0] + ss[:, 1], 2 * nu, ss[:, 2], nu, ("k_xy", "k_z", "floor_t")),
        "r": _Group(angle**2, ss[:, 3] + ss[:, 4], 2 * nu, ss[:, 5], nu, ("k_rxy", "k_rz", "floor_r")),
    }
    est, ci = {}, {}
    for g in groups.values():
        p, f = g.fit()
        for name, v, (lo, hi) in zip(g.names, p, g.intervals(p, f)):
            est[name] = float(v * g.scale)
            ci[name] = (float(lo * g.scale), float(hi * g.scale))
    # A scenario wants positive floors: an estimate on the boundary (0) becomes 1e-12.
    floor_r = max(est["floor_r"], 1e-12)
    floor_t = max(est["floor_t"], 1e-12)
    noise = _core.CameraNoise(k_xy=est["k_xy"], k_z=est["k_z"], k_rxy=est["k_rxy"], k_rz=est["k_rz"],
                              floor_t=floor_t, floor_r=floor_r)
    fitted = np.array([noise.stds(d, a) for d, a in zip(distance, angle)])
    order = {k: ci[k] for k in PAPER_PARAMETERS}
    return CameraCalibration(model="paper", noise=noise, ci=order, estimates={k: est[k] for k in PAPER_PARAMETERS},
                             distance=distance, angle=angle, measured_std=measured_std, fitted_std=fitted, counts=counts)


# --------------------------------------------------------------------------------------
# Logs: CSV in and out


def _finite_2d(a, name: str) -> np.ndarray:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a 2-D array of numbers") from None
    if arr.ndim != 2:
        raise ValueError(f"{name}: expected a 2-D array, got {arr.ndim}-D")
    if not np.all(np.isfinite(arr)):
        i, j = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name}: expected finite values, got {arr[i, j]} at row {i}, column {j}")
    return arr


def _read_csv(path: str | Path) -> tuple[list[str], list[list[str]], Path]:
    """The header and rows of a log: read like every input (vsplan.files.read_text: a regular
    file of at most 256 MiB of UTF-8 text, else a ValueError naming it)."""
    import io

    p = Path(path)
    text = files.read_text(p, "log", files.MAX_LOG_BYTES)
    try:
        rows = [r for r in csv.reader(io.StringIO(text, newline="")) if r and not r[0].lstrip().startswith("#")]
    except csv.Error as e:
        raise ValueError(f"{p}: not a CSV log ({e})") from None
    if not rows:
        raise ValueError(f"{p}: empty log (expected a header line and data rows)")
    return [h.strip() for h in rows[0]], rows[1:], p


_MAX_LOG_VALUE = 1e12   # larger magnitudes are not measurements in SI units (their squares overflow)


def _shown(v: str, limit: int = 40) -> str:
    """A cell for a message: its repr, cut to ``limit`` characters (junk is not echoed back)."""
    r = repr(v)
    return r if len(r) <= limit else r[:limit] + f"... ({len(v)} characters)"


def _numbers(rows: list[list[str]], header: list[str], p: Path, first_line: int = 2) -> np.ndarray:
    out = np.empty((len(rows), len(header)))
    for i, r in enumerate(rows):
        if len(r) != len(header):
            raise ValueError(f"{p}:{first_line + i}: expected {len(header)} columns ({','.join(header)}), got {len(r)}")
        for j, v in enumerate(r):
            try:
                x = float(v)
            except ValueError:
                raise ValueError(f"{p}:{first_line + i}: {header[j]}: expected a number, got {_shown(v)}") from None
            if not math.isfinite(x):
                raise ValueError(f"{p}:{first_line + i}: {header[j]}: expected a finite number, got {_shown(v)}")
            if abs(x) > _MAX_LOG_VALUE:
                raise ValueError(f"{p}:{first_line + i}: {header[j]}: expected a number of magnitude at most "
                                 f"{_MAX_LOG_VALUE:g} (SI units: m, rad, s), got {_shown(v)}")
            out[i, j] = x
    return out


def read_joint_log(path: str | Path, *, with_segments: bool = False):
    """(q_measured (N, dof), qd_commanded (N - 1, dof), tau) from a joint log CSV (see the module
    doc); with ``with_segments`` also the motion label of each row (N,): the log's ``segment``
    column, else a new motion wherever t_s does not step by one control period (a restart)."""
    header, rows, p = _read_csv(path)
    has_segment = bool(header) and header[-1] == "segment"
    cols = header[:-1] if has_segment else header
    n = (len(cols) - 1) // 2
    want = ["t_s"] + [f"q{j}_rad" for j in range(1, n + 1)] + [f"qd{j}_rad_s" for j in range(1, n + 1)]
    if n < 1 or cols != want:
        raise ValueError(f"{p}: expected the columns t_s,q1_rad,...,qn_rad,qd1_rad_s,...,qdn_rad_s[,segment]"
                         + (f" ({','.join(want)})" if n >= 1 else "") + f", got {','.join(header)}")
    data = _numbers(rows, header, p)
    if len(data) < 2:
        raise ValueError(f"{p}: expected at least 2 rows (one per control period), got {len(data)}")
    t = data[:, 0]
    dt = np.diff(t)
    label = data[:, -1] if has_segment else None
    if label is not None and np.any(label != np.round(label)):
        i = int(np.argmax(label != np.round(label)))
        raise ValueError(f"{p}:{i + 2}: segment: expected an integer label, got {label[i]:g}")
    within = np.ones(dt.size, bool) if label is None else label[1:] == label[:-1]
    positive = dt[within & (dt > 0)]
    if positive.size == 0:
        raise ValueError(f"{p}: t_s: expected times one control period apart within a motion, got none")
    tau = float(np.median(positive))
    steps = np.abs(dt - tau) <= 1e-6 * tau + 1e-9
    if label is None:
        # A t_s that does not step by tau begins a new motion (a restart, or a gap).
        label = np.concatenate([[0], np.cumsum(~steps)]).astype(float)
    elif not np.all(steps[within]):
        i = int(np.flatnonzero(within & ~steps)[0])
        raise ValueError(f"{p}:{i + 3}: t_s: expected one control period ({tau:g} s) after the row before within "
                         f"segment {int(label[i + 1])}, got a step of {dt[i]:g} s")
    tau = float(np.mean(dt[steps & within])) if np.any(steps & within) else tau
    q, qd = data[:, 1:1 + n], data[:-1, 1 + n:1 + 2 * n]
    if with_segments:
        return q, qd, tau, label.astype(int)
    if np.any(label[1:] != label[:-1]):
        raise ValueError(f"{p}: the log holds {len(set(label.tolist()))} motions; read it with "
                         "read_joint_log(path, with_segments=True) and give the labels to calibrate_joints(segments=)")
    return q, qd, tau


def read_camera_log(path: str | Path) -> list[np.ndarray]:
    """The pose6 measurements (J_k, 6) of each configuration from a camera log CSV, in the
    order the configurations first appear."""
    header, rows, p = _read_csv(path)
    extra = header[7:]
    if header[:7] != ["config"] + POSE_COLUMNS or extra != [f"q{j}_rad" for j in range(1, len(extra) + 1)]:
        raise ValueError(f"{p}: expected the columns config,{','.join(POSE_COLUMNS)} (optionally followed by "
                         f"q1_rad,...), got {','.join(header)}")
    data = _numbers(rows, header, p)
    if len(data) < 2:
        raise ValueError(f"{p}: expected at least 2 measurements (rows), got {len(data)}")
    cfg = data[:, 0]
    if np.any(cfg != np.round(cfg)):
        i = int(np.argmax(cfg != np.round(cfg)))
        raise ValueError(f"{p}:{i + 2}: config: expected an integer label, got {cfg[i]:g}")
    out = []
    for c in dict.fromkeys(cfg.tolist()):
        g = data[cfg == c, 1:7]
        if len(g) < 2:
            raise ValueError(f"{p}: config {int(c)}: expected at least 2 measurements at a configuration, got 1")
        out.append(g)
    return out


def write_joint_log(path: str | Path, q_measured, qd_commanded, tau: float, *, segments=None) -> Path:
    """Write a joint log CSV: q (N, dof) rad, qd (N - 1 or N, dof) rad/s (the last row's command
    is 0). With ``segments`` (N,) motion labels a ``segment`` column is written and t_s restarts
    at 0 with each motion."""
    q = _finite_2d(q_measured, "q_measured")
    qd = _finite_2d(qd_commanded, "qd_commanded")
    if qd.shape[0] == q.shape[0] - 1:
        qd = np.vstack([qd, np.zeros(q.shape[1])])
    if qd.shape != q.shape:
        raise ValueError(f"qd_commanded: expected shape ({q.shape[0] - 1}, {q.shape[1]}), got {np.shape(qd_commanded)}")
    seg = None if segments is None else np.asarray(segments).reshape(-1)
    if seg is not None and seg.shape[0] != q.shape[0]:
        raise ValueError(f"segments: expected one label per row ({q.shape[0]}), got {seg.shape[0]}")
    n = q.shape[1]
    p = Path(path)
    with files.atomic_open(p, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s"] + [f"q{j}_rad" for j in range(1, n + 1)] + [f"qd{j}_rad_s" for j in range(1, n + 1)]
                   + (["segment"] if seg is not None else []))
        k = 0
        for t in range(q.shape[0]):
            if seg is not None and t > 0 and seg[t] != seg[t - 1]:
                k = 0
            w.writerow([repr(float(k * tau))] + [repr(float(v)) for v in q[t]] + [repr(float(v)) for v in qd[t]]
                       + ([str(int(seg[t]))] if seg is not None else []))
            k += 1
    return p


def write_camera_log(path: str | Path, measurements: Sequence[np.ndarray], *, configurations=None) -> Path:
    """Write a camera log CSV: the measurements (J_k, 6) of each configuration k, with the
    configuration's joint angles (K, dof) rad when given."""
    groups = [np.asarray(m, dtype=float) for m in measurements]
    qs = None if configurations is None else np.asarray(configurations, dtype=float)
    if qs is not None and len(qs) != len(groups):
        raise ValueError(f"configurations: expected {len(groups)} rows (one per configuration), got {len(qs)}")
    n = 0 if qs is None else qs.shape[1]
    p = Path(path)
    with files.atomic_open(p, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["config"] + POSE_COLUMNS + [f"q{j}_rad" for j in range(1, n + 1)])
        for k, g in enumerate(groups):
            for z in g:
                w.writerow([k] + [repr(float(v)) for v in z] + ([] if qs is None else [repr(float(v)) for v in qs[k]]))
    return p


# --------------------------------------------------------------------------------------
# Recording logs with a simulated arm


def calibration_configurations(model, *, count: int = 12, seed: int = 0, distance=(0.6, 2.5), angle_max: float = 0.5):
    """Joint configurations from which the camera sees the target at a spread of distances and
    viewing angles (for a camera log): (count, dof) rad.

    Each is inverse kinematics of a camera pose looking at the target from ``distance`` (a
    multiple of the capture distance |c_t_o| at the target pose, drawn in the given range) with
    the target ``angle`` (drawn in [0, angle_max] rad) off the optical axis; poses the arm cannot
    reach or from which the camera does not see the target are skipped.
    """
    from scipy.spatial.transform import Rotation

    robot, cam, bTo = model.robot, model.camera, np.asarray(model.target)
    eTc = np.asarray(cam.hand_eye)
    d0 = float(np.linalg.norm(np.linalg.inv(eTc)[:3, 3]))
    cRo0 = np.linalg.inv(eTc)[:3, :3]
    rng = np.random.default_rng(seed)
    seed_q = None
    out = []
    for trial in range(50 * count):
        if len(out) == count:
            break
        d = d0 * rng.uniform(*distance)
        phi = angle_max * (trial % count) / max(count - 1, 1) if trial < count else rng.uniform(0, angle_max)
        psi = rng.uniform(0, 2 * np.pi)
        # Line of sight at angle phi off the optical axis; the target's orientation in the camera
        # as at capture, turned a little.
        los = np.array([np.sin(phi) * np.cos(psi), np.sin(phi) * np.sin(psi), np.cos(phi)])
        cRo = Rotation.from_rotvec(rng.normal(0, 0.1, 3)).as_matrix() @ cRo0
        cTo = np.eye(4)
        cTo[:3, :3] = cRo
        cTo[:3, 3] = d * los
        bTe = bTo @ np.linalg.inv(cTo) @ np.linalg.inv(eTc)
        q_seed = seed_q if seed_q is not None else (np.zeros(robot.dof) if model.dof else None)
        ik = robot.ik(bTe, q_seed if q_seed is not None else np.zeros(robot.dof), seed=int(trial))
        if not ik.success:
            continue
        q = np.asarray(ik.q)
        lim = np.asarray(robot.joint_limits)
        if np.any(q < lim[:, 0]) or np.any(q > lim[:, 1]) or not cam.visible(robot, q, bTo):
            continue
        out.append(q)
        seed_q = q
    if len(out) < count:
        raise RuntimeError(f"calibration_configurations: found {len(out)} of {count} configurations that see the target")
    return np.array(out)


def record_camera_log(model, configurations, *, repeats: int = 20, seed: int = 0, path: str | Path | None = None):
    """Hold a :class:`vsplan.arm.SimulatedArm` still at each configuration and take ``repeats``
    measurements there: the list of (repeats, 6) arrays (and the CSV at ``path`` when given)."""
    qs = np.asarray(configurations, dtype=float)
    if qs.ndim != 2 or qs.shape[1] != model.dof:
        raise ValueError(f"configurations: expected shape (K, {model.dof}), got {qs.shape}")
    if int(repeats) < 2:
        raise ValueError(f"repeats: expected at least 2 measurements per configuration, got {repeats}")
    groups = []
    for k, q in enumerate(qs):
        arm = SimulatedArm(model, seed=int(seed) * 100003 + k, q0=q)
        zs = [arm.target_measurement() for _ in range(int(repeats))]
        zs = [z for z in zs if z is not None]
        if len(zs) < 2:
            raise ValueError(f"configurations[{k}]: the camera does not see the target there")
        groups.append(np.array(zs))
    if path is not None:
        write_camera_log(path, groups, configurations=qs)
    return groups


def record_joint_log(model, q_start, *, periods: int = 200, seed: int = 0, speed: float = 0.05,
                     path: str | Path | None = None, motions: int = 1):
    """Drive a :class:`vsplan.arm.SimulatedArm` (the model's actuator and noise) with random
    smooth joint velocity commands (about ``speed`` rad/s) for ``periods`` periods and read its
    joints each period: (q_measured (N, dof), qd_commanded (N - 1, dof)). With ``motions`` > 1,
    that many motions, each from rest at q_start with its own noise (run k of ``seed``), one after
    the other: (q_measured, qd_commanded (N, dof; each motion's last command 0), segments (N,)),
    and the CSV at ``path`` has a segment column."""
    if int(periods) < 1:
        raise ValueError(f"periods: expected at least 1, got {periods}")
    if int(motions) < 1:
        raise ValueError(f"motions: expected at least 1, got {motions}")
    rng = np.random.default_rng(int(seed) + 7)
    all_q, all_qd, labels = [], [], []
    for k in range(int(motions)):
        arm = SimulatedArm(model, seed=int(seed), run=k, q0=np.asarray(q_start, dtype=float))
        qs, qds = [arm.joint_positions()], []
        u = np.zeros(model.dof)
        for _ in range(int(periods)):
            u = 0.9 * u + 0.1 * speed * rng.standard_normal(model.dof) * 3
            arm.command_joint_velocities(u)
            qds.append(u.copy())
            qs.append(arm.joint_positions())
        all_q.append(np.array(qs))
        all_qd.append(np.vstack([np.array(qds), np.zeros((1, model.dof))]))
        labels.append(np.full(len(qs), k))
    if int(motions) == 1:
        q, qd = all_q[0], all_qd[0][:-1]
        if path is not None:
            write_joint_log(path, q, qd, model.tau)
        return q, qd
    q, qd, seg = np.vstack(all_q), np.vstack(all_qd), np.concatenate(labels)
    if path is not None:
        write_joint_log(path, q, qd, model.tau, segments=seg)
    return q, qd, seg


# --------------------------------------------------------------------------------------
# Scenario fragments and updates


def _fragment(values: dict[str, dict[str, Any]]) -> str:
    out = []
    for sec, kv in values.items():
        out.append(f"[{sec}]")
        out.extend(f"{k} = {toml_value(v)}" for k, v in kv.items())
    return "\n".join(out) + "\n"


def update_scenario_text(text: str, values: dict[str, dict[str, Any]], *, force: bool = False,
                         source: str = "<scenario>") -> tuple[str, list[str]]:
    """The scenario TOML ``text`` with the keys of ``values`` ({section: {key: value}}, file
    units) set, everything else (other keys, comments, line endings, order) kept; returns (text,
    changed keys). The TOML document is edited, not its lines (vsplan.toml_edit.set_keys): a key
    that is there with another value is replaced only with ``force``, and what cannot be edited
    faithfully is refused; ValueError naming the file, the key and the line."""
    flat = {(sec, key): v for sec, kv in values.items() for key, v in kv.items()}
    return toml_edit.set_keys(text, flat, force=force, source=source)


# --------------------------------------------------------------------------------------
# Figure


def figure(path: str | Path, cal: CameraCalibration, *, bins: int = 5) -> Path:
    """The fitted noise against the measured spread, binned by distance (left: position
    components) and by viewing angle (right: rotation components): per bin the mean of the
    configurations' measured stds (points, with the bin's spread as bars) and of the fitted
    model's (lines)."""
    from vsplan import figures   # matplotlib is loaded by the figures only

    fig, axes = figures.subplots(1, 2, figsize=(11, 4.2))
    panels = [(axes[0], cal.distance, "viewing distance |c_t_o| (m)", (0, 1, 2), 1e3, "position noise std (mm)",
               ("x", "y", "z")),
              (axes[1], np.degrees(cal.angle), "viewing angle (deg)", (3, 4, 5), np.degrees(1.0),
               "rotation noise std (deg)", ("rx", "ry", "rz"))]
    colors = ("#1f77b4", "#ff7f0e", "#2ca02c")
    for ax, x, xlabel, comps, scale, ylabel, names in panels:
        edges = np.unique(np.quantile(x, np.linspace(0, 1, min(bins, len(x)) + 1)))
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
        for c, name, col in zip(comps, names, colors):
            xm, meas, err, fit = [], [], [], []
            for b in range(len(edges) - 1):
                sel = idx == b
                if not np.any(sel):
                    continue
                xm.append(x[sel].mean())
                meas.append(cal.measured_std[sel, c].mean() * scale)
                err.append(cal.measured_std[sel, c].std() * scale if sel.sum() > 1 else 0.0)
                fit.append(cal.fitted_std[sel, c].mean() * scale)
            ax.errorbar(xm, meas, yerr=err, fmt="o", color=col, capsize=3, label=f"{name} measured")
            ax.plot(xm, fit, "-", color=col, label=f"{name} fitted")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
    what = (f"pixel std {cal.pixel_std:.3g} px" if cal.model == "points"
            else ", ".join(f"{k} {v:.3g}" for k, v in cal.estimates.items()))
    fig.suptitle(f"camera noise ({cal.model} model, {cal.configurations} configurations): {what}", fontsize=10)
    fig.tight_layout()
    p = Path(path)
    files.save_figure(fig, p, dpi=110, bbox_inches="tight")
    return p
