"""Scenario files: one capture experiment in TOML, validated before any work is done.

A scenario names the arm, the camera and its noise, the target, the start configuration,
the tolerance box, the LQG weights, the planner, the PBVS baseline, the Monte Carlo runs,
the seed and the output folder. Units are in the key names (``_deg``, ``_mm``, ``_m``,
``_rad``, ``_s``); :class:`Scenario` holds everything in SI (m, rad, s).

The keys, their types, lengths, ranges and defaults are written once, in the schema file
``data/scenario_schema.toml`` (its header says how to add a key). The file is read and checked
by the engine's one scenario reader (``cpp/src/scenario_file.cpp``), the same code the C
interface runs, so both give the same verdict on the same file. Every problem is a
:class:`ScenarioError` whose message names the file, the line and the dotted key, e.g.::

    paper.toml:42: motion.tau: unknown key (did you mean 'motion.tau_s'?)

The paper's scenario ships inside the package: :func:`load_default`.
"""

from __future__ import annotations

import copy
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vsplan import _core, files, models, urdf
from vsplan.toml_edit import toml_key, toml_value

__all__ = [
    "SCHEMA",
    "MapSettings",
    "OptimizeSettings",
    "Scenario",
    "ScenarioError",
    "default_path",
    "load",
    "load_default",
    "loads",
    "resolve",
    "rpy_to_matrix",
    "shipped",
    "transform",
]

_DATA = Path(__file__).resolve().parent / "data" / "scenarios"


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the key."""


# --------------------------------------------------------------------------------------
# The schema (data/scenario_schema.toml), for docs/scenario_keys.md and for writing files back.

SCHEMA_PATH = Path(__file__).resolve().parent / "data" / "scenario_schema.toml"


@dataclass(frozen=True)
class Key:
    """One key of the schema (see the schema file's header for the fields)."""

    kind: str                   # "str", "int", "float", "bool", "vec", "matrix", "table"
    doc: str
    default: Any = None         # None: no default (optional, or required)
    required: bool = False
    length: int | str | None = None   # vectors: a number or "dof"
    columns: int | None = None        # matrices: numbers per row
    min_rows: int | None = None
    min: float | None = None    # inclusive lower bound (each element for vectors)
    max: float | None = None    # inclusive upper bound
    positive: bool = False      # strictly > 0 (each element)
    choices: tuple[str, ...] | None = None
    nonempty: bool = False
    engine_default: str | None = None   # where the engine's default lives, when the file gives none


def _read_schema(path: Path = SCHEMA_PATH) -> dict[str, dict[str, Key]]:
    with path.open("rb") as f:
        doc = tomllib.load(f)
    out: dict[str, dict[str, Key]] = {}
    for e in doc["key"]:
        e = dict(e)
        sec, name = e.pop("key").split(".")
        kind = e.pop("type")
        if "choices" in e:
            e["choices"] = tuple(e["choices"])
        out.setdefault(sec, {})[name] = Key(kind, **e)
    return out


SCHEMA: dict[str, dict[str, Key]] = _read_schema()


def rpy_to_matrix(rpy: Any) -> np.ndarray:
    """Rotation (3, 3) from roll, pitch, yaw (rad) about fixed x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return np.asarray(_core.rpy_to_matrix(np.asarray(rpy, dtype=float)))


def transform(xyz: Any, rpy: Any = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Homogeneous transform (4, 4) from a translation (m) and roll, pitch, yaw (rad)."""
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(rpy)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


# --------------------------------------------------------------------------------------
# The scenario


@dataclass(frozen=True)
class OptimizeSettings:
    """The scenario's ``[optimize]`` section (docs/method.md s.16), read from the filled table."""

    candidates: int                 # the plan's most likely candidates optimised from
    max_evaluations: int            # per start
    max_seconds: float | None       # per start; None: no limit (the file's 0)


@dataclass(frozen=True)
class MapSettings:
    """The scenario's ``[map]`` section's settings (docs/method.md s.17), read from the filled
    table; the region itself (lower_mm, upper_mm, counts, step_mm, positions_mm, facing_point_mm)
    is read by vsplan.mapping.grid_targets, which checks how those keys go together."""

    candidates: int                 # planned per target
    max_targets: int                # grid targets allowed without force
    orientation: str                # "fixed" or "facing"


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
    gate_probability: float        # the tracker's gate (lqg.gate_probability)
    abort_deviation: float         # rad (lqg.abort_deviation_deg)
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
    table: Any = field(default=None, repr=False)          # the engine's validated table (_core.ScenarioTable)
    camera_model: str = "paper"                           # camera.model: "paper" or "points"
    engine_camera: Any = field(default=None, repr=False)  # the engine's camera built from the file
    require_visible_s: float = 0.0                        # s, planner.require_visible_s (0: off)
    limit_fraction: float = 0.0                           # planner.limit_fraction (0: automatic; s.19)
    check_runs: int = 2000                                # planner.check_runs (0: no closed-loop check)
    box_half_angle: np.ndarray | None = None              # (3,) rad, tolerance.half_angle_deg (None: position only)
    box_orientation: np.ndarray = field(default_factory=lambda: np.eye(3))  # (3, 3) axes of the rotation error
    # An uncertain target (docs/method.md s.12): the prior's stds [m, m, m, rad, rad, rad] (zeros:
    # known), and the simulated true target's offset d (6,) or None (drawn from the prior each run).
    target_prior_std: np.ndarray = field(default_factory=lambda: np.zeros(6))
    target_offset: np.ndarray | None = None
    # The actuator (docs/method.md s.20): vsplan.Actuator (motion.actuator, servo_time_constant_s;
    # None: the integrator), and planner.hold_s (None: from the actuator).
    actuator: Any = None
    hold_s: float | None = None
    # Whether a .xacro robot.urdf is expanded with the full xacro language (robot.trust_xacro, or
    # load(trust_xacro=True), or the CLI's --trust-xacro); else safely (docs/security.md).
    trust_xacro: bool = False

    # -- builders -----------------------------------------------------------------------

    @property
    def dof(self) -> int:
        return int(self.q_start.size)

    def robot(self):
        """The arm (vsplan.Robot) with the tool applied."""
        return _build_robot(self.table, self._base_dir(), self.trust_xacro)

    def camera(self):
        """The camera: vsplan.EyeInHandCamera (camera.model = "paper") or vsplan.PointCamera
        (camera.model = "points")."""
        if self.camera_model == "points":
            return self.engine_camera
        return _core.EyeInHandCamera(self.hand_eye, _core.CameraNoise(**self.camera_noise))

    def model(self, *, robot=None):
        """The capture model (vsplan.Model): robot, camera, target, joint noise, tau."""
        prior = self.target_prior_std if self.has_target_prior else None
        return _core.Model(robot if robot is not None else self.robot(), self.camera(), self.target,
                            self.joint_noise_std, self.tau, target_prior_std=prior, actuator=self.actuator)

    @property
    def actuator_kind(self) -> str:
        """motion.actuator: "integrator", "position_servo" or "velocity_lag" (docs/method.md s.20)."""
        return "integrator" if self.actuator is None else str(self.actuator.kind)

    @property
    def has_target_prior(self) -> bool:
        """Whether the target is uncertain ([target] prior_std_mm / prior_std_deg > 0)."""
        return bool(np.any(self.target_prior_std > 0))

    def target_offset_transform(self) -> np.ndarray | None:
        """T(d) (4, 4) of [target] offset_mm / offset_deg: the simulated true target is
        target @ T(d); None when not given (the Monte Carlo then draws it from the prior)."""
        if self.target_offset is None:
            return None
        return np.asarray(_core.target_offset_transform(self.target_offset))

    def box(self):
        """The tolerance box (vsplan.ToleranceBox) around the target position; with the rotation-error
        limits tolerance.half_angle_deg about tolerance.angle_frame's axes when given (docs/method.md s.11)."""
        if self.box_half_angle is None:
            return _core.ToleranceBox(self.box_center, self.box_half_width)
        return _core.ToleranceBox(self.box_center, self.box_half_width, half_angle=self.box_half_angle,
                                   orientation=self.box_orientation)

    @property
    def optimize_settings(self) -> OptimizeSettings:
        """[optimize] as typed settings (the schema's defaults filled in)."""
        o = self.raw["optimize"]
        seconds = float(o["max_seconds"])
        return OptimizeSettings(int(o["candidates"]), int(o["max_evaluations"]), seconds if seconds > 0 else None)

    @property
    def map_settings(self) -> MapSettings:
        """[map]'s settings as typed settings (the schema's defaults filled in)."""
        m = self.raw["map"]
        return MapSettings(int(m["candidates"]), int(m["max_targets"]), str(m["orientation"]))

    def motion_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(max_joint_speed, max_joint_accel), (dof,) rad/s and rad/s^2: the scenario's, or the
        engine's defaults where it gives none; what trajectories are checked against and the
        tracker clips its command to."""
        default_speed, default_accel = _core.default_motion_limits(self.dof)
        speed = self.max_joint_speed if self.max_joint_speed is not None else np.asarray(default_speed)
        accel = self.max_joint_accel if self.max_joint_accel is not None else np.asarray(default_accel)
        return speed, accel

    def tracker_settings(self, *, check_limits: bool = True):
        """The scenario's tracker (vsplan.TrackerSettings): its LQR weights, P0, gate and abort, and
        the arm's limits; the controller, the Monte Carlo, the plan's check and the reports use it."""
        speed, accel = self.motion_limits()
        return _core.TrackerSettings(alpha=self.alpha, beta=self.beta, P0=self.P0,
                                     gate_probability=self.gate_probability, abort_deviation=self.abort_deviation,
                                     max_joint_speed=speed, max_joint_accel=accel, check_limits=bool(check_limits))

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
        try:
            text = _dump(raw)
        except TypeError as e:
            raise ScenarioError(f"{self.source}: {e}") from None
        return _from_table(_engine(_core.read_scenario_table, text, self.source, False), self._base_dir(),
                           self.trust_xacro or None)

    def to_toml(self) -> str:
        """The scenario as TOML, every key written out (defaults included), file units.
        A URDF path is written absolute so that the file stands on its own."""
        raw = copy.deepcopy(self.raw)
        if "urdf" in raw.get("robot", {}):
            raw["robot"]["urdf"] = str((self._base_dir() / raw["robot"]["urdf"]).resolve())
        head = f"# vsplan scenario {toml_value(self.name)} (written by vsplan; units in the key names)\n"
        return head + _dump(raw)

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_toml` to ``path``; returns the path."""
        return files.write_atomic(path, self.to_toml())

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
            "actuator": self.actuator_kind,
            "servo_time_constant_s": (None if self.actuator is None or not self.actuator.lagged
                                      else list(map(float, self.actuator.time_constant_s))),
            "hold_s": self.hold_s,
            # the file's names (camera.k_xy, ..., camera.floor_t_m, camera.floor_r_rad), SI units
            "camera_noise": {_NOISE_NAMES.get(k, k): v for k, v in self.camera_noise.items()},
            "box_center_m": self.box_center.tolist(),
            "box_half_width_m": self.box_half_width.tolist(),
            "box_half_angle_rad": None if self.box_half_angle is None else self.box_half_angle.tolist(),
            "target_prior_std": self.target_prior_std.tolist(),
            "target_offset": None if self.target_offset is None else self.target_offset.tolist(),
            "alpha": self.alpha,
            "beta": self.beta,
            "gate_probability": self.gate_probability,
            "abort_deviation_rad": self.abort_deviation,
            "planner": self.planner,
            "candidates": self.candidates,
            "method": self.method,
            "goal": self.goal,
            "require_visible_s": self.require_visible_s,
            "limit_fraction": self.limit_fraction,
            "check_runs": self.check_runs,
            "pbvs_gain": self.pbvs_gain,
            "pbvs_steps": self.pbvs_steps,
            "runs": self.runs,
        }

    def _base_dir(self) -> Path:
        p = Path(self.source)
        return p.parent if p.suffix == ".toml" else Path.cwd()


# The JSON names of the CameraNoise fields (the scenario file's keys, units in the names).
_NOISE_NAMES = {"floor_t": "floor_t_m", "floor_r": "floor_r_rad"}


# --------------------------------------------------------------------------------------
# Loading


def default_path() -> Path:
    """Path of the shipped paper scenario."""
    return _DATA / "paper.toml"


def shipped() -> list[str]:
    """Names of the scenarios shipped in the package."""
    return sorted(p.stem for p in _DATA.glob("*.toml"))


def shipped_path(name: str) -> Path:
    """The file of the shipped scenario ``name`` (one of :func:`shipped`)."""
    if name not in shipped():
        raise ValueError(f"scenario: expected a shipped scenario ({', '.join(shipped())}), got {name!r}")
    return _DATA / f"{name}.toml"


def resolve(scenario: "Scenario | str | Path | None", *, allow_none: bool = True) -> Scenario:
    """The Scenario a caller means: a Scenario as it is, a path or a shipped scenario's name
    loaded (:func:`load`), None the shipped paper scenario (:func:`load_default`) where
    ``allow_none``. The one place every command, the experiment and MujocoArm take a scenario."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, Path)):
        return load(scenario)
    if scenario is None and allow_none:
        return load_default()
    raise ValueError(f"scenario: expected a vsplan.Scenario or a path{', or None' if allow_none else ''}, got "
                     f"{type(scenario).__name__}")


def load_default() -> Scenario:
    """The paper's capture experiment (docs/method.md s.8), shipped in the package."""
    return load(default_path())


def load(path: str | Path, *, trust_xacro: bool | None = None) -> Scenario:
    """Read and validate a scenario file; a shipped scenario may be given by name ("paper").
    ``trust_xacro=True`` expands a .xacro robot with the full xacro language (as the key
    robot.trust_xacro = true does); by default it is expanded safely (docs/security.md)."""
    p = Path(path)
    if not p.exists() and p.suffix == "" and (_DATA / f"{p.name}.toml").is_file():
        p = _DATA / f"{p.name}.toml"
    table = _engine(_core.load_scenario_table, str(p))
    return _from_table(table, p.resolve().parent, trust_xacro)


def loads(text: str, *, source: str = "<string>", base_dir: str | Path | None = None,
          trust_xacro: bool | None = None) -> Scenario:
    """A scenario from TOML text; ``source`` names it in messages, ``base_dir`` anchors
    a relative URDF path (default: the current directory); ``trust_xacro`` as for :func:`load`."""
    if not isinstance(text, str):
        raise ScenarioError(f"{source}: expected TOML text (str), got {type(text).__name__}")
    table = _engine(_core.read_scenario_table, text, str(source))
    return _from_table(table, Path(base_dir) if base_dir is not None else Path.cwd(), trust_xacro)


def _engine(f: Any, *args: Any) -> Any:
    """An engine call whose ValueError (naming the file and the key) becomes a ScenarioError."""
    try:
        return f(*args)
    except ValueError as e:
        raise ScenarioError(str(e)) from None


def _from_table(table: Any, base_dir: Path, trust_xacro: bool | None = None) -> Scenario:
    source = table.source
    trust = bool(table.to_dict().get("robot", {}).get("trust_xacro", False)) or urdf.trusted(trust_xacro)
    robot = _build_robot(table, base_dir, trust)
    spec = _engine(_core.scenario_spec, table, robot)
    raw = table.to_dict()
    arr = lambda v: None if v is None else np.asarray(v, dtype=float)  # noqa: E731
    target = np.asarray(spec["target"], dtype=float)
    return Scenario(
        name=raw["scenario"]["name"],
        description=raw["scenario"]["description"],
        seed=int(spec["seed"]),
        robot_model=raw["robot"].get("model"),
        urdf=(base_dir / raw["robot"]["urdf"]).resolve() if "urdf" in raw["robot"] else None,
        base_link=raw["robot"].get("base_link"),
        tip_link=raw["robot"].get("tip_link"),
        tool=np.asarray(spec["tool"], dtype=float),
        hand_eye=np.asarray(spec["hand_eye"], dtype=float),
        camera_noise={k: float(v) for k, v in spec["camera_noise"].items()},
        target=target,
        q_goal=arr(spec["q_goal"]),
        q_start=arr(spec["q_start"]),
        tau=float(spec["tau"]),
        joint_noise_std=arr(spec["joint_noise_std"]),
        max_joint_speed=arr(spec["max_joint_speed"]),
        max_joint_accel=arr(spec["max_joint_accel"]),
        box_center=target[:3, 3].copy(),
        box_half_width=arr(spec["box_half_width"]),
        alpha=float(spec["alpha"]),
        beta=float(spec["beta"]),
        gate_probability=float(spec["gate_probability"]),
        abort_deviation=float(spec["abort_deviation"]),
        P0=arr(spec["P0"]),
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
        table=table,
        camera_model=raw["camera"]["model"],
        engine_camera=spec.get("camera"),
        require_visible_s=float(raw["planner"]["require_visible_s"]),
        limit_fraction=float(raw["planner"]["limit_fraction"]),
        check_runs=int(raw["planner"]["check_runs"]),
        box_half_angle=arr(spec.get("box_half_angle")),
        box_orientation=np.asarray(spec.get("box_orientation", np.eye(3)), dtype=float),
        target_prior_std=np.asarray(spec["target_prior_std"], dtype=float),
        target_offset=arr(spec["target_offset"]),
        actuator=spec.get("actuator"),
        hold_s=None if spec.get("hold_s") is None else float(spec["hold_s"]),
        trust_xacro=trust,
    )


def _build_robot(table: Any, base_dir: Path, trust_xacro: bool = False):
    """The scenario's arm (robot.model or robot.urdf, with the tool), by the engine's reader; a
    .xacro expanded safely unless ``trust_xacro``."""
    robot = table.to_dict().get("robot", {})
    urdf_xml = None
    if str(robot.get("urdf", "")).endswith(".xacro"):
        urdf_xml = _expand_xacro(table, robot, base_dir, trust_xacro)
    return _engine(_core.scenario_robot, table, str(base_dir), str(models.data_dir()), urdf_xml)


def _expand_xacro(table: Any, robot: dict, base_dir: Path, trust_xacro: bool = False) -> str | None:
    """robot.urdf a .xacro file: its URDF text, expanded with robot.xacro_args and
    robot.package_path (entries relative to the scenario file). None when the file is missing
    (the engine's reader reports that)."""
    path = Path(robot["urdf"])
    path = path if path.is_absolute() else base_dir / path
    if not path.is_file():
        return None   # the engine's reader names what it is (missing, a pipe, a folder)
    where = lambda key: f"{table.source}" + (f":{table.lines[key]}" if key in table.lines else "")  # noqa: E731
    search = None
    if "package_path" in robot:
        entries = [e for e in robot["package_path"].split(os.pathsep) if e]
        search = [str(Path(e) if Path(e).is_absolute() else base_dir / e) for e in entries]
        try:
            urdf.search_path(search)
        except ValueError as e:
            raise ScenarioError(f"{where('robot.package_path')}: robot.package_path: {str(e).split(': ', 1)[1]}") from None
    try:
        return urdf.read(path, robot.get("xacro_args") or {}, package_path=search, trust_xacro=bool(trust_xacro)).xml
    except ValueError as e:
        msg = str(e)
        key = "robot.xacro_args" if msg.startswith("xacro_args") else "robot.urdf"
        raise ScenarioError(f"{where(key)}: {key}: {msg}") from None


def _dump(raw: dict) -> str:
    """Sections and keys in the schema's order as TOML."""
    out: list[str] = []
    for sec in SCHEMA:
        table = raw.get(sec, {})
        keys = [k for k in SCHEMA[sec] if k in table] + [k for k in table if k not in SCHEMA[sec]]
        if not keys:
            continue
        out.append(f"\n[{sec}]")
        out.extend(f"{toml_key(k)} = {toml_value(table[k])}" for k in keys)
    for sec in raw:
        if sec not in SCHEMA:      # kept so that the reader names it
            out.append(f"\n[{toml_key(sec)}]")
            out.extend(f"{toml_key(k)} = {toml_value(v)}" for k, v in raw[sec].items())
    return "\n".join(out).lstrip("\n") + "\n"
