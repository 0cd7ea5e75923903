"""The probability map over target poses (docs/method.md s.17): where to capture.

For each candidate target pose ``T_k`` (4, 4), the model's target is replaced by it, the tolerance
box is re-centred on its position (half-widths kept; an orientation tolerance, where the box has
one, turned with the target), ``candidates`` trajectories are planned from ``q_start`` by the
engine's planner (:func:`vsplan.plan`) and the best predicted success probability is kept. A target
the arm cannot capture (no inverse-kinematics solution, the target out of view at the start, no
path) gets probability 0 and no trajectory, with the reason.

Every target is planned with its own seed, derived from ``(seed, k)`` alone, by one planner call on
one thread, so the map does not depend on how the targets are scheduled: the engine's threads
(default) and a Dask cluster (``scheduler=``) give the same numbers to the last bit.

:func:`grid_targets` turns a scenario's ``[map]`` section into the targets; ``vsplan map``
(:func:`vsplan.api.run_map`) draws and reports the map.
"""

from __future__ import annotations

import copyreg
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from vsplan import _core
from vsplan.scenario import ScenarioError
from vsplan.stats import splitmix64

__all__ = ["ProbabilityMap", "probability_map", "target_seed", "grid_targets", "MapGrid",
           "DEFAULT_CONNECT_TIMEOUT_S", "MAP_IK_ATTEMPTS"]

#: Seconds to wait for a Dask scheduler before giving up with a ValueError.
DEFAULT_CONNECT_TIMEOUT_S = 5.0

#: The most targets a grid may have, even with force (a map keeps under 1 KB per target
#: besides its working chunk; a larger grid is refused before anything is allocated).
MAX_GRID_TARGETS = 1_000_000

#: Seeded inverse-kinematics starts per target (vsplan.plan's ik_attempts; the plan's default is 32).
MAP_IK_ATTEMPTS = 16

def target_seed(seed: int, k: int) -> int:
    """The planner seed of target ``k`` of a map with seed ``seed`` (docs/method.md s.17): a
    splitmix64 hash of both, so that it depends on nothing else (not the order, the chunk or the
    worker that plans it). A 63-bit non-negative integer."""
    return splitmix64(splitmix64(int(seed) ^ 0x6D61705F73656564) + int(k)) >> 1


# --------------------------------------------------------------------------------------
# Pickling the engine's model (for Dask workers): every number copied exactly, the robot by
# its recipe (Robot.recipe), so a worker rebuilds the very model the client holds.


def _camera_noise(args: tuple) -> Any:
    constant, stds, coeffs = args
    return _core.CameraNoise.constant(np.asarray(stds)) if constant else _core.CameraNoise(*coeffs)


def _reduce_noise(n: Any) -> tuple:
    return (_camera_noise, ((bool(n.is_constant), np.asarray(n.constant_std).copy(),
                             (n.k_xy, n.k_z, n.k_rxy, n.k_rz, n.floor_t, n.floor_r)),))


def _reduce_eye_in_hand(c: Any) -> tuple:
    return (_core.EyeInHandCamera, (np.asarray(c.hand_eye).copy(), c.noise))


def _reduce_intrinsics(i: Any) -> tuple:
    return (_core.CameraIntrinsics, (i.px, i.py, i.u0, i.v0, i.width, i.height))


def _reduce_point_camera(c: Any) -> tuple:
    return (_core.PointCamera, (np.asarray(c.hand_eye).copy(), c.intrinsics, np.asarray(c.points).copy(),
                                float(c.pixel_std), float(c.margin_px)))


def _model(robot: Any, camera: Any, target: Any, joint_noise_std: Any, tau: float, extra: dict) -> Any:
    return _core.Model(robot, camera, target, joint_noise_std, tau, **extra)


def _model_extras(m: Any) -> dict:
    """Keywords of Model beyond the five the engine always had (an uncertain target's prior)."""
    prior = getattr(m, "target_prior_std", None)
    return {} if prior is None else {"target_prior_std": np.asarray(prior).copy()}


def _reduce_model(m: Any) -> tuple:
    return (_model, (m.robot, m.camera, np.asarray(m.target).copy(), np.asarray(m.joint_noise_std).copy(),
                     float(m.tau), _model_extras(m)))


copyreg.pickle(_core.CameraNoise, _reduce_noise)
copyreg.pickle(_core.EyeInHandCamera, _reduce_eye_in_hand)
copyreg.pickle(_core.CameraIntrinsics, _reduce_intrinsics)
copyreg.pickle(_core.PointCamera, _reduce_point_camera)
copyreg.pickle(_core.Model, _reduce_model)


# --------------------------------------------------------------------------------------
# The map


@dataclass
class ProbabilityMap:
    """The success probability of the best of ``candidates`` planned trajectories to each
    target (vsplan.probability_map)."""

    targets: np.ndarray                 # (K, 4, 4) bTo of each target
    probabilities: np.ndarray           # (K,) 0 for the unreachable
    best: int                           # index of the most likely target; -1 when none is reachable
    trajectories: list                  # (l_k+1, dof) best trajectory per target, None if unreachable
    reasons: list                       # "" for a reachable target, else why it is not
    seeds: list                         # planner seed of each target (target_seed(seed, k))
    candidates: int
    seed: int
    alpha: float = 1.0
    beta: float = 1.0
    candidate_counts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # trajectories ranked per target
    scheduler: str = "threads"          # "threads" or the Dask scheduler's address
    timing_s: dict = field(default_factory=dict)
    grid: tuple | None = None           # (nx, ny, nz) when the targets are a grid (target k = (i, j, l), C order)
    axes: list | None = None            # the grid's coordinates along x, y, z (m) when a grid
    reachable_mask: np.ndarray | None = None   # (K,) bool; None: from the trajectories

    def __len__(self) -> int:
        return int(self.probabilities.size)

    @property
    def positions(self) -> np.ndarray:
        """(K, 3) target positions, m."""
        return self.targets[:, :3, 3].copy()

    @property
    def reachable(self) -> np.ndarray:
        """(K,) bool: a trajectory was planned to the target."""
        if self.reachable_mask is not None:
            return self.reachable_mask.copy()
        return np.array([t is not None for t in self.trajectories], dtype=bool)

    @property
    def best_target(self) -> np.ndarray | None:
        return None if self.best < 0 else self.targets[self.best].copy()

    @property
    def best_probability(self) -> float:
        return 0.0 if self.best < 0 else float(self.probabilities[self.best])

    @property
    def best_trajectory(self) -> np.ndarray | None:
        return None if self.best < 0 else self.trajectories[self.best]

    def probability_grid(self) -> np.ndarray:
        """The probabilities as (nx, ny, nz) for a grid map (ValueError otherwise)."""
        if self.grid is None:
            raise ValueError("probability_grid: this map's targets are not a grid")
        return self.probabilities.reshape(self.grid)

    def to_dict(self) -> dict:
        """Every number, JSON-ready (without the trajectories: see best_trajectory)."""
        reach = self.reachable
        return {
            "targets": len(self),
            "reachable": int(reach.sum()),
            "candidates": self.candidates,
            "seed": self.seed,
            "alpha": self.alpha,
            "beta": self.beta,
            "scheduler": self.scheduler,
            "best": self.best,
            "best_probability": self.best_probability,
            "best_target": self.best_target,
            "best_position_m": None if self.best < 0 else self.targets[self.best, :3, 3],
            "probabilities": self.probabilities,
            "positions_m": self.positions,
            "reasons": {str(k): r for k, r in enumerate(self.reasons) if r},
            "grid": None if self.grid is None else list(self.grid),
            "timing_s": dict(self.timing_s),
        }

    def __repr__(self) -> str:
        return (f"ProbabilityMap(targets={len(self)}, reachable={int(self.reachable.sum())}, best={self.best}, "
                f"probability={self.best_probability:.4f})")


def _check_targets(targets: Any) -> np.ndarray:
    try:
        T = np.array(targets, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"targets: expected an array of 4x4 poses (K, 4, 4), got {type(targets).__name__}") from None
    if T.ndim == 2 and T.shape == (4, 4):
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError(f"targets: expected shape (K, 4, 4), got {T.shape}")
    if T.shape[0] == 0:
        raise ValueError("targets: expected at least one target, got none (K = 0)")
    if not np.all(np.isfinite(T)):
        k = int(np.argwhere(~np.isfinite(T))[0][0])
        raise ValueError(f"targets[{k}]: expected finite numbers, got a non-finite one")
    R = T[:, :3, :3]
    orth = np.abs(np.einsum("kji,kjl->kil", R, R) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    last = np.abs(T[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).sum(axis=1)
    bad = np.flatnonzero((orth > 1e-6) | (det < 0) | (last > 1e-9))
    if bad.size:
        k = int(bad[0])
        what = f"a rotation block off by {orth[k]:.3g}" if orth[k] > 1e-6 or det[k] < 0 else "another last row"
        raise ValueError(f"targets[{k}]: expected a rigid transform (orthonormal rotation with determinant +1, "
                         f"last row [0, 0, 0, 1]), got {what}" + (f" ({bad.size} such targets)" if bad.size > 1 else ""))
    return T


def _recentred(box: Any, T: np.ndarray) -> Any:
    """The tolerance box moved onto target T: centre at its position, half-widths kept, and an
    orientation tolerance (half_angle), where the box has one, about the target's axes."""
    center = np.ascontiguousarray(T[:3, 3])
    half_angle = getattr(box, "half_angle", None)
    if half_angle is not None and np.all(np.isfinite(np.asarray(half_angle))):
        return _core.ToleranceBox(center, np.asarray(box.half_width), half_angle=np.asarray(half_angle),
                                  orientation=np.ascontiguousarray(T[:3, :3]))
    return _core.ToleranceBox(center, np.asarray(box.half_width))


def _retarget(model: Any, T: np.ndarray) -> Any:
    return _core.Model(model.robot, model.camera, np.ascontiguousarray(T), model.joint_noise_std, model.tau,
                       **_model_extras(model))


def _plan_target(model: Any, q_start: np.ndarray, box: Any, T: np.ndarray, seed: int, candidates: int,
                 alpha: float, beta: float, options: dict) -> tuple:
    """One target: (probability, best trajectory or None, reason, candidates ranked). The one
    computation both schedulers run."""
    try:
        model_k = _retarget(model, T)
        plan = _core.plan(model_k, q_start, _recentred(box, T), candidates=candidates, seed=seed, alpha=alpha,
                          beta=beta, threads=1, probability_seed=seed, **options)
    except (ValueError, RuntimeError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        return 0.0, None, msg, 0
    return float(plan.best_probability), np.asarray(plan.best_trajectory), "", len(plan)


def _plan_chunk(model: Any, q_start: np.ndarray, box: Any, targets: np.ndarray, seeds: Sequence[int],
                candidates: int, alpha: float, beta: float, options: dict) -> list:
    """A chunk of targets, one after another (a Dask task)."""
    return [_plan_target(model, q_start, box, targets[i], int(seeds[i]), candidates, alpha, beta, options)
            for i in range(targets.shape[0])]


def _threads(threads: int) -> int:
    if threads > 0:
        return threads
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


_SCHEMES = ("tcp", "tls", "ws", "wss", "inproc", "ucx")


def parse_scheduler_address(address: str) -> tuple[str, str, int | None]:
    """(scheme, host, port) of a Dask scheduler address, ``tcp://host:8786`` or ``host:8786``;
    ValueError at once, before any connection, when it is not one."""
    text = address.strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme not in _SCHEMES:
        raise ValueError(f"scheduler: {address!r}: expected an address like tcp://host:8786 (schemes: "
                         f"{', '.join(_SCHEMES)}), got the scheme {scheme!r}")
    if scheme == "inproc":
        return scheme, rest, None
    if rest.startswith("["):   # [ipv6]:port
        host, close, tail = rest[1:].partition("]")
        colon, port_text = (":", tail[1:]) if close and tail.startswith(":") else ("", "")
    else:
        host, colon, port_text = rest.rpartition(":")
        if ":" in host:
            colon = ""
    if not colon or not host or any(c in host for c in "/ ?#@"):
        raise ValueError(f"scheduler: {address!r}: expected an address like tcp://host:8786 (a host and a port)")
    if not (port_text.isdigit() and 0 < int(port_text) < 65536):
        raise ValueError(f"scheduler: {address!r}: expected a port number from 1 to 65535, got {port_text!r}")
    return scheme, host, int(port_text)


def _tls_context(scheme: str, address: str) -> Any:
    """The client TLS context Dask's configuration gives (distributed.comm.tls.*), for tls:// and
    wss://; a ValueError at once when it gives none (Dask would fail only after its timeout, or
    with a traceback)."""
    import distributed

    ctx = distributed.Security().get_connection_args("client").get("ssl_context")
    if ctx is None:
        raise ValueError(f"scheduler: {address!r}: a {scheme}:// scheduler needs TLS credentials, and Dask's "
                         "configuration has none (set distributed.comm.tls.ca-file, .client.cert and .client.key, "
                         "or pass a dask.distributed.Client built with security=)")
    return ctx


def _read_exactly(sock: Any, n: int, deadline: float) -> bytes:
    """Up to n bytes from sock before the deadline (fewer when it closes or stays silent)."""
    data = b""
    try:
        while len(data) < n:
            sock.settimeout(max(0.05, deadline - time.monotonic()))
            chunk = sock.recv(n - len(data))
            if not chunk:
                break
            data += chunk
    except OSError:
        pass
    return data


def _probe(scheme: str, host: str, port: int, address: str, timeout: float) -> None:
    """The address answers as a Dask scheduler does, checked on a socket of our own before
    dask.distributed reads a byte (it would try to allocate what a foreign service's bytes seem to
    announce, or wait out its timeout and print a traceback). tcp:// and tls://: the scheduler
    accepts the connection and at once sends its handshake, a message whose first 8 bytes count
    its frames (a few). ws:// and wss://: it answers an HTTP upgrade with "101 Switching
    Protocols". An address where nothing listens, or a service that says something else (an SSH
    or HTTP server) or nothing, is a one-line ValueError within ``timeout`` seconds."""
    import base64
    import os
    import socket
    import ssl
    import struct

    deadline = time.monotonic() + timeout
    secure = scheme in ("tls", "wss")
    ctx = _tls_context(scheme, address) if secure else None
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except OSError as e:
        raise ValueError(f"scheduler: cannot connect to the Dask scheduler {address!r} within {timeout:g} s "
                         f"({type(e).__name__}: {e.strerror or e})") from None
    try:
        if secure:
            sock.settimeout(max(0.05, deadline - time.monotonic()))
            try:
                sock = ctx.wrap_socket(sock, server_hostname=host if ctx.check_hostname else None)
            except (OSError, ssl.SSLError) as e:
                raise ValueError(f"scheduler: {address!r}: the TLS handshake failed ({type(e).__name__}: "
                                 f"{str(e).splitlines()[0] if str(e) else 'no reason given'})") from None
        if scheme in ("tcp", "tls"):
            head = _read_exactly(sock, 8, deadline)
            if len(head) < 8:
                raise ValueError(f"scheduler: {address!r} accepts connections but does not answer as a Dask "
                                 f"scheduler within {timeout:g} s (is it one?)")
            frames = struct.unpack("<Q", head)[0]
            if not 0 < frames <= 64:
                shown = head.decode("ascii", "replace").encode("unicode_escape").decode()
                raise ValueError(f"scheduler: {address!r} is not a Dask scheduler (it answered {shown!r}...)")
        else:
            key = base64.b64encode(os.urandom(16)).decode()
            request = (f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                       f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n")
            try:
                sock.sendall(request.encode())
            except OSError:
                pass
            status = _read_exactly(sock, 12, deadline)
            if not status.startswith(b"HTTP/1.1 101"):
                shown = status.decode("ascii", "replace").encode("unicode_escape").decode()
                raise ValueError(f"scheduler: {address!r} is not a Dask scheduler over websockets (it answered "
                                 f"{shown!r}..., expected an HTTP upgrade, 101 Switching Protocols)")
    finally:
        sock.close()


def _close_half_made(error: BaseException, distributed: Any) -> None:
    """Close the Client a failed constructor left behind (its frames hold it): else its __del__
    runs at exit, waits 10 s for a loop that is gone, and prints a traceback."""
    tb = error.__traceback__
    while tb is not None:
        half = tb.tb_frame.f_locals.get("self")
        if isinstance(half, distributed.Client):
            try:
                half.close(timeout=1)
            except Exception:  # noqa: BLE001  (it never worked; closing is best effort)
                pass
        tb = tb.tb_next


def _connect(scheduler: Any, timeout: float) -> tuple[Any, bool, str]:
    """(client, whether we opened it, its address). A malformed address is refused at once; an
    unreachable or foreign service within ``timeout`` seconds; always a one-line ValueError."""
    if isinstance(scheduler, str):
        if not scheduler.strip():
            raise ValueError("scheduler: expected None (the engine's threads), a Dask scheduler address "
                             f"('tcp://host:8786') or a dask.distributed.Client, got {scheduler!r}")
        scheme, host, port = parse_scheduler_address(scheduler)
    try:
        import distributed
    except ImportError:
        raise ValueError("scheduler: a Dask scheduler needs dask.distributed (pip install 'vsplan[dask]')") from None
    if isinstance(scheduler, distributed.Client):
        return scheduler, False, str(scheduler.scheduler.address if scheduler.scheduler else "client")
    if not isinstance(scheduler, str):
        raise ValueError("scheduler: expected None (the engine's threads), a Dask scheduler address "
                         f"('tcp://host:8786') or a dask.distributed.Client, got {scheduler!r}")
    address = scheduler.strip()
    if "://" not in address:
        address = f"tcp://{address}"
    if scheme != "inproc" and scheme != "ucx":
        _probe(scheme, host, int(port), address, timeout)
    import gc
    import sys

    hook = sys.unraisablehook
    sys.unraisablehook = lambda unraisable: None   # a half-made Client's __del__ complains on failure
    failure = ""
    try:
        client = distributed.Client(address, timeout=f"{timeout}s", set_as_default=False)
    except Exception as e:  # noqa: BLE001  (whatever the library raised: one line, not a traceback)
        _close_half_made(e, distributed)
        failure = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
    finally:
        gc.collect()
        sys.unraisablehook = hook
    if failure:
        raise ValueError(f"scheduler: cannot connect to the Dask scheduler {address!r} within {timeout:g} s "
                         f"({failure})")
    return client, True, address


def probability_map(model: Any, q_start: Any, box: Any, targets: Any, candidates: int = 8, seed: int = 0,
                    alpha: float = 1.0, beta: float = 1.0, scheduler: Any = None, *, threads: int = 0,
                    chunk_size: int | None = None, connect_timeout: float = DEFAULT_CONNECT_TIMEOUT_S,
                    keep_trajectories: bool = False, progress: Any = None, stop: Any = None,
                    **plan_options: Any) -> ProbabilityMap:
    """The success probability of the best trajectory to each of ``targets`` (docs/method.md s.17).

    model: a vsplan.Model (its target is replaced by each of ``targets`` in turn); q_start (dof,);
    box: a vsplan.ToleranceBox whose half-widths (and angles) are re-centred on each target;
    targets (K, 4, 4) rigid transforms bTo. ``candidates`` trajectories are planned to each target
    (vsplan.plan with seed target_seed(seed, k), on one thread) and the best probability kept;
    unreachable targets get 0, no trajectory and their reason (``.reasons``).
    scheduler: None, the engine's threads (``threads``, 0 = all cores); or a Dask scheduler address
    (``"tcp://host:8786"``; ValueError when it does not answer within ``connect_timeout`` s) or a
    ``dask.distributed.Client``: the targets go to the cluster in chunks of ``chunk_size`` (default:
    about four chunks per worker). The numbers are the same either way, to the last bit.
    plan_options: further keywords of vsplan.plan (planner, P0, max_joint_speed, method, ...);
    ``ik_attempts`` defaults to MAP_IK_ATTEMPTS (16, vsplan.plan's 32: the inverse kinematics is
    most of a target's cost, and 16 spread starts find the same reachable targets on the shipped
    arms, docs/method.md s.17).
    keep_trajectories: keep every reachable target's best trajectory in ``.trajectories`` (default:
    the best target's only, so that the memory is under 1 KB a target (measured: 0.6 KB), not a trajectory (hundreds of KB)).
    progress: called as progress(done, total) as targets finish. stop: a vsplan.StopToken; when
    requested (or on Ctrl-C) no queued target is started, the ones being planned finish, and
    KeyboardInterrupt is raised, within about a second.
    """
    if isinstance(candidates, bool) or not isinstance(candidates, (int, np.integer)) or candidates < 1:
        raise ValueError(f"candidates: expected an integer >= 1, got {candidates!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 0:
        raise ValueError(f"threads: expected an integer >= 0 (0 = all cores), got {threads!r}")
    if chunk_size is not None and (not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1):
        raise ValueError(f"chunk_size: expected None or an integer >= 1, got {chunk_size!r}")
    if not (isinstance(connect_timeout, (int, float)) and connect_timeout > 0 and math.isfinite(connect_timeout)):
        raise ValueError(f"connect_timeout: expected a number of seconds > 0, got {connect_timeout!r}")
    for name in ("threads", "seed", "probability_seed", "candidates", "keep_beliefs"):
        if name in plan_options:
            raise ValueError(f"{name}: set by probability_map itself, not a plan option")
    if not isinstance(model, _core.Model):
        raise ValueError(f"model: expected a vsplan.Model, got {type(model).__name__}")
    if not isinstance(box, _core.ToleranceBox):
        raise ValueError(f"box: expected a vsplan.ToleranceBox, got {type(box).__name__}")
    for name, v in (("alpha", alpha), ("beta", beta)):
        if not (isinstance(v, (int, float, np.floating)) and v > 0 and math.isfinite(v)):
            raise ValueError(f"{name}: expected a finite number > 0, got {v!r}")
    plan_options = {"ik_attempts": MAP_IK_ATTEMPTS, "check_runs": 0} | dict(plan_options)
    robot = model.robot
    try:
        q0 = np.array(q_start, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"q_start: expected {robot.dof} joint values, got {q_start!r}") from None
    if q0.size != robot.dof or not np.all(np.isfinite(q0)):
        raise ValueError(f"q_start: expected {robot.dof} finite joint values, got {np.asarray(q_start).shape}")
    if not robot.within_limits(q0):
        raise ValueError("q_start: outside the joint limits")
    T = _check_targets(targets)
    K = T.shape[0]
    seeds = [target_seed(int(seed), k) for k in range(K)]
    alpha, beta = float(alpha), float(beta)
    t0 = time.perf_counter()
    # Per target only numbers are kept (and its trajectory when keep_trajectories): the memory of
    # a map is its working chunk plus under 1 KB a target.
    probs = np.zeros(K)
    reach = np.zeros(K, dtype=bool)
    counts = np.zeros(K, dtype=np.int32)
    reasons: list = [""] * K
    trajs: list = [None] * K
    best = [-1, -1.0, None]      # index, probability, trajectory
    interned: dict[str, str] = {}
    done = [0]

    def store(k: int, r: tuple) -> None:
        p, traj, reason, n = r
        probs[k], counts[k] = p, n
        reasons[k] = interned.setdefault(reason, reason)
        if traj is not None:
            reach[k] = True
            if keep_trajectories:
                trajs[k] = traj
            if p > best[1] or (p == best[1] and k < best[0]):
                best[:] = [k, p, traj]
        done[0] += 1

    def report_progress() -> None:
        if progress is not None:
            progress(done[0], K)

    def stopped() -> bool:
        return stop is not None and bool(stop.requested)

    args = (int(candidates), alpha, beta, plan_options)
    where = "threads"
    if scheduler is None:
        n = min(_threads(int(threads)), K)
        _run_on_threads(n, K, lambda k: _plan_target(model, q0, box, T[k], seeds[k], *args), store,
                        report_progress, stopped)
    else:
        client, opened, where = _connect(scheduler, float(connect_timeout))
        try:
            if chunk_size is None:
                workers = max(1, len(client.scheduler_info().get("workers", {})))
                chunk_size = max(1, math.ceil(K / (4 * workers)))
            _run_on_dask(client, K, int(chunk_size),
                         lambda s, e: (_plan_chunk, model, q0, box, T[s:e], seeds[s:e], *args), store,
                         report_progress, stopped, where)
        finally:
            if opened:
                client.close()
    elapsed = time.perf_counter() - t0
    if best[0] >= 0:
        trajs[best[0]] = best[2]
    return ProbabilityMap(targets=T, probabilities=probs, best=int(best[0]), trajectories=trajs, reasons=reasons,
                          seeds=seeds, candidates=int(candidates), seed=int(seed), alpha=alpha, beta=beta,
                          candidate_counts=counts.astype(int), scheduler=where,
                          timing_s={"total": elapsed, "per_target": elapsed / K}, reachable_mask=reach)


def _run_on_threads(n: int, K: int, task, store, report_progress, stopped) -> None:
    """Targets 0..K-1 on n threads, at most 2 n submitted at a time: a stop (Ctrl-C in this thread,
    or the token) cancels what is queued and waits only for the n targets being planned (a
    target's plan takes well under a second), then raises KeyboardInterrupt."""
    from concurrent.futures import FIRST_COMPLETED, wait

    pool = ThreadPoolExecutor(max_workers=n)
    pending: dict = {}
    nxt = 0
    last = 0.0
    try:
        while nxt < K or pending:
            if stopped():
                raise KeyboardInterrupt
            while nxt < K and len(pending) < 2 * n:
                pending[pool.submit(task, nxt)] = nxt
                nxt += 1
            finished, _ = wait(list(pending), timeout=0.2, return_when=FIRST_COMPLETED)
            for f in finished:
                store(pending.pop(f), f.result())
            if time.monotonic() - last > 0.2:
                report_progress()
                last = time.monotonic()
    except BaseException:
        for f in pending:
            f.cancel()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    report_progress()


def _run_on_dask(client, K: int, chunk: int, task, store, report_progress, stopped, address: str) -> None:
    """Targets in chunks on a Dask cluster, gathered as they finish; a stop cancels the rest."""
    futures = {}
    for s in range(0, K, chunk):
        fn, *fargs = task(s, min(K, s + chunk))
        futures[client.submit(fn, *fargs, pure=False)] = s
    remaining = set(futures)
    try:
        while remaining:
            if stopped():
                raise KeyboardInterrupt
            finished = [f for f in remaining if f.done()]
            if not finished:
                time.sleep(0.05)
                continue
            for f in finished:
                remaining.discard(f)
                try:
                    part = f.result()
                except (OSError, TimeoutError) as e:
                    raise ValueError(f"scheduler: the Dask cluster at {address!r} failed a task "
                                     f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None
                for i, r in enumerate(part):
                    store(futures[f] + i, r)
            report_progress()
    except BaseException:
        client.cancel(list(remaining))
        raise


# --------------------------------------------------------------------------------------
# Targets from a scenario's [map] section


@dataclass
class MapGrid:
    """The targets of a scenario's [map] section."""

    targets: np.ndarray            # (K, 4, 4)
    shape: tuple | None            # (nx, ny, nz) for a grid (target k = (i, j, l) in C order), None for a list
    axes: list | None              # the grid's x, y, z coordinates, m
    orientation: str               # "fixed" or "facing"


def _facing_rotation(p: np.ndarray, point: np.ndarray, ref: np.ndarray) -> np.ndarray | None:
    """A rotation whose z axis points from p to `point`, its x axis as close to ref's x as that allows."""
    z = point - p
    nz = np.linalg.norm(z)
    if not nz > 1e-9:
        return None
    z = z / nz
    for cand in (ref[:, 0], ref[:, 1], ref[:, 2]):
        x = cand - z * (cand @ z)
        if np.linalg.norm(x) > 1e-6:
            break
    x = x / np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def grid_targets(sc: Any, *, force: bool = False) -> MapGrid:
    """The targets of scenario ``sc``'s [map] section (docs/method.md s.17). A grid: lower_mm,
    upper_mm and counts (points per axis, ends included; one point: the middle) or step_mm; or an
    explicit positions_mm list. Orientation "fixed": the scenario target's rotation; "facing":
    the target's z axis (the tool's, at capture) towards facing_point_mm. More than
    map.max_targets grid targets are refused unless ``force``. ScenarioError naming the key."""
    m = dict(sc.raw.get("map", {}))
    lines = getattr(sc.table, "lines", {}) if sc.table is not None else {}

    def err(key: str, msg: str) -> ScenarioError:
        line = lines.get(f"map.{key}") if hasattr(lines, "get") else None
        return ScenarioError(f"{sc.source}" + (f":{line}" if line else "") + f": map.{key}: {msg}")

    grid_keys = [k for k in ("lower_mm", "upper_mm", "counts", "step_mm") if k in m]
    if "positions_mm" in m and grid_keys:
        raise err("positions_mm", f"give either positions_mm or a grid (lower_mm, upper_mm, counts or step_mm), not "
                                  f"both (also given: {', '.join('map.' + k for k in grid_keys)})")
    if "positions_mm" not in m and not grid_keys:
        raise ScenarioError(f"{sc.source}: map: the scenario has no [map] region: give map.lower_mm, map.upper_mm and "
                            "map.counts (or map.step_mm), or map.positions_mm")
    R0 = np.asarray(sc.target, dtype=float)[:3, :3]
    shape = axes = None
    if "positions_mm" in m:
        P = np.asarray(m["positions_mm"], dtype=float).reshape(-1, 3) * 1e-3
    else:
        for k in ("lower_mm", "upper_mm"):
            if k not in m:
                raise err(k, "required with a grid (map.lower_mm and map.upper_mm are its corners)")
        if ("counts" in m) == ("step_mm" in m):
            raise err("counts", "give exactly one of map.counts (points per axis) and map.step_mm")
        lo = np.asarray(m["lower_mm"], dtype=float) * 1e-3
        hi = np.asarray(m["upper_mm"], dtype=float) * 1e-3
        for i in range(3):
            if hi[i] < lo[i]:
                raise err("upper_mm", f"an empty region: expected upper > lower on axis {'xyz'[i]} "
                                      f"(equal only with one point there), got lower {1e3 * lo[i]:g} mm, "
                                      f"upper {1e3 * hi[i]:g} mm")
        # The sizes as exact Python integers, checked before anything is allocated: a float count
        # or a tiny step must not wrap a 64-bit product past the limit (issue 26).
        if "counts" in m:
            counts = []
            for x in m["counts"]:
                x = float(x)
                if not (math.isfinite(x) and x >= 1 and x == math.floor(x)):
                    raise err("counts", f"expected whole numbers >= 1, got {list(m['counts'])}")
                counts.append(int(x))
        else:
            step = np.asarray(m["step_mm"], dtype=float) * 1e-3
            counts = []
            for i in range(3):
                n = (hi[i] - lo[i]) / step[i] + 1e-9
                if not math.isfinite(n) or n >= MAX_GRID_TARGETS:
                    raise err("step_mm", f"step {1e3 * step[i]:g} mm over {1e3 * (hi[i] - lo[i]):g} mm on axis "
                                         f"{'xyz'[i]} gives more than {MAX_GRID_TARGETS} points; expected a larger step")
                counts.append(int(math.floor(n)) + 1)
        for i in range(3):
            if hi[i] == lo[i] and counts[i] > 1:
                raise err("upper_mm", f"an empty region: expected upper > lower on axis {'xyz'[i]} "
                                      f"(equal only with one point there), got lower {1e3 * lo[i]:g} mm, "
                                      f"upper {1e3 * hi[i]:g} mm")
        total = math.prod(counts)
        limit = sc.map_settings.max_targets
        shown = " x ".join(map(str, counts))
        if total > MAX_GRID_TARGETS:
            raise err("counts" if "counts" in m else "step_mm",
                      f"the grid has {total} targets ({shown}), more than the {MAX_GRID_TARGETS} any map may have "
                      "(even with --force); expected fewer points")
        if total > limit and not force:
            raise err("max_targets", f"the grid has {total} targets ({shown}), more than "
                                     f"map.max_targets = {limit}; give --force (force=True) or fewer points")
        if "counts" in m:
            axes = [np.array([0.5 * (lo[i] + hi[i])]) if counts[i] == 1 else np.linspace(lo[i], hi[i], counts[i])
                    for i in range(3)]
        else:
            axes = [lo[i] + step[i] * np.arange(counts[i]) for i in range(3)]
        shape = tuple(int(n) for n in counts)
        X, Y, Z = np.meshgrid(*axes, indexing="ij")
        P = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    rule = sc.map_settings.orientation
    if rule == "facing" and "facing_point_mm" not in m:
        raise err("facing_point_mm", "required with orientation = \"facing\" (the point the tool's z axis faces), mm")
    if rule != "facing" and "facing_point_mm" in m:
        raise err("facing_point_mm", f"goes with orientation = \"facing\", not {rule!r}")
    T = np.repeat(np.eye(4)[None], P.shape[0], axis=0)
    T[:, :3, 3] = P
    if rule == "facing":
        point = np.asarray(m["facing_point_mm"], dtype=float) * 1e-3
        for k in range(P.shape[0]):
            R = _facing_rotation(P[k], point, R0)
            if R is None:
                raise err("facing_point_mm", f"target {k} at {np.round(1e3 * P[k], 3).tolist()} mm is at the facing "
                                             "point itself: no direction to face")
            T[k, :3, :3] = R
    else:
        T[:, :3, :3] = R0
    return MapGrid(targets=T, shape=shape, axes=axes, orientation=rule)
