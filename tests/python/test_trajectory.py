"""Time parameterisation against a plain NumPy re-implementation of the rest-to-rest
trapezoid and against the limits on the sampled rows."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vsplan


def trapezoid_duration(path: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> float:
    """Sum over segments of the time-optimal rest-to-rest time, joints synchronised."""
    total = 0.0
    for a, b in zip(path[:-1], path[1:]):
        d = np.abs(b - a)
        if not d.any():
            continue
        moving = d > 0
        # Per joint: distance d at speed v, acceleration a; the slowest joint sets the time.
        times = []
        for dj, vj, aj in zip(d[moving], vmax[moving], amax[moving]):
            if vj * vj / aj >= dj:
                times.append(2.0 * math.sqrt(dj / aj))
            else:
                times.append(vj / aj + dj / vj)
        # A common path parameter: the joint with the smallest speed and acceleration
        # ratio governs; for a single governing joint both reductions agree.
        v = np.min(vmax[moving] / d[moving])
        acc = np.min(amax[moving] / d[moving])
        seg = 2.0 * math.sqrt(1.0 / acc) if v * v / acc >= 1.0 else v / acc + 1.0 / v
        assert seg >= max(times) - 1e-12
        total += seg
    return total


def test_duration_matches_numpy_reference():
    rng = np.random.default_rng(4)
    for _ in range(20):
        path = rng.uniform(-1, 1, size=(int(rng.integers(2, 6)), 6))
        vmax = rng.uniform(0.2, 1.0, 6)
        amax = rng.uniform(0.3, 2.0, 6)
        ref = trapezoid_duration(path, vmax, amax)
        assert vsplan.path_duration(path, vmax, amax) == pytest.approx(ref, rel=1e-12)


def test_rows_one_period_apart_within_limits():
    rng = np.random.default_rng(5)
    tau = 0.05
    for _ in range(20):
        path = rng.uniform(-1.5, 1.5, size=(4, 6))
        vmax = rng.uniform(0.2, 1.0, 6)
        amax = rng.uniform(0.3, 2.0, 6)
        q = vsplan.time_parameterize(path, tau, vmax, amax)
        T = vsplan.path_duration(path, vmax, amax)
        assert q.shape == (math.ceil(T / tau - 1e-9) + 1, 6)
        assert np.array_equal(q[0], path[0]) and np.array_equal(q[-1], path[-1])
        assert np.all(np.abs(np.diff(q, axis=0)) <= vmax * tau * (1 + 1e-12))
        assert np.all(np.abs(np.diff(q, 2, axis=0)) <= amax * tau**2 * (1 + 1e-9) + 1e-15)
        # u* from the engine equals the forward differences
        u = vsplan.nominal_controls(q, tau)
        assert np.allclose(u[:-1], np.diff(q, axis=0) / tau) and not u[-1].any()


def test_velocity_only_and_scalar_limits():
    path = np.array([[0.0, 0.0], [1.0, 0.5]])
    assert vsplan.path_duration(path, 0.5) == pytest.approx(2.0)
    q = vsplan.time_parameterize(path, 0.1, 0.5)
    assert q.shape == (21, 2)
    # constant speed: equally spaced rows on the segment
    assert np.allclose(np.diff(q, axis=0), [0.05, 0.025])


def test_resample_path_equal_arc_length():
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.0]])
    r = vsplan.resample_path(path, 5)
    assert np.allclose(np.linalg.norm(np.diff(r, axis=0), axis=1), 1.0)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(path=np.zeros((2, 2)), tau=0.0, max_velocity=1.0), "tau"),
        (dict(path=np.zeros((2, 2)), tau=0.1, max_velocity=[1.0, 1.0, 1.0]), "max_velocity"),
        (dict(path=np.zeros((2, 2)), tau=0.1, max_velocity=-1.0), "max_velocity"),
        (dict(path=np.zeros((2, 2)), tau=0.1, max_velocity=1.0, max_acceleration=0.0), "max_acceleration"),
        (dict(path=np.array([[0.0, np.nan]]), tau=0.1, max_velocity=1.0), "path"),
        (dict(path=np.zeros(3), tau=0.1, max_velocity=1.0), "path"),
    ],
)
def test_bad_input(kwargs, word):
    with pytest.raises(ValueError, match=word):
        vsplan.time_parameterize(**kwargs)
