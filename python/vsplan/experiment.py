"""The paper's experiment (section 4) on a physics arm: calibrate, plan, predict, execute, compare.

:func:`run_experiment` does on a :class:`vsplan.arm.MujocoArm` what the paper did on its arm:

1. **Calibrate** both noise models from logs taken on the arm: repeated camera measurements at
   static poses between the start and the capture pose (the camera model), and the encoder
   readings of a few commanded motions (the per-period joint noise) (docs/method.md s.1).
2. **Plan and predict** with the calibrated model: candidates, ranked by the exact success
   probability; the best one's prediction (docs/method.md s.3-6).
3. **Execute** the chosen trajectory ``runs`` times through :func:`vsplan.execute` and the
   shipped :class:`vsplan.CaptureController`, and plain PBVS (:class:`PbvsController`, the law
   of :func:`vsplan.predict_pbvs`) as many times, scoring each run by the true tool position
   from the physics state against the tolerance box.
4. **Report** predicted against measured success with 95 % (Wilson) intervals for both, the
   Fig. 10 / 11 analogs drawn from the executed traces, the calibration, camera frames with the
   detected tag, and a GIF of one capture seen from outside.

Seeds: calibration ``s + 10``; run ``k`` of the planned trajectory ``(s, 1, k)``, of PBVS
``(s, 2, k)`` (NumPy SeedSequence entropy), so a run's numbers do not depend on the number of
worker processes.
"""

from __future__ import annotations

import contextlib
import html
import math
import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vsplan import _core, files, report
from vsplan.calibrate import CAMERA_NAMES, PAPER_PARAMETERS, calibrate_camera, calibrate_joints
from vsplan.control import PbvsController
from vsplan.execution import execute
from vsplan.mujoco_arm import MujocoArm, MujocoSettings, tag_in_view
from vsplan.pipeline import SILENT, plan_candidates, predict, resolve_scenario
from vsplan.scenario import Scenario, loads
from vsplan.stats import captured, wilson_interval

__all__ = ["PbvsController", "run_experiment", "wilson_interval", "EXPERIMENT_FILES"]   # PbvsController: vsplan.control; wilson_interval: vsplan.stats

EXPERIMENT_FILES = ["experiment.json", "report.html", "trajectory.csv", "scenario.toml", "tube.png",
                    "pbvs_tube.png", "final_spread.png", "comparison.png", "calibration_camera.png",
                    "calibration_joints.png", "camera_frames.png", "capture.gif"]


# --------------------------------------------------------------------------------------
# Calibration on the arm


def _calibration_centres(sc: Scenario, arm: Any, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Static poses for the camera: along the straight joint path from the start to the capture
    pose, each moved a little at random, kept where the tag is detected."""
    q0 = np.asarray(sc.q_start, dtype=float)
    q1 = np.asarray(sc.q_goal if sc.q_goal is not None else q0, dtype=float)
    lim = np.asarray(arm.robot.joint_limits, dtype=float)
    out: list[np.ndarray] = []
    for tries in range(20 * count):
        if len(out) >= count:
            break
        a = (len(out) + 0.5) / count if tries < 3 * count else rng.random()
        q = np.clip(q0 + a * (q1 - q0) + rng.normal(0.0, math.radians(1.0), q0.size), lim[:, 0], lim[:, 1])
        arm.place(q)
        if arm.target_measurement() is not None:
            out.append(q)
    return out


def _joint_log(q_logs: list[np.ndarray], u_logs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Several motion logs (q (P+1, dof), u (P, dof) each) as one log with a motion label per
    row, for calibrate_joints(segments=): no residual spans two motions (docs/method.md s.20)."""
    Q = np.vstack(q_logs)
    U = np.vstack([np.vstack([u, np.zeros((1, u.shape[1]))]) for u in u_logs])
    seg = np.concatenate([np.full(len(q), k) for k, q in enumerate(q_logs)])
    return Q, U, seg


def calibrate_on_arm(sc: Scenario, arm: Any, *, poses: int = 10, frames: int = 16, motions: int = 3,
                     motion_periods: int = 40, jitter_deg: float = 0.3, seed: int = 0, progress: Any = None) -> dict:
    """Logs taken on the arm and both noise models fitted to them (docs/method.md s.1).

    Camera: at each of ``poses`` static poses, ``frames`` measurements, each at the pose moved by
    a small random joint offset (std ``jitter_deg``) and referred back to the pose with the
    kinematics, ``z - h(q_k) + h(q)`` (encoder q_k): the spread then holds the detector's errors
    that change with the view as well as the pixel noise. Joints: the encoder readings of
    ``motions`` smooth commanded motions of ``motion_periods`` periods from the start.

    Returns {"camera", "joints", "logs", ...}: the fits as vsplan calibrate reports them (camera
    k_xy, ..., floor_t_m, floor_r_rad; joints joint_noise_std_rad, servo_time_constant_s; each
    with its 95 % interval <name>_ci[_<unit>]), and the logs themselves."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 10]))
    arm.reset(int(rng.integers(2**31)))
    robot, target = arm.robot, arm.target
    ref_cam = _core.EyeInHandCamera(arm.hand_eye, _core.CameraNoise())
    centres = _calibration_centres(sc, arm, poses, rng)
    if len(centres) < 3:
        raise ValueError("camera calibration: the tag was detected at fewer than 3 static poses between the start "
                         "and the capture pose; check the [mujoco] image and tag settings")
    measurements, errors = [], []
    it = progress.each("calibration: camera at static poses", centres) if progress is not None else centres
    lim = np.asarray(robot.joint_limits, dtype=float)
    for qc in it:
        hc = np.asarray(ref_cam.measure(robot, qc, target))
        zs, es = [], []
        for _ in range(frames):
            q = np.clip(qc + rng.normal(0.0, math.radians(jitter_deg), qc.size), lim[:, 0], lim[:, 1])
            arm.place(q)
            z = arm.target_measurement()
            if z is None:
                continue
            qe = arm.joint_positions()
            zs.append(z - np.asarray(ref_cam.measure(robot, qe, target)) + hc)
            es.append(z - arm.true_measurement())
        if len(zs) >= 4:
            measurements.append(np.asarray(zs))
            errors.append(np.asarray(es))
    cam = _fit_camera(measurements)
    q_logs, u_logs = [], []
    speed = sc.max_joint_speed if sc.max_joint_speed is not None else np.full(sc.dof, math.radians(20))
    it = progress.each("calibration: joint motions", range(motions)) if progress is not None else range(motions)
    for _ in it:
        arm.place(np.asarray(sc.q_start, dtype=float))
        amp = 0.5 * speed * rng.uniform(0.3, 1.0, sc.dof)
        freq = rng.uniform(0.3, 1.0, sc.dof)
        phase = rng.uniform(0, 2 * math.pi, sc.dof)
        t = np.arange(motion_periods) * sc.tau
        env = np.sin(np.pi * t / (motion_periods * sc.tau)) ** 2      # start and end at rest
        U = env[:, None] * amp[None, :] * np.sin(2 * np.pi * freq[None, :] * t[:, None] + phase[None, :])
        Q = [arm.joint_positions()]
        for u in U:
            arm.command_joint_velocities(u)
            Q.append(arm.joint_positions())
        q_logs.append(np.asarray(Q))
        u_logs.append(U)
    arm.stop()
    Q, U, seg = _joint_log(q_logs, u_logs)
    joints = _fit_joints(Q, U, sc.tau, seg)
    return {"camera": cam, "joints": joints,
            "logs": {"camera_poses": len(measurements), "frames_per_pose": frames, "jitter_deg": jitter_deg,
                     "motions": motions, "motion_periods": motion_periods},
            "camera_measurements": measurements, "camera_errors": errors, "joint_log": (Q, U, seg)}


def _fit_joints(Q: np.ndarray, U: np.ndarray, tau: float, segments: np.ndarray) -> dict:
    """The arm's actuator and per-joint motion noise, by vsplan.calibrate_joints (docs/method.md
    s.20: every actuator model fitted, the one the log supports chosen)."""
    cal = calibrate_joints(Q, U, tau, segments=segments)
    return cal.to_dict() | {"method": "vsplan.calibrate_joints"}   # the names of `vsplan calibrate joints`


def _actuator(joints: dict) -> Any:
    """The calibrated actuator (_core.Actuator) of a _fit_joints result."""
    if joints.get("actuator", "integrator") == "integrator":
        return _core.Actuator("integrator")
    return _core.Actuator(joints["actuator"], [float(v) for v in joints["servo_time_constant_s"]])





def camera_noise(camera: dict) -> dict[str, float]:
    """The CameraNoise keyword arguments of a camera fit (calibrate_on_arm's ``"camera"``, named
    as in JSON: k_xy, ..., floor_t_m, floor_r_rad)."""
    return {k: float(camera[CAMERA_NAMES[k]]) for k in PAPER_PARAMETERS}


def _fit_camera(measurements: list[np.ndarray]) -> dict:
    """The paper model's coefficients fitted by vsplan.calibrate_camera (docs/method.md s.1: stds
    k_xy d + floor_t, k_z d + floor_t, k_rxy phi^2 + floor_r, ...), named as `vsplan calibrate camera`."""
    cal = calibrate_camera(measurements, model="paper")
    return cal.to_dict() | {"method": "vsplan.calibrate_camera"}


#: The least per-period joint noise std (rad) a calibrated model gets: a fit of zero (an encoder
#: that adds no noise) would make the model's motion noise and P0 = diag(std^2) singular.
JOINT_STD_FLOOR = 1e-7


def calibrated_joint_std(calibration: dict) -> np.ndarray:
    """The calibrated per-period joint noise std (dof,) rad, floored at JOINT_STD_FLOOR: the
    model's joint_noise_std and, squared, its P0 (docs/method.md s.1)."""
    return np.maximum(np.asarray(calibration["joints"]["joint_noise_std_rad"], dtype=float), JOINT_STD_FLOOR)


def calibrated_model(sc: Scenario, robot: Any, calibration: dict) -> Any:
    """The scenario's model with the calibrated camera noise and joint noise."""
    cam = _core.EyeInHandCamera(sc.hand_eye, _core.CameraNoise(**camera_noise(calibration["camera"])))
    std = calibrated_joint_std(calibration)
    return _core.Model(robot, cam, sc.target, std, sc.tau, actuator=_actuator(calibration["joints"]))


# --------------------------------------------------------------------------------------
# The runs, in worker processes (each with its own arm and renderer)

_WORKER: dict[str, Any] = {}


@dataclass
class _Job:
    scenario_toml: str          # the scenario as TOML (a Scenario holds engine objects that do not pickle)
    source: str
    settings: Any
    noise: dict
    joint_std: np.ndarray      # the calibrated std, floored (calibrated_joint_std)
    actuator: tuple            # (kind, time constants): the calibrated actuator (docs/method.md s.20)
    q_traj: np.ndarray
    seed: int
    max_stale: int
    traces: int


def _tracker_text(t: dict | None) -> str:
    """The executed tracker's limits, gate and abort in words (from the execution log)."""
    if not t:
        return "settings not recorded"
    deg = lambda v: "none" if v is None else ", ".join(f"{math.degrees(x):.3g}" for x in v)  # noqa: E731
    return (f"speed limits {deg(t['max_joint_speed_rad_s'])} deg/s, acceleration limits "
            f"{deg(t['max_joint_accel_rad_s2'])} deg/s^2, gate at {t['gate_threshold']:.4g}, abort at "
            f"{math.degrees(t['abort_deviation_rad']):.3g} deg")


def _job_scenario(job: _Job) -> Scenario:
    return loads(job.scenario_toml, source=job.source)


def _job_model(job: _Job, robot: Any, sc: Scenario) -> Any:
    """The calibrated model a job's runs are predicted with: its camera noise, joint noise and actuator."""
    cam = _core.EyeInHandCamera(sc.hand_eye, _core.CameraNoise(**job.noise))
    kind, tc = job.actuator
    return _core.Model(robot, cam, sc.target, job.joint_std, sc.tau,
                        actuator=_actuator({"actuator": kind, "servo_time_constant_s": tc}))


def _worker_init(job: _Job) -> None:
    sc = _job_scenario(job)
    arm = MujocoArm(sc, seed=0, settings=job.settings)
    model = _job_model(job, arm.robot, sc)
    _WORKER.update(arm=arm, model=model, job=job, box=sc.box(), scenario=sc)


def _pool_worker_init(job: _Job) -> None:
    """A worker process's start: Ctrl-C in a terminal reaches every process of the foreground
    group; the workers ignore it and the parent stops them (each would else print a
    KeyboardInterrupt traceback and the pool would wait for the runs in flight). They are
    started with SIGINT ignored already (_sigint_ignored_by_children), so that a ^C typed while
    they import is not theirs either; this keeps it so whatever started them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _worker_init(job)


@contextlib.contextmanager
def _sigint_ignored_by_children():
    """Processes started inside this block begin with SIGINT ignored: an ignored signal stays
    ignored across exec, and a Python interpreter started so installs no KeyboardInterrupt
    handler. The parent ignores it for the few milliseconds the block lasts."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _one_run(kind: str, k: int) -> dict:
    arm, model, job, box, sc = (_WORKER[k] for k in ("arm", "model", "job", "box", "scenario"))
    entropy = [job.seed, 1 if kind == "planned" else 2, k]
    arm.reset(int(np.random.SeedSequence(entropy).generate_state(1)[0]))
    P0 = np.diag(job.joint_std ** 2)
    if kind == "planned":
        # The tracker that was predicted: the scenario's limits, gate and abort with the calibrated P0.
        controller = _core.CaptureController(model, job.q_traj, settings=sc.tracker_settings().replace(P0=P0))
    else:
        controller = PbvsController(model, arm, sc.q_start, gain=sc.pbvs_gain, steps=sc.pbvs_steps,
                                    max_joint_speed=sc.motion_limits()[0])
    t0 = time.perf_counter()
    log = execute(arm, controller, max_stale=job.max_stale)
    elapsed = time.perf_counter() - t0
    pose = arm.true_tool_pose()
    lost = log.stop_reason.startswith("watchdog")
    # The success test of the box that was predicted (the pose, 6-D, where the box limits angles),
    # as the engine's Monte Carlo scores a run: a run the tracker aborted, or that the watchdog
    # stopped (the target lost: the engine's PBVS Monte Carlo ends such a run as diverged), fails.
    success = captured(box, pose, aborted=bool(log.aborted) or lost)
    out = {"kind": kind, "run": k, "final_position": pose[:3, 3].copy(), "success": success,
           "tracker": log.tracker,
           "stop_reason": log.stop_reason, "periods": log.periods, "frames": arm.frames,
           "detections": arm.detections, "rejected": int(log.rejected), "time_s": elapsed,
           "lost": lost}
    if k < job.traces:
        robot = arm.robot
        out["trace"] = np.array([np.asarray(robot.fk(q))[:3, 3] for q in log.states if np.all(np.isfinite(q))])
    return out


def _run_many(job: _Job, kind: str, runs: int, workers: int, progress: Any) -> list[dict]:
    label = f"{'planned trajectory' if kind == 'planned' else 'plain PBVS'} on the arm ({runs} runs)"
    results: list[dict] = []
    if workers <= 1:
        _worker_init(job)
        try:
            it = progress.each(label, range(runs)) if progress is not None else range(runs)
            for k in it:
                results.append(_one_run(kind, k))
        finally:
            _WORKER["arm"].close()
            _WORKER.clear()
        return results
    ctx = multiprocessing.get_context("spawn")
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_pool_worker_init, initargs=(job,))
    try:
        with _sigint_ignored_by_children():   # the pool starts its workers at the first submits
            futures = [ex.submit(_one_run, kind, k) for k in range(runs)]
        it = progress.each(label, futures) if progress is not None else futures
        for f in it:
            results.append(f.result())
    except BaseException:
        # Ctrl-C, or a run that failed: no queued run starts, and the runs in flight (a simulated
        # arm; nothing of theirs is written) are ended now rather than waited for.
        processes = list(getattr(ex, "_processes", {}).values())
        ex.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            if p.is_alive():
                p.terminate()
        for p in processes:
            p.join(timeout=5)
        raise
    ex.shutdown(wait=True)
    return results


def _measured(results: list[dict]) -> dict:
    n = len(results)
    s = sum(r["success"] for r in results)
    P = np.array([r["final_position"] for r in results]) if results else np.zeros((0, 3))
    return {"successes": int(s), "runs": n, "success_rate": s / n if n else float("nan"),
            "confidence_interval": list(wilson_interval(s, n)),
            "lost": int(sum(r["lost"] for r in results)),
            "stop_reasons": sorted({r["stop_reason"] for r in results}),
            "final_mean_m": P.mean(axis=0) if n else None,
            "final_cov_m2": np.cov(P.T) if n > 1 else None,
            "final_std_mm": P.std(axis=0, ddof=1) * 1e3 if n > 1 else None,
            "periods_mean": float(np.mean([r["periods"] for r in results])) if n else None,
            "detection_rate": float(sum(r["detections"] for r in results) / max(1, sum(r["frames"] for r in results))),
            "rejected": int(sum(r["rejected"] for r in results))}


# --------------------------------------------------------------------------------------
# The experiment


def _default_workers(runs: int) -> int:
    env = os.environ.get("VSPLAN_WORKERS")
    if env:
        return max(1, int(env))
    return max(1, min(os.cpu_count() or 1, runs, 2))


def run_experiment(scenario: Scenario | str | Path | None = None, runs: int = 100, arm: str = "mujoco",
                   seed: int | None = None, output: str | Path | None = None, *, workers: int | None = None,
                   force: bool = False, progress: Any = None, figures: bool = True) -> dict:
    """The paper's experiment (section 4) on a physics arm; see the module docstring.

    Parameters
    ----------
    scenario : Scenario, path or None
        None: the shipped paper scenario. Its ``[mujoco]`` section sets the arm.
    runs : int
        Executions of the planned trajectory, and of plain PBVS (each), >= 1.
    arm : str
        ``"mujoco"`` (the only physics arm).
    seed : int, optional
        Replaces the scenario's seed.
    output : path, optional
        Folder for experiment.json, report.html, the figures and the GIF (default: the
        scenario's output folder + ``-experiment``).
    workers : int, optional
        Processes running the executions (default: up to 2, or VSPLAN_WORKERS); the numbers do
        not depend on it.

    Returns the report (the JSON document): ``report["planned"]["predicted"]`` (the exact
    probability of the calibrated model), ``report["planned"]["measured"]`` ({successes,
    runs, success_rate, confidence_interval}), the same under ``report["pbvs"]``, and
    ``report["calibration"]``.
    """
    if arm != "mujoco":
        raise ValueError(f"arm: expected 'mujoco' (the physics arm), got {arm!r}")
    if not isinstance(runs, (int, np.integer)) or isinstance(runs, bool) or runs < 1:
        raise ValueError(f"runs: expected an integer >= 1, got {runs!r}")
    progress = progress or SILENT
    sc = resolve_scenario(scenario, seed=seed)
    workers = _default_workers(runs) if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers: expected an integer >= 1, got {workers}")
    settings = MujocoSettings.from_scenario(sc)
    max_stale = settings.max_stale
    folder = report.output_folder(output, sc.output.with_name(sc.output.name + "-experiment"), EXPERIMENT_FILES,
                                  force)
    timing: dict[str, float] = {}
    t_all = time.perf_counter()

    # 1. The arm, and the tag in view at the start.
    t0 = time.perf_counter()
    the_arm = MujocoArm(sc, seed=sc.seed, settings=settings)
    try:
        the_arm.place(sc.q_start)
        if the_arm.target_measurement() is None:
            raise ValueError(f"{sc.source}: start.q_deg: the tag is not detected at the start configuration "
                             "(outside the image, too small or too oblique); move the start or change "
                             "mujoco.focal_px / tag_size_m / image size")
        start_frame = (the_arm.camera_image(noise=True, full=True), the_arm.last_detection)
        timing["arm"] = time.perf_counter() - t0

        # 2. Calibration on the arm.
        t0 = time.perf_counter()
        cal = calibrate_on_arm(sc, the_arm, seed=sc.seed, progress=progress)
        timing["calibration"] = time.perf_counter() - t0

        # 3. Plan and predict with the calibrated model.
        t0 = time.perf_counter()
        robot = the_arm.robot
        model = calibrated_model(sc, robot, cal)
        box = sc.box()
        joint_std = calibrated_joint_std(cal)
        noise = camera_noise(cal["camera"])
        P0 = np.diag(joint_std ** 2)
        sc_cal = sc.replace(motion__joint_noise_std_deg=np.degrees(joint_std).tolist(),
                            camera__k_xy=noise["k_xy"], camera__k_z=noise["k_z"],
                            camera__k_rxy=noise["k_rxy"], camera__k_rz=noise["k_rz"],
                            camera__floor_t_m=noise["floor_t"],
                            camera__floor_r_rad=noise["floor_r"], lqg__p0_std_deg=None,
                            motion__actuator=cal["joints"]["actuator"],
                            motion__servo_time_constant_s=(None if cal["joints"]["actuator"] == "integrator" else
                                                           [float(v) for v in cal["joints"]["servo_time_constant_s"]]))
        plan, info, cands, beliefs = plan_candidates(sc_cal, model, box, progress)
        # The camera model of the plan has no field of view: keep the candidates that hold the
        # tag in the image all the way, and take the most likely of those.
        in_view = [all(tag_in_view(robot, sc.hand_eye, sc.target, settings, q) for q in c) for c in cands]
        ranked = [i for i in info["ranking"] if in_view[i]]
        if not ranked:
            raise ValueError(f"{sc.source}: none of the {len(cands)} planned candidates keeps the tag inside the "
                             "image all the way; widen the view (mujoco.focal_px, image size) or move the start")
        info["best_unconstrained"] = info["best"]
        info["best"] = ranked[0]
        info["tag_in_view"] = in_view
        q_traj = cands[info["best"]]
        belief, pred, steps = predict(sc_cal, model, box, q_traj)
        del steps
        kw: dict[str, Any] = {}
        if sc.max_joint_speed is not None:
            kw["max_joint_speed"] = sc.max_joint_speed
        pb_pred = _core.predict_pbvs(model, sc.q_start, gain=sc.pbvs_gain, steps=sc.pbvs_steps, P0=P0, **kw)
        pb_exact = float(pb_pred.probability(box, method="exact", seed=sc.seed))
        timing["plan_and_predict"] = time.perf_counter() - t0

        # Frames for the report: the camera at the start, half way and at the capture pose.
        frames_shown = [start_frame]
        for q in (q_traj[len(q_traj) // 2], q_traj[-1]):
            the_arm.place(q)
            img = the_arm.camera_image(noise=True, full=True)
            det = the_arm.detect(img)
            frames_shown.append((img, det[0] if det else None))
    finally:
        the_arm.close()

    # 4. The executions.
    job = _Job(scenario_toml=sc.to_toml(), source=str(sc.source), settings=settings, noise=camera_noise(cal["camera"]),
               joint_std=calibrated_joint_std(cal),
               actuator=(cal["joints"]["actuator"], [float(v) for v in cal["joints"]["servo_time_constant_s"]]),
               q_traj=q_traj, seed=sc.seed,
               max_stale=max_stale, traces=max(sc.traces, 1))
    t0 = time.perf_counter()
    planned = _run_many(job, "planned", runs, workers, progress)
    timing["planned_runs"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    pbvs = _run_many(job, "pbvs", runs, workers, progress)
    timing["pbvs_runs"] = time.perf_counter() - t0

    m_planned, m_pbvs = _measured(planned), _measured(pbvs)
    doc: dict[str, Any] = {
        "command": "experiment", "arm": arm, "seed": sc.seed, "runs": runs, "workers": workers,
        "versions": report.versions(), "output": str(folder),
        "scenario": sc.summary() | {"description": sc.description},
        "mujoco": settings.to_dict(),
        "calibration": {"camera": _public(cal["camera"]), "joints": _public(cal["joints"]), "logs": cal["logs"],
                        "camera_error_std": np.concatenate(cal["camera_errors"]).std(axis=0),
                        "camera_error_mean": np.concatenate(cal["camera_errors"]).mean(axis=0)},
        "plan": info,
        "planned": {"predicted": pred["exact"], "predicted_truncation": pred["truncation"], "prediction": pred,
                    # what the arm ran (read back from the execution log) and how a run was scored
                    "tracker": planned[0]["tracker"] if planned else None,
                    "success_test": "pose (position and rotation error, 6-D)" if box.has_angles else "position (3-D)",
                    "measured": m_planned,
                    "gap_points": 100 * (m_planned["success_rate"] - pred["exact"]),
                    "predicted_inside_interval": bool(m_planned["confidence_interval"][0] <= pred["exact"]
                                                      <= m_planned["confidence_interval"][1])},
        "pbvs": {"predicted": pb_exact,
                 "predicted_truncation": float(pb_pred.probability(box, method="truncation")),
                 "prediction": {"final_std_mm": np.sqrt(np.clip(np.diag(np.asarray(pb_pred.ee_cov[-1])), 0, None)) * 1e3,
                                "steps": int(pb_pred.steps)},
                 "measured": m_pbvs, "gap_points": 100 * (m_pbvs["success_rate"] - pb_exact)},
    }
    folder.mkdir(parents=True, exist_ok=True)
    figs: dict[str, str] = {}
    if figures:
        t0 = time.perf_counter()
        figs = _figures(folder, sc, belief, pb_pred, planned, pbvs, pred, pb_exact, cal, frames_shown, settings)
        figs |= _gif(folder, sc, settings, job)
        timing["figures"] = time.perf_counter() - t0
    report.write_trajectory(folder / "trajectory.csv", q_traj, sc.tau)
    sc_cal.save(folder / "scenario.toml")
    timing["total"] = time.perf_counter() - t_all
    doc["timing_s"] = timing
    doc["files"] = ["experiment.json", "report.html", "trajectory.csv", "scenario.toml", *figs.values()]
    doc = report.jsonable(doc)
    report.write_json(folder / "experiment.json", doc)
    _write_html(folder / "report.html", doc, figs)
    return doc


def _public(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in ("measured_std",)}


def _figures(folder: Path, sc: Scenario, belief: Any, pb_pred: Any, planned: list, pbvs: list, pred: dict,
             pb_exact: float, cal: dict, frames_shown: list, settings: Any) -> dict[str, str]:
    from vsplan import figures as F

    out: dict[str, str] = {}
    tr_p = [r["trace"] for r in planned if "trace" in r]
    tr_b = [r["trace"] for r in pbvs if "trace" in r]
    mean = np.asarray(belief.ee_mean)
    t = np.arange(mean.shape[0]) * sc.tau

    def stack(traces: list, n: int) -> np.ndarray | None:
        if not traces:
            return None
        A = np.full((len(traces), n, 3), np.nan)
        for i, tr in enumerate(traces):
            m = min(n, tr.shape[0])
            A[i, :m] = tr[:m]
            if m < n:
                A[i, m:] = tr[m - 1]
        return A

    ylim = None
    F.tube(folder / "tube.png", t, mean, np.asarray(belief.ee_cov), stack(tr_p, mean.shape[0]),
           box_half_width=sc.box_half_width, title="Planned trajectory on the MuJoCo arm: executed traces vs predicted "
           "3-sigma tube", ylim_mm=ylim, runs_label="measured")
    out["Fig. 10 analog: the planned trajectory executed on the physics arm against its predicted tube"] = "tube.png"
    pm = np.asarray(pb_pred.ee_mean)
    F.tube(folder / "pbvs_tube.png", np.arange(pm.shape[0]) * sc.tau, pm, np.asarray(pb_pred.ee_cov),
           stack(tr_b, pm.shape[0]), box_half_width=sc.box_half_width, color="#d62728",
           title="Plain PBVS on the MuJoCo arm: executed traces vs predicted 3-sigma tube", runs_label="measured")
    out["Fig. 11 analog: plain PBVS executed on the physics arm against its predicted tube"] = "pbvs_tube.png"
    P = np.array([r["final_position"] for r in planned])
    Pb = np.array([r["final_position"] for r in pbvs])
    rate = float(np.mean([r["success"] for r in planned]))
    rate_b = float(np.mean([r["success"] for r in pbvs]))
    F.final_spread(folder / "final_spread.png", mean[-1], np.asarray(belief.ee_cov[-1]), sc.box_center,
                   sc.box_half_width, P, probability=pred["exact"], simulated=rate, runs_label="measured",
                   title="Planned trajectory: executed end points (physics arm) against the predicted ellipsoid")
    out["End points of the executed planned trajectory against the predicted 3-sigma ellipsoid and the box"] = \
        "final_spread.png"
    F.comparison(folder / "comparison.png", P, Pb, sc.box_center, sc.box_half_width,
                 (mean[-1], np.asarray(belief.ee_cov[-1])), (pm[-1], np.asarray(pb_pred.ee_cov[-1])),
                 rates=(rate, rate_b))
    out["End points on the physics arm: planned trajectory vs plain PBVS"] = "comparison.png"
    _calibration_figures(folder, cal)
    out["Camera calibration: measured spread at each static pose against the fitted noise model"] = \
        "calibration_camera.png"
    out["Joint calibration: per-period residuals of the commanded motions and the fitted stds"] = \
        "calibration_joints.png"
    F.camera_frames(folder / "camera_frames.png", frames_shown)
    out["The eye-in-hand camera at the start, half way and at the capture pose, with the detected tag"] = \
        "camera_frames.png"
    return out


def _calibration_figures(folder: Path, cal: dict) -> None:
    """calibration_camera.png (each term of the paper model against the variable it depends on)
    and calibration_joints.png."""
    from vsplan import figures as F

    ms = cal["camera_measurements"]
    d = np.array([np.linalg.norm(m[:, :3].mean(axis=0)) for m in ms])
    phi = np.array([math.acos(float(np.clip(m[:, 2].mean() / np.linalg.norm(m[:, :3].mean(axis=0)), -1, 1)))
                    for m in ms])
    sd = np.array([m.std(axis=0, ddof=1) for m in ms])
    noise = _core.CameraNoise(**camera_noise(cal["camera"]))
    # The paper model's position stds depend on the distance alone, its rotation stds on the angle
    # alone: the engine's CameraNoise.stds (docs/method.md s.1; any d > 0 for the rotation terms).
    F.calibration_camera(folder / "calibration_camera.png", d, phi, sd,
                         position_std=lambda dd: np.array([np.asarray(noise.stds(x, 0.0))[:3] for x in dd]),
                         rotation_std=lambda ph: np.array([np.asarray(noise.stds(1.0, x))[3:] for x in ph]))
    j = cal["joints"]
    F.calibration_joints(folder / "calibration_joints.png", j["joint_noise_std_rad"], j["joint_noise_std_ci_rad"],
                         j["periods"])


def _gif(folder: Path, sc: Scenario, settings: Any, job: _Job) -> dict[str, str]:
    """Run 0 of the planned trajectory again, seen from outside, as an animated GIF."""
    from PIL import Image

    arm = MujocoArm(sc, seed=0, settings=settings)
    images: list = []
    try:
        entropy = [job.seed, 1, 0]
        arm.reset(int(np.random.SeedSequence(entropy).generate_state(1)[0]))
        model = _job_model(job, arm.robot, sc)
        controller = _core.CaptureController(model, job.q_traj, settings=sc.tracker_settings().replace(
            P0=np.diag(job.joint_std ** 2)))

        every = max(1, int(round(0.1 / sc.tau)))
        arm.prepare(job.q_traj[0])
        k = 0
        images.append(Image.fromarray(arm.outside_image(360, 270)))
        while not controller.finished and k < 10 * len(job.q_traj):
            z = arm.target_measurement()
            arm.command_joint_velocities(controller.step(z))
            k += 1
            if k % every == 0:
                images.append(Image.fromarray(arm.outside_image(360, 270)))
        arm.stop()
        images.append(Image.fromarray(arm.outside_image(360, 270)))
    finally:
        arm.close()
    path = folder / "capture.gif"
    files.write_atomic(path, lambda f: images[0].save(f, format="GIF", save_all=True, append_images=images[1:],
                                                       duration=int(1000 * every * sc.tau), loop=0))
    return {"One capture on the physics arm, seen from outside (run 0 of the planned trajectory)": "capture.gif"}


def _write_html(path: Path, doc: dict, figs: dict[str, str]) -> None:
    """report.html: the shared page (report.html_page, one style with the other reports)."""
    def pct(x: Any) -> str:
        return "-" if x is None else f"{100 * x:.1f} %"

    def row(name: str, part: dict) -> str:
        m = part["measured"]
        lo, hi = m["confidence_interval"]
        std = m.get("final_std_mm") or []
        return (f"<tr><td>{html.escape(name)}</td><td>{pct(part['predicted'])}</td>"
                f"<td>{m['successes']} / {m['runs']} = {pct(m['success_rate'])} [{pct(lo)}, {pct(hi)}]</td>"
                f"<td>{part['gap_points']:+.1f}</td><td>{m['lost']}</td>"
                f"<td>{', '.join(f'{v:.2f}' for v in std) if std else '-'}</td></tr>")

    sc = doc["scenario"]
    cal = doc["calibration"]
    noise = cal["camera"]
    jstd = ", ".join(f"{math.degrees(v):.4f}" for v in cal["joints"]["joint_noise_std_rad"])
    t = doc["timing_s"]
    body = f"""<h1>vsplan experiment on the MuJoCo arm: {html.escape(sc['name'])}</h1>
<p>{html.escape(sc.get('description', ''))}. The noise models were calibrated on the arm, the trajectory planned and
its success predicted with them, then executed {doc['runs']} times (and plain PBVS as often) by the tracker that was
predicted ({html.escape(_tracker_text(doc['planned'].get('tracker')))}); each run is scored by the true tool
{html.escape(doc['planned'].get('success_test', 'position'))} from the physics state against the
&plusmn;{', '.join(f'{1e3 * h:g}' for h in sc['box_half_width_m'])} mm box{report.angle_text(sc)} (a run the
tracker aborted or the watchdog stopped fails). Seed {doc['seed']}.</p>
<table><tr><th></th><th>predicted (exact)</th><th>measured on the arm (95 % interval)</th><th>gap (points)</th>
<th>lost (watchdog)</th><th>final std x, y, z (mm)</th></tr>
{row('Planned trajectory (LQG tracking)', doc['planned'])}
{row('Plain PBVS', doc['pbvs'])}
</table>
<p>Calibrated: joint noise std per period {jstd} deg ({html.escape(cal['joints']['method'])});
camera k_xy = {noise['k_xy']:.4g}, k_z = {noise['k_z']:.4g}, k_rxy = {noise['k_rxy']:.4g}, k_rz = {noise['k_rz']:.4g},
floor_t = {noise['floor_t_m']:.3g} m, floor_r = {noise['floor_r_rad']:.3g} rad ({html.escape(cal['camera']['method'])}).</p>
<p>Time: calibration {t.get('calibration', 0):.1f} s, planning {t.get('plan_and_predict', 0):.1f} s, planned runs
{t.get('planned_runs', 0):.1f} s, PBVS runs {t.get('pbvs_runs', 0):.1f} s, total {t.get('total', 0):.1f} s
with {doc['workers']} worker processes.</p>
{report.figures_html(figs)}
{report.written_note(doc['versions'], "experiment.json")}"""
    files.write_atomic(path, report.html_page(f"vsplan experiment: {sc['name']}", body))
