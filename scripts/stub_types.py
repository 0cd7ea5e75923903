#!/usr/bin/env python3
"""Gives the parameters of vsplan/_core.pyi their real types (run by scripts/stubs after
pybind11-stubgen, on the file it wrote).

The bindings take arrays, paths and optional settings as Python objects and convert them
themselves (so that bad input gets an error naming the argument), which pybind11-stubgen can
only write as typing.Any. Every such parameter of the engine means one thing wherever it
appears, named here once: arrays of floats (numpy.typing.ArrayLike, a float included), paths,
and the engine's own classes. A parameter with a default of None is that type or None.
tests/python/test_stubs.py fails on a typing.Any parameter not named here and on a stub whose
parameters differ from the module's.

    python scripts/stub_types.py [--stdout] python/vsplan/_core.pyi
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ARRAY = "numpy.typing.ArrayLike"
PATH = "str | os.PathLike[str]"
TYPES = {name: ARRAY for name in (
    "q", "z", "target", "P0", "q_traj", "tool", "q_start", "mean", "cov", "orientation", "center",
    "alpha", "beta", "upper", "lower", "max_joint_speed", "max_joint_accel", "joint_limits", "hand_eye",
    "guess", "pixels", "d", "bTe", "bTo", "a", "b", "p", "R", "T", "time_constant_s", "target_prior_std",
    "stds", "rpy", "qd", "q_seed", "q_goal", "position_mean", "pose", "points", "offset", "motion_mean",
    "motion_cov", "initial_command", "half_width", "half_extents", "half_angle", "target_offset",
    "fov_half_angle", "hold_s", "joint_noise_std", "image")}
TYPES.update({
    "path": PATH, "data_dir": PATH, "package_path": PATH,
    "settings": "TrackerSettings", "box": "ToleranceBox", "stop": "StopToken", "actuator": "Actuator",
    "seed": "int", "width": "int", "height": "int", "keep_runs": "bool | int", "keep_traces": "bool | int",
    "check_limits": "bool", "trust_xacro": "bool", "xacro_args": "typing.Mapping[str, str]",
    "joint_types": "typing.Sequence[JointType | str]",
    "obstacles": "typing.Sequence[BoxObstacle | SphereObstacle]",
    "other": "object",
})

NDARRAY = "numpy.typing.NDArray[numpy.float64]"
RETURNS = {   # what the properties and functions stubgen shows as typing.Any return
    "joint_speed_limits": f"{NDARRAY} | None", "goal_shift": f"{NDARRAY} | None",
    "validity": "Validity | None", "half_angle": f"{NDARRAY} | None", "traces": f"{NDARRAY} | None",
    "measure": f"{NDARRAY} | None", "beliefs": "list[Belief] | None", "check": "dict[str, typing.Any] | None",
    "truncation_steps": "list[TruncationStep]",
}
RETURN = re.compile(r"def ([A-Za-z_][A-Za-z_0-9]*)\(([^()]*)\) -> typing\.Any:")
PARAM = re.compile(r"\b([A-Za-z_][A-Za-z_0-9]*): typing\.Any( = None)?")


def retype(text: str) -> str:
    def one(m: re.Match) -> str:
        name, none = m.group(1), m.group(2)
        t = TYPES.get(name)
        if t is None:
            return m.group(0)
        return f"{name}: {t} | None = None" if none else f"{name}: {t}"
    out = PARAM.sub(one, text)
    out = RETURN.sub(lambda m: f"def {m.group(1)}({m.group(2)}) -> {RETURNS[m.group(1)]}:" if m.group(1) in RETURNS
                     else m.group(0), out)
    if "os.PathLike" in out and "\nimport os\n" not in out:
        out = out.replace("\nimport typing\n", "\nimport os\nimport typing\n", 1)
    return out


if __name__ == "__main__":
    args = sys.argv[1:]
    to_stdout = "--stdout" in args   # print the result instead of rewriting the file
    args = [a for a in args if a != "--stdout"]
    if len(args) != 1:
        sys.exit("usage: stub_types.py [--stdout] STUB.pyi")
    path = Path(args[0])
    if not path.is_file():
        sys.exit(f"stub_types.py: {path}: expected the stub file scripts/stubs wrote")
    text = retype(path.read_text())
    if to_stdout:
        sys.stdout.write(text)
    else:
        path.write_text(text)
