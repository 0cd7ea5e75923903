"""Scenario files: one capture experiment in TOML, validated before any work is done.

A scenario names the arm, the camera and its noise, the target, the start configuration,
the tolerance box, the LQG weights, the planner, the PBVS baseline, the Monte Carlo runs,
the seed and the output folder. Units are in the key names (``_deg``, ``_mm``, ``_m``,
``_rad``, ``_s``); :class:`Scenario` holds everything in SI (m, rad, s).

Every problem with a file is a :class:`ScenarioError` whose message names the file, the
dotted key and what was expected, e.g.::

    paper.toml: motion.tau: unknown key (did you mean 'motion.tau_s'?)

The paper's scenario ships inside the package: :func:`load_default`.
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "SCHEMA",
    "Scenario",
    "ScenarioError",
    "default_path",
    "load",
    "load_default",
    "loads",
    "rpy_to_matrix",
    "shipped",
    "transform",
]

_DATA = Path(__file__).resolve().parent / "data" / "scenarios"


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the key."""


# --------------------------------------------------------------------------------------
# The schema: every key, its type, its size and its range. Also the source of the README's
# table (see `schema_markdown`).


@dataclass(frozen=True)
class Key:
    """One key of the schema."""

    kind: str                   # "str", "int", "float", "bool", "vec"
    doc: str
    default: Any = None         # None: optional without a value; REQUIRED: must be given
    length: int | str | None = None   # vectors: a number or "dof"
    min: float | None = None    # inclusive lower bound (each element for vectors)
    max: float | None = None    # inclusive upper bound
    positive: bool = False      # strictly > 0 (each element)
    choices: tuple[str, ...] | None = None


REQUIRED = object()

SCHEMA: dict[str, dict[str, Key]] = {
    "scenario": {
        "name": Key("str", "short name, used in reports", "scenario"),
        "description": Key("str", "one line on what the scenario is", ""),
        "seed": Key("int", "seed of every random choice (planner, Monte Carlo)", 0, min=0, max=2**63 - 1),
    },
    "robot": {
        "model": Key("str", "a shipped model name (`vsplan models`); or give `urdf`"),
        "urdf": Key("str", "path of a URDF file, relative to the scenario file; with base_link and tip_link"),
        "base_link": Key("str", "URDF: the link the chain starts from"),
        "tip_link": Key("str", "URDF: the link the chain ends at (the flange)"),
        "tool_xyz_m": Key("vec", "tool point offset after the flange, m", [0.0, 0.0, 0.0], length=3),
        "tool_rpy_deg": Key("vec", "tool frame rotation after the flange (roll, pitch, yaw), deg",
                            [0.0, 0.0, 0.0], length=3),
    },
    "camera": {
        "hand_eye_xyz_m": Key("vec", "eTc translation: tool frame -> camera, m", REQUIRED, length=3),
        "hand_eye_rpy_deg": Key("vec", "eTc rotation (roll, pitch, yaw), deg", [0.0, 0.0, 0.0], length=3),
        "k_xy": Key("float", "x, y position noise std per metre of viewing distance (m/m)", 0.005, min=0.0),
        "k_z": Key("float", "z (depth) noise std per metre of viewing distance (m/m)", 0.008, min=0.0),
        "k_rxy": Key("float", "x, y rotation noise std per rad^2 of viewing angle (rad/rad^2)", 0.035, min=0.0),
        "k_rz": Key("float", "z rotation noise std per rad^2 of viewing angle (rad/rad^2)", 0.042, min=0.0),
        "floor_t_m": Key("float", "floor added to the position noise stds, m", 1e-4, positive=True),
        "floor_r_rad": Key("float", "floor added to the rotation noise stds, rad", 1e-4, positive=True),
    },
    "target": {
        "goal_deg": Key("vec", "capture configuration: the target pose bTo is fk(goal); or give xyz_m",
                        length="dof"),
        "xyz_m": Key("vec", "target position in the base frame, m (instead of goal_deg)", length=3),
        "rpy_deg": Key("vec", "target orientation (roll, pitch, yaw) with xyz_m, deg (default 0)", length=3),
    },
    "start": {
        "q_deg": Key("vec", "start configuration, deg (the target must be in view)", REQUIRED, length="dof"),
    },
    "motion": {
        "tau_s": Key("float", "control period, s", 0.05, positive=True, max=10.0),
        "joint_noise_std_deg": Key("vec", "std of one period's joint position error, deg", REQUIRED,
                                   length="dof", min=0.0),
        "max_joint_speed_deg_s": Key("vec", "joint speed limits for time-parameterising paths, deg/s",
                                     length="dof", positive=True),
        "max_joint_accel_deg_s2": Key("vec", "joint acceleration limits for time-parameterising paths, deg/s^2",
                                      length="dof", positive=True),
    },
    "tolerance": {
        "half_width_mm": Key("vec", "half widths of the box around the target position (base axes), mm",
                             [2.5, 2.5, 2.5], length=3, positive=True),
    },
    "lqg": {
        "alpha": Key("float", "LQR state weight, C = alpha I", 1.0, positive=True),
        "beta": Key("float", "LQR input weight, D = beta I", 1.0, positive=True),
        "p0_std_deg": Key("vec", "initial estimate stds, P0 = diag(std^2), deg (default: joint noise)",
                          length="dof", positive=True),
    },
    "planner": {
        "planner": Key("str", "OMPL planner", "rrtconnect", choices=("rrtconnect", "rrt", "rrtstar", "lazyrrt", "est", "biest")),
        "candidates": Key("int", "number of candidate trajectories", 32, min=1, max=10000),
        "method": Key("str", "probability used to rank candidates", "exact", choices=("exact", "truncation")),
        "goal": Key("str", "goal configurations: 'ik' (inverse kinematics of bTo) or 'goal_deg'", "ik",
                    choices=("ik", "goal_deg")),
    },
    "pbvs": {
        "gain": Key("float", "PBVS gain lambda, 1/s", 0.5, positive=True),
        "steps": Key("int", "PBVS control periods", 200, min=1, max=1_000_000),
    },
    "montecarlo": {
        "runs": Key("int", "closed-loop Monte Carlo runs (0: none)", 2000, min=0, max=10_000_000),
        "traces": Key("int", "simulated traces kept for the figures", 30, min=0, max=10_000),
        "threads": Key("int", "worker threads (0: all cores)", 0, min=0, max=1024),
    },
    "output": {
        "folder": Key("str", "output folder, relative to the current directory", "vsplan-output"),
    },
}


def schema_markdown() -> str:
    """The schema as a Markdown table (the README's scenario format)."""
    lines = ["| key | type | default | meaning |", "| --- | --- | --- | --- |"]
    for sec, keys in SCHEMA.items():
        for name, k in keys.items():
            kind = k.kind if k.kind != "vec" else f"{k.length} numbers"
            if k.choices:
                kind = " \\| ".join(f'"{c}"' for c in k.choices)
            if k.default is REQUIRED:
                d = "required"
            elif k.default is None:
                d = "-"
            else:
                d = _toml_value(k.default)
            lines.append(f"| `{sec}.{name}` | {kind} | {d} | {k.doc} |")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------
# Geometry helpers


def rpy_to_matrix(rpy: Any) -> np.ndarray:
    """Rotation (3, 3) from roll, pitch, yaw (rad) about fixed x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def transform(xyz: Any, rpy: Any = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Homogeneous transform (4, 4) from a translation (m) and roll, pitch, yaw (rad)."""
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(rpy)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


# --------------------------------------------------------------------------------------
# The scenario


@dataclass
class Scenario:
    """A validated scenario, in SI units (m, rad, s). Build engine objects with
    :meth:`robot`, :meth:`camera`, :meth:`model` and :meth:`box`."""

    name: str
    description: str
    seed: int
    robot_model: str | None            # shipped model name, or None for a URDF
    urdf: Path | None
    base_link: str | None
    tip_link: str | None
    tool: np.ndarray                   # (4, 4) flange -> tool
    hand_eye: np.ndarray               # (4, 4) eTc, tool frame -> camera
    camera_noise: dict[str, float]     # CameraNoise keyword arguments
    target: np.ndarray                 # (4, 4) bTo
    q_goal: np.ndarray | None          # (dof,) rad, when the target came from goal_deg
    q_start: np.ndarray                # (dof,) rad
    tau: float                         # s
    joint_noise_std: np.ndarray        # (dof,) rad
    max_joint_speed: np.ndarray | None  # (dof,) rad/s
    max_joint_accel: np.ndarray | None  # (dof,) rad/s^2
    box_center: np.ndarray             # (3,) m, the target position
    box_half_width: np.ndarray         # (3,) m
    alpha: float
    beta: float
    P0: np.ndarray                     # (dof, dof) rad^2
    planner: str
    candidates: int
    method: str
    goal: str
    pbvs_gain: float                   # 1/s
    pbvs_steps: int
    runs: int
    traces: int
    threads: int
    output: Path                       # relative to the current directory unless absolute
    source: str = "<scenario>"         # the file it came from, for messages
    raw: dict = field(default_factory=dict, repr=False)   # the validated table, file units

    # -- builders -----------------------------------------------------------------------

    @property
    def dof(self) -> int:
        return int(self.q_start.size)

    def robot(self):
        """The arm (vsplan.Robot) with the tool applied."""
        return _build_robot(self.raw, self.source, self._base_dir())

    def camera(self):
        """The eye-in-hand camera (vsplan.EyeInHandCamera)."""
        import vsplan

        _require(vsplan, "CameraNoise", "EyeInHandCamera")
        return vsplan.EyeInHandCamera(self.hand_eye, vsplan.CameraNoise(**self.camera_noise))

    def model(self, robot=None):
        """The capture model (vsplan.Model): robot, camera, target, joint noise, tau."""
        import vsplan

        _require(vsplan, "Model")
        return vsplan.Model(robot if robot is not None else self.robot(), self.camera(), self.target,
                            self.joint_noise_std, self.tau)

    def box(self):
        """The tolerance box (vsplan.ToleranceBox) around the target position."""
        import vsplan

        _require(vsplan, "ToleranceBox")
        return vsplan.ToleranceBox(self.box_center, self.box_half_width)

    # -- changes and saving ---------------------------------------------------------------

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with keys changed, given as ``section__key=value`` in file units, e.g.
        ``replace(scenario__seed=3, montecarlo__runs=100)``; validated like a file."""
        raw = copy.deepcopy(self.raw)
        for k, v in changes.items():
            if "__" not in k:
                raise ScenarioError(f"{self.source}: {k}: expected section__key, e.g. montecarlo__runs")
            sec, key = k.split("__", 1)
            if v is None:
                raw.get(sec, {}).pop(key, None)
            else:
                raw.setdefault(sec, {})[key] = v
        return _from_table(raw, self.source, self._base_dir())

    def to_toml(self) -> str:
        """The scenario as TOML, every key written out (defaults included), file units.
        A URDF path is written absolute so that the file stands on its own."""
        raw = copy.deepcopy(self.raw)
        if "urdf" in raw.get("robot", {}):
            raw["robot"]["urdf"] = str((self._base_dir() / raw["robot"]["urdf"]).resolve())
        out = [f"# vsplan scenario '{self.name}' (written by vsplan; units in the key names)"]
        for sec in SCHEMA:
            table = raw.get(sec, {})
            if not table:
                continue
            out.append(f"\n[{sec}]")
            for key in SCHEMA[sec]:
                if key in table:
                    out.append(f"{key} = {_toml_value(table[key])}")
        return "\n".join(out) + "\n"

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_toml` to ``path``; returns the path."""
        path = Path(path)
        path.write_text(self.to_toml(), encoding="utf-8")
        return path

    def summary(self) -> dict:
        """The scenario's numbers for a JSON report (SI units)."""
        return {
            "name": self.name,
            "source": self.source,
            "robot": self.robot_model or str(self.urdf),
            "dof": self.dof,
            "seed": self.seed,
            "tau_s": self.tau,
            "q_start_rad": self.q_start.tolist(),
            "q_goal_rad": None if self.q_goal is None else self.q_goal.tolist(),
            "target": self.target.tolist(),
            "hand_eye": self.hand_eye.tolist(),
            "joint_noise_std_rad": self.joint_noise_std.tolist(),
            "camera_noise": dict(self.camera_noise),
            "box_center_m": self.box_center.tolist(),
            "box_half_width_m": self.box_half_width.tolist(),
            "alpha": self.alpha,
            "beta": self.beta,
            "planner": self.planner,
            "candidates": self.candidates,
            "method": self.method,
            "goal": self.goal,
            "pbvs_gain": self.pbvs_gain,
            "pbvs_steps": self.pbvs_steps,
            "runs": self.runs,
        }

    def _base_dir(self) -> Path:
        p = Path(self.source)
        return p.parent if p.suffix == ".toml" else Path.cwd()


# --------------------------------------------------------------------------------------
# Loading


def default_path() -> Path:
    """Path of the shipped paper scenario."""
    return _DATA / "paper.toml"


def shipped() -> list[str]:
    """Names of the scenarios shipped in the package."""
    return sorted(p.stem for p in _DATA.glob("*.toml"))


def load_default() -> Scenario:
    """The paper's capture experiment (METHOD.md s.8), shipped in the package."""
    return load(default_path())


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario file; a shipped scenario may be given by name ("paper")."""
    p = Path(path)
    if not p.exists() and p.suffix == "" and (_DATA / f"{p.name}.toml").is_file():
        p = _DATA / f"{p.name}.toml"
    if not p.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: cannot read: {e}") from None
    return loads(text, source=str(path), base_dir=p.resolve().parent)


def loads(text: str, source: str = "<string>", base_dir: str | Path | None = None) -> Scenario:
    """A scenario from TOML text; ``source`` names it in messages, ``base_dir`` anchors
    a relative URDF path (default: the current directory)."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{source}: not valid TOML: {e}") from None
    return _from_table(table, source, Path(base_dir) if base_dir is not None else Path.cwd())


def _from_table(table: dict, source: str, base_dir: Path) -> Scenario:
    raw = _check_keys_and_types(table, source)
    robot = _build_robot(raw, source, base_dir)
    dof = robot.dof
    _check_lengths(raw, source, dof)

    def get(sec: str, key: str) -> Any:
        return raw[sec].get(key)

    rad = np.radians
    q_start = rad(np.asarray(get("start", "q_deg"), dtype=float))
    _check_limits(robot, q_start, source, "start.q_deg")

    tg = raw["target"]
    if ("goal_deg" in tg) == ("xyz_m" in tg):
        raise ScenarioError(f"{source}: target: expected exactly one of target.goal_deg (a capture "
                            f"configuration) or target.xyz_m (a pose), got "
                            f"{'both' if 'goal_deg' in tg else 'neither'}")
    if "rpy_deg" in tg and "goal_deg" in tg:
        raise ScenarioError(f"{source}: target.rpy_deg: goes with target.xyz_m, not with target.goal_deg")
    q_goal = None
    if "goal_deg" in tg:
        q_goal = rad(np.asarray(tg["goal_deg"], dtype=float))
        _check_limits(robot, q_goal, source, "target.goal_deg")
        target = np.asarray(robot.fk(q_goal), dtype=float)
    else:
        target = transform(tg["xyz_m"], rad(tg.get("rpy_deg", [0.0, 0.0, 0.0])))
    if raw["planner"]["goal"] == "goal_deg" and q_goal is None:
        raise ScenarioError(f"{source}: planner.goal: 'goal_deg' needs target.goal_deg, which is not given")

    cam = raw["camera"]
    hand_eye = transform(cam["hand_eye_xyz_m"], rad(cam["hand_eye_rpy_deg"]))
    # The target in front of the camera at the start and at the capture pose: the engine's
    # check, the same verdict as the C reader's.
    for key, q in (("start.q_deg", q_start), ("target", None)):
        bTe = target if q is None else np.asarray(robot.fk(q))
        where = "at the start configuration" if q is not None else "at the capture pose"
        try:
            from vsplan import _core

            _core.check_target_in_view(hand_eye, bTe, target, where)
        except ValueError as e:
            raise ScenarioError(f"{source}: {key}: {e}; check camera.hand_eye_xyz_m / hand_eye_rpy_deg") from None

    mo = raw["motion"]
    noise = rad(np.asarray(mo["joint_noise_std_deg"], dtype=float))
    p0 = raw["lqg"].get("p0_std_deg")
    P0 = np.diag(rad(np.asarray(p0, dtype=float)) ** 2) if p0 is not None else np.diag(noise**2)
    if p0 is None and not np.all(noise > 0):
        raise ScenarioError(f"{source}: lqg.p0_std_deg: needed (all > 0) when some of "
                            "motion.joint_noise_std_deg are 0, since P0 defaults to the joint noise")
    speed = mo.get("max_joint_speed_deg_s")
    accel = mo.get("max_joint_accel_deg_s2")
    tool = _tool(raw)
    return Scenario(
        name=raw["scenario"]["name"],
        description=raw["scenario"]["description"],
        seed=int(raw["scenario"]["seed"]),
        robot_model=raw["robot"].get("model"),
        urdf=(base_dir / raw["robot"]["urdf"]).resolve() if "urdf" in raw["robot"] else None,
        base_link=raw["robot"].get("base_link"),
        tip_link=raw["robot"].get("tip_link"),
        tool=tool,
        hand_eye=hand_eye,
        camera_noise={"k_xy": float(cam["k_xy"]), "k_z": float(cam["k_z"]), "k_rxy": float(cam["k_rxy"]),
                      "k_rz": float(cam["k_rz"]), "floor_t": float(cam["floor_t_m"]),
                      "floor_r": float(cam["floor_r_rad"])},
        target=target,
        q_goal=q_goal,
        q_start=q_start,
        tau=float(mo["tau_s"]),
        joint_noise_std=noise,
        max_joint_speed=None if speed is None else rad(np.asarray(speed, dtype=float)),
        max_joint_accel=None if accel is None else rad(np.asarray(accel, dtype=float)),
        box_center=target[:3, 3].copy(),
        box_half_width=np.asarray(raw["tolerance"]["half_width_mm"], dtype=float) * 1e-3,
        alpha=float(raw["lqg"]["alpha"]),
        beta=float(raw["lqg"]["beta"]),
        P0=P0,
        planner=raw["planner"]["planner"],
        candidates=int(raw["planner"]["candidates"]),
        method=raw["planner"]["method"],
        goal=raw["planner"]["goal"],
        pbvs_gain=float(raw["pbvs"]["gain"]),
        pbvs_steps=int(raw["pbvs"]["steps"]),
        runs=int(raw["montecarlo"]["runs"]),
        traces=int(raw["montecarlo"]["traces"]),
        threads=int(raw["montecarlo"]["threads"]),
        output=Path(raw["output"]["folder"]),
        source=source,
        raw=raw,
    )


def _all_keys() -> list[str]:
    return [f"{s}.{k}" for s, keys in SCHEMA.items() for k in keys]


def _suggest(name: str, options: list[str]) -> str:
    m = difflib.get_close_matches(name, options, n=1, cutoff=0.5)
    return f" (did you mean '{m[0]}'?)" if m else ""


def _describe(v: Any) -> str:
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    return f"{type(v).__name__} {v!r}"


def _check_keys_and_types(table: dict, source: str) -> dict:
    """Unknown keys, types and ranges; returns the table with defaults filled in."""
    for sec, val in table.items():
        if sec not in SCHEMA:
            if not isinstance(val, dict):
                # A key at the top level: perhaps it belongs in a section.
                homes = [f"{s}.{sec}" for s, keys in SCHEMA.items() if sec in keys]
                hint = f" (did you mean '{homes[0]}'?)" if homes else _suggest(sec, _all_keys())
                raise ScenarioError(f"{source}: {sec}: unknown key at the top level{hint}")
            raise ScenarioError(f"{source}: [{sec}]: unknown section{_suggest(sec, list(SCHEMA))}; "
                                f"sections: {', '.join(SCHEMA)}")
        if not isinstance(val, dict):
            raise ScenarioError(f"{source}: {sec}: expected a table [{sec}], got {_describe(val)}")
        for key in val:
            if key not in SCHEMA[sec]:
                dotted = f"{sec}.{key}"
                local = [f"{sec}.{k}" for k in SCHEMA[sec]]
                # The same key in another section is the likeliest slip, then a near spelling.
                elsewhere = [f"{s}.{key}" for s, keys in SCHEMA.items() if key in keys]
                hint = (f" (did you mean '{elsewhere[0]}'?)" if elsewhere else
                        _suggest(dotted, local) or _suggest(dotted, _all_keys()))
                raise ScenarioError(f"{source}: {dotted}: unknown key{hint}; keys of [{sec}]: "
                                    f"{', '.join(SCHEMA[sec])}")
    raw: dict[str, dict] = {}
    for sec, keys in SCHEMA.items():
        given = table.get(sec, {})
        out: dict[str, Any] = {}
        for key, spec in keys.items():
            dotted = f"{sec}.{key}"
            if key in given:
                out[key] = _check_value(given[key], spec, dotted, source)
            elif spec.default is REQUIRED:
                raise ScenarioError(f"{source}: {dotted}: missing; expected {_expected(spec)} ({spec.doc})")
            elif spec.default is not None:
                out[key] = copy.deepcopy(spec.default)
        raw[sec] = out
    return raw


def _expected(spec: Key, length: int | None = None) -> str:
    if spec.kind == "vec":
        n = length if length is not None else spec.length
        n_txt = "dof" if n == "dof" else str(n)
        what = f"a list of {n_txt} numbers"
    else:
        what = {"str": "a string", "int": "an integer", "float": "a number", "bool": "true or false"}[spec.kind]
    if spec.choices:
        what = "one of " + ", ".join(repr(c) for c in spec.choices)
    rng = []
    if spec.positive:
        rng.append("> 0")
    if spec.min is not None:
        rng.append(f">= {spec.min:g}")
    if spec.max is not None:
        rng.append(f"<= {spec.max:g}")
    if rng:
        what += (" each" if spec.kind == "vec" else "") + " " + " and ".join(rng)
    return what


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_value(v: Any, spec: Key, dotted: str, source: str) -> Any:
    def fail(got: str | None = None) -> None:
        raise ScenarioError(f"{source}: {dotted}: expected {_expected(spec)}, got {got or _describe(v)}")

    if spec.kind == "str":
        if not isinstance(v, str):
            fail()
        if spec.choices and v not in spec.choices:
            raise ScenarioError(f"{source}: {dotted}: expected {_expected(spec)}, got {v!r}"
                                f"{_suggest(v, list(spec.choices))}")
        return v
    if spec.kind == "bool":
        if not isinstance(v, bool):
            fail()
        return v
    if spec.kind == "int":
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        if not isinstance(v, int) or isinstance(v, bool):
            fail()
        _check_range(float(v), spec, dotted, source, v)
        return v
    if spec.kind == "float":
        if not _is_number(v):
            fail()
        if not math.isfinite(float(v)):
            fail(f"{v!r} (not finite)")
        _check_range(float(v), spec, dotted, source, v)
        return float(v)
    if spec.kind == "vec":
        if not isinstance(v, list):
            fail()
        for i, e in enumerate(v):
            if not _is_number(e):
                raise ScenarioError(f"{source}: {dotted}[{i}]: expected a number, got {_describe(e)}")
            if not math.isfinite(float(e)):
                raise ScenarioError(f"{source}: {dotted}[{i}]: expected a finite number, got {e!r}")
        if isinstance(spec.length, int) and len(v) != spec.length:
            fail(f"a list of {len(v)}")
        for i, e in enumerate(v):
            _check_range(float(e), spec, f"{dotted}[{i}]", source, e)
        return [float(e) for e in v]
    raise AssertionError(spec.kind)


def _check_range(x: float, spec: Key, dotted: str, source: str, shown: Any) -> None:
    bad = (spec.positive and not x > 0) or (spec.min is not None and x < spec.min) or \
          (spec.max is not None and x > spec.max)
    if bad:
        what = _expected(spec).replace(" each", "")
        if spec.kind == "vec":
            what = "a number " + what.split(" numbers ", 1)[-1] if " numbers " in what else what
        raise ScenarioError(f"{source}: {dotted}: out of range: expected {what}, got {shown!r}")


def _check_lengths(raw: dict, source: str, dof: int) -> None:
    for sec, keys in SCHEMA.items():
        for key, spec in keys.items():
            if spec.length == "dof" and key in raw[sec] and len(raw[sec][key]) != dof:
                n = len(raw[sec][key])
                raise ScenarioError(f"{source}: {sec}.{key}: expected a list of {dof} numbers (one per joint "
                                    f"of the {dof}-DOF arm), got a list of {n}")


def _check_limits(robot: Any, q: np.ndarray, source: str, dotted: str) -> None:
    lim = np.asarray(robot.joint_limits)
    for i in range(q.size):
        if not (lim[i, 0] - 1e-9 <= q[i] <= lim[i, 1] + 1e-9):
            raise ScenarioError(
                f"{source}: {dotted}[{i}]: out of range: expected joint {i + 1} within its limits "
                f"[{math.degrees(lim[i, 0]):.2f}, {math.degrees(lim[i, 1]):.2f}] deg, "
                f"got {math.degrees(q[i]):.2f} deg")


def _tool(raw: dict) -> np.ndarray:
    r = raw["robot"]
    return transform(r["tool_xyz_m"], np.radians(r["tool_rpy_deg"]))


def _build_robot(raw: dict, source: str, base_dir: Path):
    from vsplan import models

    r = raw["robot"]
    has_model, has_urdf = "model" in r, "urdf" in r
    if has_model == has_urdf:
        raise ScenarioError(f"{source}: robot: expected exactly one of robot.model (a shipped model: "
                            f"{', '.join(models.names())}) or robot.urdf (a file), got "
                            f"{'both' if has_model else 'neither'}")
    tool = _tool(raw)
    if has_model:
        if "base_link" in r or "tip_link" in r:
            raise ScenarioError(f"{source}: robot.{'base_link' if 'base_link' in r else 'tip_link'}: "
                                "goes with robot.urdf, not with robot.model")
        name = r["model"]
        if name not in models.names():
            raise ScenarioError(f"{source}: robot.model: expected a shipped model "
                                f"({', '.join(models.names())}), got {name!r}"
                                f"{_suggest(name, models.names())}")
        robot = models.load(name)
        return robot.with_tool(np.asarray(robot.tool) @ tool)
    for k in ("base_link", "tip_link"):
        if k not in r:
            raise ScenarioError(f"{source}: robot.{k}: missing; expected a link name of the URDF (with robot.urdf)")
    path = (base_dir / r["urdf"]).resolve()
    if not path.is_file():
        raise ScenarioError(f"{source}: robot.urdf: no such file {str(path)!r}")
    from vsplan import Robot

    try:
        return Robot.from_urdf(str(path), r["base_link"], r["tip_link"], tool)
    except ValueError as e:
        raise ScenarioError(f"{source}: robot.urdf: {e}") from None


def _require(module: Any, *names: str) -> None:
    missing = [n for n in names if not hasattr(module, n)]
    if missing:
        raise RuntimeError(f"this vsplan build lacks {', '.join(missing)} (engine not built with it)")


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf") if not math.isnan(v) else "nan"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(e) for e in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")
