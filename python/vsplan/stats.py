"""Numbers every layer shares: the success test of a capture, the interval of a success rate, and
the seed hash behind reproducible streams.

One definition each: the commands, the experiment on the physics arm and the re-planning
Monte Carlo score a run, and state its rate's interval, the way the engine's Monte Carlo does
(vsplan.simulate: ``Simulation.success_rate`` with ``Simulation.confidence_interval``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["captured", "wilson_interval", "splitmix64", "Z95"]

#: The two-sided 95 % normal quantile the engine's intervals use.
Z95 = 1.959963984540054

_MASK64 = (1 << 64) - 1


def captured(box: Any, tool_pose: np.ndarray, *, aborted: bool = False) -> bool:
    """Whether a run ended as a capture: the true tool pose ``tool_pose`` (4, 4), in the frame the
    box is given in, inside the tolerance box -- its position, and its rotation error too where the
    box limits angles (docs/method.md s.11) -- and the tracker did not abort. As the engine's
    Monte Carlo scores a run: an aborted run fails wherever the tool stopped."""
    if aborted:
        return False
    T = np.asarray(tool_pose, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"tool_pose: expected a (4, 4) pose, got shape {T.shape}")
    if box.has_angles:
        return bool(box.contains(np.ascontiguousarray(T)))
    return bool(box.contains(np.ascontiguousarray(T[:3, 3])))


def wilson_interval(successes: int, runs: int, *, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval (95 % by default) of a success rate ``successes / runs``: the
    interval the engine's Monte Carlo reports as ``Simulation.confidence_interval``. Exactly 0
    (1) at the lower (upper) end when no run failed (succeeded); (0, 1) without runs."""
    if runs <= 0:
        return (0.0, 1.0)
    p = successes / runs
    d = 1.0 + z * z / runs
    c = (p + z * z / (2 * runs)) / d
    h = z * math.sqrt(p * (1 - p) / runs + z * z / (4 * runs * runs)) / d
    return (0.0 if successes == 0 else max(0.0, c - h), 1.0 if successes == runs else min(1.0, c + h))


def splitmix64(x: int) -> int:
    """One step of the splitmix64 hash (64-bit): seeds derived from (seed, index) that depend on
    nothing else, so that a result does not depend on the order or the worker that computes it."""
    x = (x + 0x9E3779B97F4A7C15) & _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x ^ (x >> 31)
