"""A physics arm: the scenario's robot in MuJoCo, with a rendered eye-in-hand camera and an
AprilTag on the target, behind the :class:`vsplan.arm.Arm` interface.

Nothing here is drawn from the Gaussian model the planner predicts with (docs/method.md s.1).
The motion errors come from the physics: each joint is driven by a velocity servo (MuJoCo's
``velocity`` actuator, gain set from the joint's inertia and a servo time constant) or, with
``drive = "position"``, a position servo streamed servoj style (MuJoCo's ``position`` actuator:
the target integrates the velocity commands, the gains from the inertia put the servo's slow pole
at the time constant; docs/method.md s.20) against the
link inertias, joint damping, Coulomb friction and armature, plus a random actuator torque
held for each control period; the joints are read through quantising encoders. The drives
compensate gravity. The measurement is the pose of an AprilTag (tag36h11) detected by ViSP in
the image rendered offscreen from the camera at ``hand_eye``, with Gaussian sensor noise added
to the pixels. :meth:`MujocoArm.true_tool_pose` reads the tool from the physics state, for
scoring only (the paper's optical gratings).

The robot is built from the engine's own chain (any model, DH or URDF): joint axes and points
from the chain's Jacobian at q = 0, so MuJoCo's forward kinematics is the engine's
(``Robot.fk``) to rounding; links are capsules between the joints. MuJoCo needs the optional
extra ``mujoco`` (``pip install vsplan[mujoco]``) and an offscreen OpenGL: ``MUJOCO_GL=egl``
(Debian libegl1, libgl1-mesa-dri) or ``osmesa`` (libosmesa6), tried in that order.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from vsplan import _core
from vsplan.arm_base import Arm
from vsplan.scenario import SCHEMA, resolve

__all__ = ["MujocoArm", "MujocoSettings", "MujocoUnavailable", "import_mujoco", "tag_in_view"]


class MujocoUnavailable(RuntimeError):
    """MuJoCo, or an offscreen OpenGL for its renderer, is not installed here."""


def import_mujoco():
    """The ``mujoco`` module, with an offscreen OpenGL backend chosen: ``MUJOCO_GL`` as set, else
    egl (Debian libegl1, libgl1-mesa-dri) where its library loads, else osmesa (libosmesa6).
    Raises :class:`MujocoUnavailable` naming the extra or the packages to install."""
    if "MUJOCO_GL" not in os.environ:
        import ctypes.util

        gl = "egl" if ctypes.util.find_library("EGL") else "osmesa" if ctypes.util.find_library("OSMesa") else None
        if gl is None:
            raise MujocoUnavailable("no offscreen OpenGL for MuJoCo's renderer: install Debian libegl1 and "
                                    "libgl1-mesa-dri (MUJOCO_GL=egl) or libosmesa6 (MUJOCO_GL=osmesa)")
        os.environ["MUJOCO_GL"] = gl
        os.environ.setdefault("PYOPENGL_PLATFORM", gl)
    try:
        import mujoco
    except ImportError as e:
        raise MujocoUnavailable(
            f"MuJoCo is not installed ({e}); install the optional extra: pip install 'vsplan[mujoco]' "
            "(scripts/setup does)") from None
    return mujoco


def _schema_default(key: str) -> Any:
    """The schema's default of mujoco.<key> (file units): the one place it is written."""
    v = SCHEMA["mujoco"][key].default
    return tuple(v) if isinstance(v, list) else v


@dataclass
class MujocoSettings:
    """The physics arm's settings: the scenario's ``[mujoco]`` section (:meth:`from_scenario`),
    SI units, under the fields' names; the file's keys and their ranges are the schema's
    (data/scenario_schema.toml), and :meth:`validate` checks a settings object against them.

    Defaults are the schema's. The per-joint values (armature, damping, friction, torque_noise)
    have none there (their length is the arm's); the schema's doc gives the ones used here, and
    they accept one number for every joint.
    """

    timestep: float = _schema_default("timestep_s")                 # physics step, s (a divisor of the control period)
    servo_time_constant: float = _schema_default("servo_time_constant_s")   # kv = (inertia + armature) / this, s
    armature: Any = 0.5                     # reflected rotor inertia, kg m^2 (per joint; schema doc: 0.5 each)
    damping: Any = 0.5                      # viscous joint damping, N m s/rad (per joint; schema doc: 0.5 each)
    friction: Any = 0.0                     # Coulomb joint friction, N m (per joint; schema doc: 0)
    torque_noise: Any = 0.0                 # std of the random torque, held each period, N m (per joint; schema doc: 0)
    encoder_counts: int = _schema_default("encoder_counts")         # counts per revolution (0: exact readings)
    link_density: float = _schema_default("link_density_kg_m3")     # kg/m^3 of the link capsules
    image_width: int = _schema_default("image_width_px")            # pixels
    image_height: int = _schema_default("image_height_px")
    focal: tuple[float, float] = _schema_default("focal_px")        # px, py, pixels
    principal: tuple[float, float] | None = None                    # u0, v0, pixels; None: the image centre
    image_noise: float = _schema_default("image_noise")             # std of the sensor noise, grey levels (0-255)
    tag_size: float = _schema_default("tag_size_m")                 # side of the tag's black square, m
    tag_id: int = _schema_default("tag_id")
    detector_decimate: float = _schema_default("detector_decimate")
    detector_blur: float = _schema_default("detector_blur_px")
    settle_periods: int = _schema_default("settle_periods")         # periods held still at the start of a run
    drive_feedforward: bool = _schema_default("drive_feedforward")  # the drives reach each new command at once
    drive: str = _schema_default("drive")   # "velocity" servos, or "position" servos streamed servoj style
    max_stale: int = _schema_default("max_stale")   # execute's watchdog: periods without a usable measurement

    def per_joint(self, name: str, dof: int) -> np.ndarray:
        v = np.asarray(getattr(self, name), dtype=float)
        if v.ndim == 0:
            v = np.full(dof, float(v))
        if v.shape != (dof,) or not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ValueError(f"mujoco.{name}: expected one number >= 0 or {dof} of them, got {getattr(self, name)!r}")
        return v

    def validate(self, dof: int, tau: float) -> None:
        """Each value within its schema key's range (the scenario reader's rule, for settings made
        or changed in code), the per-joint values one or ``dof`` numbers, and the rules between
        keys: a timestep dividing the control period ``tau``, feedforward with velocity drives."""
        for key, name in _FILE_KEYS.items():
            value = getattr(self, name)
            if value is None:
                continue
            k = SCHEMA["mujoco"][key]
            if name in ("armature", "damping", "friction", "torque_noise"):
                self.per_joint(name, dof)
                continue
            if k.kind == "int" and (isinstance(value, bool) or not isinstance(value, (int, np.integer))):
                raise ValueError(f"mujoco.{name}: expected an integer, got {value!r}")
            if k.choices is not None:
                if value not in k.choices:
                    raise ValueError(f"mujoco.{name}: expected one of {', '.join(map(repr, k.choices))}, got {value!r}")
                continue
            if k.kind == "bool":
                continue
            v = np.atleast_1d(np.asarray(value, dtype=float))
            if k.kind == "vec" and isinstance(k.length, int) and v.shape != (k.length,):
                raise ValueError(f"mujoco.{name}: expected {k.length} numbers, got {value!r}")
            bad = (not np.all(np.isfinite(v)) or (k.positive and np.any(v <= 0))
                   or (k.min is not None and np.any(v < k.min)) or (k.max is not None and np.any(v > k.max)))
            if bad:
                rng = " and ".join(x for x in ("> 0" if k.positive else "", f">= {k.min:g}" if k.min is not None else "",
                                              f"<= {k.max:g}" if k.max is not None else "") if x) or "finite"
                raise ValueError(f"mujoco.{name}: expected a value {rng} (schema key mujoco.{key}), got {value!r}")
        if self.drive == "position" and self.drive_feedforward:
            raise ValueError("mujoco.drive_feedforward: goes with mujoco.drive = \"velocity\", not \"position\"")
        n = tau / self.timestep
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise ValueError(f"mujoco.timestep: expected a divisor of the control period {tau:g} s, "
                             f"got {self.timestep:g} s")

    @property
    def intrinsics(self) -> tuple[float, float, float, float]:
        """(px, py, u0, v0), pixels, with pixel centres at integer coordinates."""
        px, py = (float(v) for v in self.focal)
        if self.principal is None:
            u0, v0 = (self.image_width - 1) / 2.0, (self.image_height - 1) / 2.0
        else:
            u0, v0 = (float(v) for v in self.principal)
        return px, py, u0, v0

    def to_dict(self) -> dict[str, Any]:
        """The settings for a JSON report, under the scenario file's [mujoco] names (units in the
        names, as the schema has them: timestep_s, focal_px, torque_noise_Nm, ...)."""
        names = {field: key for key, field in _FILE_KEYS.items()}
        return {names[f.name]: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_scenario(cls, sc: Any) -> "MujocoSettings":
        """From a Scenario's ``[mujoco]`` section (file units, docs/scenario_keys.md)."""
        table = dict(getattr(sc, "raw", {}).get("mujoco", {}) or {})
        s = cls()
        names = {f.name for f in fields(cls)}
        for key, value in table.items():
            name = _FILE_KEYS.get(key, key)
            if name not in names:
                continue
            if isinstance(value, list):
                value = tuple(value) if name in ("focal", "principal") else list(value)
            setattr(s, name, value)
        return s


# File key (units in the name) -> MujocoSettings field.
_FILE_KEYS = {
    "timestep_s": "timestep", "servo_time_constant_s": "servo_time_constant", "armature_kgm2": "armature",
    "damping_Nms": "damping", "friction_Nm": "friction", "torque_noise_Nm": "torque_noise",
    "encoder_counts": "encoder_counts", "link_density_kg_m3": "link_density",
    "image_width_px": "image_width", "image_height_px": "image_height", "focal_px": "focal",
    "principal_px": "principal", "image_noise": "image_noise", "tag_size_m": "tag_size", "tag_id": "tag_id",
    "detector_decimate": "detector_decimate", "detector_blur_px": "detector_blur", "settle_periods": "settle_periods",
    "drive_feedforward": "drive_feedforward", "drive": "drive", "max_stale": "max_stale",
}


def _rotation_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    t = np.trace(R)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


_RX_PI = np.diag([1.0, -1.0, -1.0])
_SQUARE = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
_WINDOWS = (96, 128, 192, 256, 384, 512)   # square window sides, pixels (one renderer each)   # a ViSP camera (z forward, y down) -> MuJoCo's (-z forward, y up)


def _principal_offset(u0: float, v0: float, w: int, h: int) -> tuple[float, float]:
    """MuJoCo's principal point for ours: an offset from the image centre ((w - 1) / 2 with pixel
    centres at integer coordinates) that moves the picture the other way (measured: +1 shifts
    the image content by -1 pixel in u and in v)."""
    return ((w - 1) / 2.0 - u0, (h - 1) / 2.0 - v0)


@dataclass
class ChainGeometry:
    """The robot as MuJoCo bodies: joint i turns (or slides) about axis[i] through point[i]
    (base frame, at q = 0); ``tool0`` the tool frame at q = 0."""

    types: str
    axis: np.ndarray      # (dof, 3)
    point: np.ndarray     # (dof, 3)
    tool0: np.ndarray     # (4, 4)
    limits: np.ndarray    # (dof, 2)
    names: list[str] = field(default_factory=list)


def chain_geometry(robot: Any) -> ChainGeometry:
    """Joint axes and points of the engine's chain at q = 0, from its Jacobian (the product of
    exponentials: any serial chain is T(q) = exp(xi_1 q_1) ... exp(xi_n q_n) T(0)). Where the
    robot reports its joint frames, their origins place the points along the axes."""
    dof = int(robot.dof)
    q0 = np.zeros(dof)
    T0 = np.asarray(robot.fk(q0), dtype=float)
    J = np.asarray(robot.jacobian(q0), dtype=float)
    types = str(robot.joint_types)
    frames = None
    if hasattr(robot, "joint_frames"):
        try:
            frames = np.asarray(robot.joint_frames(q0), dtype=float)
        except Exception:  # noqa: BLE001 - fall back to the Jacobian alone
            frames = None
    p_tool = T0[:3, 3]
    axis = np.zeros((dof, 3))
    point = np.zeros((dof, 3))
    prev = np.zeros(3)
    for i in range(dof):
        if types[i] == "R":
            w = J[3:, i]
            nw = np.linalg.norm(w)
            if not abs(nw - 1.0) < 1e-6:
                raise ValueError(f"robot: joint {i + 1} is revolute but its Jacobian axis has norm {nw:g}")
            w = w / nw
            # v = w x (p_tool - p): the axis passes through p_tool - v x w (+ any multiple of w).
            p = p_tool - np.cross(J[:3, i], w)
        else:
            w = J[:3, i]
            nw = np.linalg.norm(w)
            if not abs(nw - 1.0) < 1e-6:
                raise ValueError(f"robot: joint {i + 1} is prismatic but its Jacobian axis has norm {nw:g}")
            w = w / nw
            p = prev.copy()
        ref = frames[i][:3, 3] if frames is not None and frames.shape[0] == dof else prev
        p = p + w * float(np.dot(ref - p, w))   # the point on the axis nearest the joint frame (or the last joint)
        axis[i], point[i] = w, p
        prev = p
    return ChainGeometry(types=types, axis=axis, point=point, tool0=T0,
                         limits=np.asarray(robot.joint_limits, dtype=float),
                         names=list(getattr(robot, "joint_names", [])) or [f"joint{i + 1}" for i in range(dof)])


def build_spec(mujoco: Any, robot: Any, hand_eye: np.ndarray, target: np.ndarray, settings: MujocoSettings,
               tau: float) -> Any:
    """The MjSpec of the arm, its camera and the tagged target (see the module docstring)."""
    geo = chain_geometry(robot)
    dof = len(geo.types)
    spec = mujoco.MjSpec()
    spec.modelname = "vsplan_arm"
    spec.compiler.degree = False          # joint ranges in rad
    spec.option.timestep = settings.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -9.81]
    spec.visual.global_.offwidth = max(settings.image_width, 640)
    spec.visual.global_.offheight = max(settings.image_height, 480)
    spec.visual.headlight.ambient = [0.9, 0.9, 0.9]
    spec.visual.headlight.diffuse = [0.1, 0.1, 0.1]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]

    # The tag texture: the marker's cells, each drawn k x k texels so that the sampler's
    # filtering blurs only a sliver of each cell edge.
    cells = np.asarray(_core.tag36h11_image(int(settings.tag_id)), dtype=np.uint8)
    k = 32
    tex = np.repeat(np.repeat(cells, k, axis=0), k, axis=1)
    n = tex.shape[0]
    rgb = np.repeat(tex[:, :, None], 3, axis=2)
    t = spec.add_texture(name="tag", type=mujoco.mjtTexture.mjTEXTURE_2D, width=n, height=n, nchannel=3)
    t.data = rgb.tobytes()
    mat = spec.add_material(name="tag")
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "tag"
    mat.specular = 0.0
    mat.shininess = 0.0
    mat.reflectance = 0.0
    mat.texrepeat = [1.0, 1.0]
    mat.texuniform = False

    # Robot geoms in group 1 (drawn from outside, not in the eye-in-hand view: a camera placed
    # inside a link by its hand-eye transform would see only that link), the target in group 0.
    lengths = [np.linalg.norm(geo.point[i + 1] - geo.point[i]) for i in range(dof - 1)]
    lengths.append(np.linalg.norm(geo.tool0[:3, 3] - geo.point[-1]))
    reach = max(sum(lengths), 0.2)
    r0 = float(np.clip(0.045 * reach, 0.015, 0.08))   # the link capsules' radius, from the arm's size
    armature = settings.per_joint("armature", dof)
    damping = settings.per_joint("damping", dof)
    friction = settings.per_joint("friction", dof)

    parent = spec.worldbody
    base = parent.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[1.6 * r0, 0.5 * r0, 0],
                           pos=[0, 0, -0.5 * r0], rgba=[0.3, 0.3, 0.35, 1], group=1, contype=0, conaffinity=0)
    del base
    prev_point = np.zeros(3)
    bodies = []
    for i in range(dof):
        b = parent.add_body(name=f"link{i + 1}", pos=(geo.point[i] - prev_point).tolist())
        jt = mujoco.mjtJoint.mjJNT_HINGE if geo.types[i] == "R" else mujoco.mjtJoint.mjJNT_SLIDE
        lo, hi = geo.limits[i]
        j = b.add_joint(name=f"q{i + 1}", type=jt, axis=geo.axis[i].tolist(), armature=float(armature[i]),
                        damping=float(damping[i]), frictionloss=float(friction[i]))
        if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
            j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            j.range = [float(lo), float(hi)]
        r = r0 * (1.0 - 0.45 * i / max(dof - 1, 1))
        nxt = geo.point[i + 1] if i + 1 < dof else geo.tool0[:3, 3]
        seg = nxt - geo.point[i]
        color = [0.85, 0.55, 0.15, 1] if i % 2 == 0 else [0.75, 0.75, 0.78, 1]
        # A motor housing on the joint, and the link to the next joint (if they are apart).
        b.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.15 * r, 0, 0], rgba=color, group=1,
                   density=settings.link_density, contype=0, conaffinity=0)
        if np.linalg.norm(seg) > 1e-6:
            b.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, *seg.tolist()], size=[r, 0, 0],
                       rgba=color, group=1, density=settings.link_density, contype=0, conaffinity=0)
        b.gravcomp = 1.0   # the drives hold the arm against gravity
        bodies.append(b)
        parent = b
        prev_point = geo.point[i]
    last = bodies[-1]
    tool_local = geo.tool0[:3, 3] - geo.point[-1]
    last.add_site(name="tool", pos=tool_local.tolist(), quat=_rotation_to_quat(geo.tool0[:3, :3]).tolist(),
                  size=[0.2 * r0, 0, 0], group=1)
    # The camera: tool frame at q = 0, then hand_eye, then a half turn about x (MuJoCo cameras look along -z).
    bTc0 = geo.tool0 @ np.asarray(hand_eye, dtype=float)
    cam = last.add_camera(name="eye", pos=(bTc0[:3, 3] - geo.point[-1]).tolist(),
                          quat=_rotation_to_quat(bTc0[:3, :3] @ _RX_PI).tolist())
    w, h = settings.image_width, settings.image_height
    px, py, u0, v0 = settings.intrinsics
    cam.resolution = [w, h]
    cam.sensor_size = [float(w), float(h)]          # one sensor unit per pixel
    cam.focal_pixel = [px, py]
    cam.principal_pixel = list(_principal_offset(u0, v0, w, h))

    # The target: the tag printed on a white plate; the plate's face is the target frame's z = 0
    # plane, seen from -z (the camera's side at the capture pose). A plane geom shows its +z
    # side, so the tag plane's frame is the target frame turned half a turn about x, which
    # also keeps the print upright for a camera aligned with the target frame.
    T = np.asarray(target, dtype=float)
    tb = spec.worldbody.add_body(name="target", pos=T[:3, 3].tolist(), quat=_rotation_to_quat(T[:3, :3]).tolist())
    half = settings.tag_size * 10.0 / 8.0 / 2.0           # the texture spans the white quiet zone too
    flip = _rotation_to_quat(_RX_PI).tolist()
    tb.add_geom(name="tag", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[half, half, 0.01], quat=flip, material="tag",
                group=0, contype=0, conaffinity=0)
    tb.add_geom(name="plate", type=mujoco.mjtGeom.mjGEOM_BOX, size=[2.2 * half, 2.2 * half, 0.002],
                pos=[0, 0, 0.0021], rgba=[0.92, 0.92, 0.92, 1], group=0, contype=0, conaffinity=0)
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1], diffuse=[0.3, 0.3, 0.3], castshadow=False)
    spec.worldbody.add_camera(name="outside", pos=[0, 0, 0], quat=[1, 0, 0, 0])

    # Velocity servos, force = kv (u - qdot), or position servos, force = kp (r - q) - kv qdot;
    # the gains from the joint's inertia (MujocoArm._set_servo_gains).
    for i in range(dof):
        a = spec.add_actuator(name=f"servo{i + 1}", target=f"q{i + 1}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        if settings.drive == "position":
            a.set_to_position(kp=1.0, kv=1.0)
        else:
            a.set_to_velocity(kv=1.0)
    del tau
    return spec


def tag_corners_px(cTo: np.ndarray, settings: MujocoSettings, scale: float = 1.0) -> np.ndarray | None:
    """Pixels (4, 2) of the tag's black-square corners (times ``scale``) seen at cTo, or None
    when one is behind the camera."""
    px, py, u0, v0 = settings.intrinsics
    P = cTo[:3, :3] @ (0.5 * settings.tag_size * scale * _SQUARE.T) + cTo[:3, 3:4]
    if np.any(P[2] <= 1e-6):
        return None
    return np.stack([u0 + px * P[0] / P[2], v0 + py * P[1] / P[2]], axis=1)


def tag_in_view(robot: Any, hand_eye: np.ndarray, target: np.ndarray, settings: MujocoSettings, q: np.ndarray,
                *, margin_px: float = 4.0) -> bool:
    """Whether the tag and its white quiet zone lie inside the image by ``margin_px`` at the
    joints ``q`` (kinematics only: what the camera could see, not whether it is detected)."""
    bTc = np.asarray(robot.fk(q), dtype=float) @ hand_eye
    uv = tag_corners_px(np.linalg.solve(bTc, target), settings, 10.0 / 8.0)
    if uv is None:
        return False
    w, h = settings.image_width, settings.image_height
    return bool(np.all(uv[:, 0] >= margin_px) and np.all(uv[:, 0] <= w - 1 - margin_px)
                and np.all(uv[:, 1] >= margin_px) and np.all(uv[:, 1] <= h - 1 - margin_px))


class MujocoArm(Arm):
    """The scenario's arm in MuJoCo with a rendered eye-in-hand camera and an AprilTag target.

    Parameters
    ----------
    scenario : vsplan.Scenario or path
        Robot, tool, hand-eye transform, target pose, control period; the ``[mujoco]`` section
        (:class:`MujocoSettings`) for the physics, the image and the tag.
    seed : int
        Seed of the random torques and the image noise; :meth:`reset` starts another run.
    settings : MujocoSettings, optional
        Overrides the scenario's ``[mujoco]`` section.
    window : bool
        Render only the part of the image around the tag for measurements (exact, faster).

    The arm is placed by :meth:`prepare` (called by :func:`vsplan.execute`) at the start
    configuration and holds still for ``settle_periods`` periods under the random torques.
    Call :meth:`close` (or use ``with``) to free the renderer.
    """

    def __init__(self, scenario: Any, seed: int = 0, *, settings: MujocoSettings | None = None,
                 window: bool = True) -> None:
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
        sc = resolve(scenario, allow_none=False)
        self.scenario = sc
        self.settings = settings if settings is not None else MujocoSettings.from_scenario(sc)
        self.robot = sc.robot()
        dof = int(self.robot.dof)
        self._dof = dof
        self._tau = float(sc.tau)
        self.settings.validate(dof, self._tau)
        self.hand_eye = np.asarray(sc.hand_eye, dtype=float)
        self.target = np.asarray(sc.target, dtype=float)
        mujoco = import_mujoco()
        self._mj = mujoco
        try:
            spec = build_spec(mujoco, self.robot, self.hand_eye, self.target, self.settings, self._tau)
            self.model = spec.compile()
        except ValueError as e:
            if str(e).startswith("robot:"):
                raise
            raise ValueError(f"robot: MuJoCo cannot build this arm: {e}") from None
        except Exception as e:  # noqa: BLE001 - MuJoCo's compile errors are plain exceptions
            raise ValueError(f"robot: MuJoCo cannot build this arm: {e}") from None
        self.data = mujoco.MjData(self.model)
        self._substeps = int(round(self._tau / self.settings.timestep))
        self._torque_std = self.settings.per_joint("torque_noise", dof)
        self._set_servo_gains(np.asarray(sc.q_start, dtype=float))
        self._cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "eye")
        self._site_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tool")
        self._target_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "target")
        self._renderers: dict[tuple[int, int], Any] = {}
        self._outside = None
        self.last_origin = (0, 0)
        self._scene_option = mujoco.MjvOption()
        self._scene_option.geomgroup[:] = 0
        self._scene_option.geomgroup[0] = 1
        self._scene_option.sitegroup[:] = 0

        px, py, u0, v0 = self.settings.intrinsics
        self.intrinsics = (px, py, u0, v0, self.settings.image_width, self.settings.image_height)
        self._detector = _core.TagDetector(self.settings.tag_size, px, py, u0, v0,
                                           decimate=float(self.settings.detector_decimate),
                                           blur_sigma=float(self.settings.detector_blur))
        self.window = bool(window)
        self._seed = int(seed)
        self.reset(seed)

    # -- lifecycle -------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> None:
        """Start a new run: unplaced, not stopped, counters cleared, random streams from ``seed``."""
        if seed is not None:
            self._seed = int(seed)
        ss = np.random.SeedSequence(self._seed)
        a, b = ss.spawn(2)
        self._rng_motion = np.random.default_rng(a)
        self._rng_image = np.random.default_rng(b)
        self._placed = False
        self.stopped = False
        self.commands = 0
        self.ignored_commands = 0
        self.frames = 0
        self.detections = 0
        self.last_image: np.ndarray | None = None
        self.last_detection = None
        self._mj.mj_resetData(self.model, self.data)

    def close(self) -> None:
        """Free the renderer (its OpenGL context); the arm cannot render afterwards."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
        if getattr(self, "_outside", None) is not None:
            self._outside.close()
            self._outside = None

    def __enter__(self) -> "MujocoArm":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    # -- Arm -------------------------------------------------------------------------------

    @property
    def period(self) -> float:
        return self._tau

    @property
    def dof(self) -> int:
        return self._dof

    def prepare(self, q_start) -> None:
        q = np.asarray(q_start, dtype=float)
        if q.shape != (self._dof,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q_start: expected a finite array of shape ({self._dof},), got {q_start!r}")
        self.place(q)
        for _ in range(int(self.settings.settle_periods)):
            self._advance(np.zeros(self._dof))

    def place(self, q) -> None:
        """Put the arm at rest at ``q`` (dof,) rad, exactly (the start of a run, or a static pose)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self._dof,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q: expected a finite array of shape ({self._dof},), got {q!r}")
        d = self.data
        d.qpos[:] = q
        d.qvel[:] = 0.0
        d.act[:] = 0.0
        d.ctrl[:] = 0.0
        d.qfrc_applied[:] = 0.0
        self._servo_target = q.copy()   # a position servo holds where the arm was placed
        if self.settings.drive == "position":
            d.ctrl[: self._dof] = q
        self._mj.mj_forward(self.model, d)
        self._placed = True

    def joint_positions(self) -> np.ndarray:
        self._require_placed()
        q = self.data.qpos[: self._dof].copy()
        n = int(self.settings.encoder_counts)
        if n > 0:
            step = 2.0 * math.pi / n
            rev = np.asarray([t == "R" for t in str(self.robot.joint_types)])
            q = np.where(rev, np.round(q / step) * step, q)
        return q

    def target_measurement(self) -> np.ndarray | None:
        """Render the camera, add sensor noise, detect the tag: pose6 of cTo, or None.

        With ``window`` on (the default), only the window of the image that can hold the tag is
        rendered and searched (:meth:`_tag_window`), which gives the detector the same pixels
        around the tag as the full image at a fraction of the rendering cost."""
        self._require_placed()
        img = self.camera_image(full=not self.window)
        self.frames += 1
        if img.size == 0:
            self.last_detection = None
            return None
        found = self.detect(img, self.last_origin)
        self.last_detection = found[0] if found else None
        if not found:
            return None
        self.detections += 1
        return _pose6(np.asarray(found[0].cTo))

    def detect(self, image: np.ndarray, origin: tuple[int, int] = (0, 0)) -> list:
        """The arm's tag (settings.tag_id) in a camera image (``origin``: the image's top-left
        pixel in the full image, for a window): the detector's vsplan.TagDetection list, empty
        when it is not found."""
        return [d for d in self._detector.detect(image, origin) if d.id == int(self.settings.tag_id)]

    def command_joint_velocities(self, qd) -> None:
        u = np.asarray(qd, dtype=float)
        if u.shape != (self._dof,) or not np.all(np.isfinite(u)):
            raise ValueError(f"qd: expected a finite array of shape ({self._dof},), got {qd!r}")
        self._require_placed()
        if self.stopped:
            self.ignored_commands += 1
            return
        self._advance(u)
        self.commands += 1

    def stop(self) -> None:
        """Command zero velocity and let the servos bring the arm to rest (one period). A position
        servo is at rest already: it holds its target, and the arm is left where the last period
        ended (the pose the prediction is for, docs/method.md s.20)."""
        self.stopped = True
        if self._placed and self.settings.drive != "position":
            self._advance(np.zeros(self._dof), disturb=False)

    # -- physics and camera ------------------------------------------------------------------

    def true_tool_pose(self) -> np.ndarray:
        """The tool frame (4, 4) in the base frame from the physics state, for scoring only."""
        self._require_placed()
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self._site_id].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self._site_id]
        return T

    def true_joint_positions(self) -> np.ndarray:
        """The joints from the physics state (no encoder), rad, for scoring only."""
        self._require_placed()
        return self.data.qpos[: self._dof].copy()

    def true_target_pose(self) -> np.ndarray:
        """The target frame (4, 4) in the base frame, where the physics has the tag."""
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[self._target_id].reshape(3, 3)
        T[:3, 3] = self.data.xpos[self._target_id]
        return T

    def true_measurement(self) -> np.ndarray:
        """pose6 of the true cTo (camera and tag from the physics state), for scoring only."""
        bTc = self.true_tool_pose() @ self.hand_eye
        return _pose6(np.linalg.solve(bTc, self.true_target_pose()))

    def camera_image(self, noise: bool = True, full: bool = True) -> np.ndarray:
        """The eye-in-hand camera's grey image (height, width) uint8, with sensor noise.

        ``full=False`` renders only the window of the image around the tag (see
        :meth:`target_measurement`) and returns it; its top-left pixel is ``self.last_origin``."""
        self._require_placed()
        w, h = self.settings.image_width, self.settings.image_height
        if full:
            window = (0, 0, w, h)
        else:
            window = self._tag_window()
            if window is None:
                self.last_origin = (0, 0)
                self.last_image = None
                return np.zeros((0, 0), dtype=np.uint8)
        ou, ov, ww, wh = window
        r = self._renderer_for(ww, wh)
        self._set_window(ou, ov, ww, wh)
        try:
            r.update_scene(self.data, camera=self._cam_id, scene_option=self._scene_option)
            rgb = r.render()
        finally:
            self._set_window(0, 0, w, h)
        grey = (rgb[:, :, 0].astype(np.float32) * 0.299 + rgb[:, :, 1] * 0.587 + rgb[:, :, 2] * 0.114)
        if noise and self.settings.image_noise > 0:
            grey += self._rng_image.standard_normal(grey.shape, dtype=np.float32) * np.float32(self.settings.image_noise)
        img = np.clip(np.rint(grey), 0, 255).astype(np.uint8)
        self.last_image = img
        self.last_origin = (ou, ov)
        return img

    def _tag_window(self) -> tuple[int, int, int, int] | None:
        """The part of the image that can hold the tag: the projection of its plate (tag and
        quiet zone with a margin) from the true camera pose, clipped to the image, as
        (u, v, width, height) with a width and height from a few fixed sizes. None when the
        plate is behind the camera or wholly outside the image. The pixels outside it are
        never looked at by the detector, so rendering only this window is exact."""
        w, h = self.settings.image_width, self.settings.image_height
        bTc = self.true_tool_pose() @ self.hand_eye
        uv = tag_corners_px(np.linalg.solve(bTc, self.true_target_pose()), self.settings, 12.0 / 8.0)  # + a cell
        if uv is None:
            return None
        u, v = uv[:, 0], uv[:, 1]
        lo_u, hi_u = max(0, int(math.floor(u.min())) - 4), min(w, int(math.ceil(u.max())) + 5)
        lo_v, hi_v = max(0, int(math.floor(v.min())) - 4), min(h, int(math.ceil(v.max())) + 5)
        if hi_u <= lo_u or hi_v <= lo_v:
            return None
        size = max(hi_u - lo_u, hi_v - lo_v)
        side = next((s for s in _WINDOWS if s >= size), None)
        if side is None or side >= min(w, h):
            return (0, 0, w, h)
        ww, wh = min(side, w), min(side, h)
        cu, cv = (lo_u + hi_u) // 2, (lo_v + hi_v) // 2
        # On a multiple of 8 pixels: the detector's threshold tiles then fall where they fall in
        # the full image.
        ou = int(np.clip((cu - ww // 2) // 8 * 8, 0, w - ww))
        ov = int(np.clip((cv - wh // 2) // 8 * 8, 0, h - wh))
        return (ou, ov, ww, wh)

    def _set_window(self, ou: int, ov: int, ww: int, wh: int) -> None:
        """Point the MuJoCo camera at the window (ou, ov, ww, wh) of the full image: same focal
        length, sensor and resolution of the window, principal point moved by whole pixels."""
        px, py, u0, v0 = self.settings.intrinsics
        m, c = self.model, self._cam_id
        m.cam_resolution[c] = [ww, wh]
        m.cam_sensorsize[c] = [float(ww), float(wh)]
        m.cam_intrinsic[c] = [px, py, *_principal_offset(u0 - ou, v0 - ov, ww, wh)]

    def outside_image(self, width: int = 480, height: int = 360, *, distance: float | None = None,
                      azimuth: float = 135.0, elevation: float = -25.0) -> np.ndarray:
        """An RGB view (height, width, 3) of the whole scene from a free camera, for figures."""
        self._require_placed()
        mj = self._mj
        if self._outside is None or self._outside.height != height or self._outside.width != width:
            if self._outside is not None:
                self._outside.close()
            self._outside = mj.Renderer(self.model, height, width)
        cam = mj.MjvCamera()
        cam.type = mj.mjtCamera.mjCAMERA_FREE
        p0, pt = np.zeros(3), self.target[:3, 3]
        cam.lookat[:] = 0.5 * (p0 + pt)
        cam.distance = distance if distance is not None else 2.2 * max(np.linalg.norm(pt - p0), 0.3)
        cam.azimuth, cam.elevation = azimuth, elevation
        opt = mj.MjvOption()
        self._outside.update_scene(self.data, camera=cam, scene_option=opt)
        return self._outside.render().copy()

    def _renderer_for(self, width: int, height: int):
        key = (width, height)
        r = self._renderers.get(key)
        if r is None:
            try:
                r = self._mj.Renderer(self.model, height, width)
            except Exception as e:  # noqa: BLE001 - the GL backends raise several kinds
                raise MujocoUnavailable(
                    f"MuJoCo cannot render offscreen (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {e}; install an "
                    "OpenGL backend: Debian libegl1 and libgl1-mesa-dri (MUJOCO_GL=egl) or libosmesa6 "
                    "(MUJOCO_GL=osmesa), and set MUJOCO_GL before mujoco is first imported") from None
            self._renderers[key] = r
        return r

    def _set_servo_gains(self, q: np.ndarray) -> None:
        """kv_i = M_ii(q) / servo_time_constant: each servo closes its velocity loop in about
        that time on its own joint's inertia (armature included)."""
        mj = self._mj
        d = self.data
        d.qpos[:] = q
        mj.mj_forward(self.model, d)
        M = np.zeros((self.model.nv, self.model.nv))
        mj.mj_fullM(self.model, d, M)
        inertia = np.diag(M)[: self._dof]
        T = float(self.settings.servo_time_constant)
        if self.settings.drive == "position":
            # I s^2 + kv s + kp with roots -1/T (the slow pole the arm follows its target with)
            # and -9/T: kv = 10 I / T, kp = 9 I / T^2.
            kv, kp = 10.0 * inertia / T, 9.0 * inertia / T**2
            self.servo_gains = kp
            for i in range(self._dof):
                self.model.actuator_gainprm[i, 0] = kp[i]
                self.model.actuator_biasprm[i, 1] = -kp[i]
                self.model.actuator_biasprm[i, 2] = -kv[i]
        else:
            kv = inertia / T
            self.servo_gains = kv
            for i in range(self._dof):
                self.model.actuator_gainprm[i, 0] = kv[i]
                self.model.actuator_biasprm[i, 2] = -kv[i]
        mj.mj_resetData(self.model, d)

    def _advance(self, u: np.ndarray, disturb: bool = True) -> None:
        d = self.data
        if self.settings.drive == "position":
            # servoj: the position target moves by the command over the period, sent at its start.
            self._servo_target = self._servo_target + self._tau * u
            d.ctrl[: self._dof] = self._servo_target
        else:
            d.ctrl[: self._dof] = u
        if self.settings.drive_feedforward:
            # A drive with acceleration feedforward reaches the new command within a physics step;
            # the servo then holds it against the disturbances. Without it the joints lag the
            # command by the servo time constant, which the kinematic model of docs/method.md
            # s.1 (x_t = x_{t-1} + tau u_{t-1}) does not have.
            d.qvel[: self._dof] = u
        if disturb and np.any(self._torque_std > 0):
            d.qfrc_applied[: self._dof] = self._rng_motion.standard_normal(self._dof) * self._torque_std
        else:
            d.qfrc_applied[: self._dof] = 0.0
        mj, m = self._mj, self.model
        for _ in range(self._substeps):
            mj.mj_step(m, d)

    def _require_placed(self) -> None:
        if not self._placed:
            raise RuntimeError("MujocoArm: not placed; call prepare(q_start) (vsplan.execute does) or place(q)")


def _pose6(T: np.ndarray) -> np.ndarray:
    """[t; theta-u] of a 4x4 transform."""
    R = T[:3, :3]
    c = max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0))
    th = math.acos(c)
    if th < 1e-9:
        w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    elif th > math.pi - 1e-6:
        # Near a half turn: the axis from the symmetric part.
        B = (R + np.eye(3)) / 2.0
        k = int(np.argmax(np.diag(B)))
        a = B[:, k] / math.sqrt(max(B[k, k], 1e-300))
        w = th * a
    else:
        w = th / (2.0 * math.sin(th)) * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return np.concatenate([T[:3, 3], w])
