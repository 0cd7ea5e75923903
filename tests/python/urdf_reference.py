"""A URDF chain evaluated with xml.etree and NumPy alone, apart from the engine.

Each joint contributes origin(xyz, rpy) @ motion(axis, q), the motion a Rodrigues rotation
about the normalised axis or a translation along it (URDF's definition), and the Jacobian is
built from the axes and points of the joints in the base frame. Used as the reference for the
engine's kinematics in the tests.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np


def rot_x(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_y(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rot_z(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _floats(text: str | None, default) -> np.ndarray:
    return np.array([float(v) for v in text.split()]) if text is not None else np.array(default, dtype=float)


def rodrigues(axis: np.ndarray, t: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K
    return T


class UrdfChain:
    """The chain base_link -> tip_link of a URDF file (a path) or text (xml=...)."""

    def __init__(self, path=None, base_link: str = "", tip_link: str = "", xml: str | None = None):
        root = ET.fromstring(xml) if xml is not None else ET.parse(path).getroot()
        by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
        chain = []
        link = tip_link
        while link != base_link:
            joint = by_child[link]
            chain.append(joint)
            link = joint.find("parent").get("link")
        chain.reverse()
        self.steps = []  # (origin 4x4, type, unit axis)
        self.limits = []
        self.names = []
        for j in chain:
            o = j.find("origin")
            xyz = _floats(o.get("xyz") if o is not None else None, [0, 0, 0])
            rpy = _floats(o.get("rpy") if o is not None else None, [0, 0, 0])
            # URDF: fixed-axis roll, pitch, yaw = Rz(yaw) Ry(pitch) Rx(roll).
            origin = trans(*xyz) @ rot_z(rpy[2]) @ rot_y(rpy[1]) @ rot_x(rpy[0])
            ax = j.find("axis")
            axis = _floats(ax.get("xyz") if ax is not None else None, [1, 0, 0])
            kind = j.get("type")
            self.steps.append((origin, kind, axis / np.linalg.norm(axis)))
            if kind in ("revolute", "prismatic"):
                lim = j.find("limit")
                self.limits.append((float(lim.get("lower")), float(lim.get("upper"))))
            elif kind == "continuous":
                self.limits.append((-2 * np.pi, 2 * np.pi))
            if kind != "fixed":
                self.names.append(j.get("name"))
        self.limits = np.array(self.limits)
        self.dof = len(self.limits)
        self.types = "".join("P" if k == "prismatic" else "R" for _, k, _ in self.steps if k != "fixed")

    def _walk(self, q):
        """Tool pose, and per movable joint (unit axis, point on it) in the base frame."""
        q = np.asarray(q, dtype=float)
        T = np.eye(4)
        axes = []
        k = 0
        for origin, kind, axis in self.steps:
            T = T @ origin
            if kind == "fixed":
                continue
            axes.append((kind, T[:3, :3] @ axis, T[:3, 3].copy()))
            T = T @ (trans(*(axis * q[k])) if kind == "prismatic" else rodrigues(axis, q[k]))
            k += 1
        assert k == len(q)
        return T, axes

    def fk(self, q) -> np.ndarray:
        return self._walk(q)[0]

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian (6, dof) in the base frame at the tip, rows [v; w]."""
        T, axes = self._walk(q)
        J = np.zeros((6, len(axes)))
        for i, (kind, w, o) in enumerate(axes):
            if kind == "prismatic":
                J[:3, i] = w
            else:
                J[:3, i] = np.cross(w, T[:3, 3] - o)
                J[3:, i] = w
        return J

    def joint_axes(self, q):
        """Per movable joint: (unit axis, a point on it) in the base frame."""
        return [(w, o) for _, w, o in self._walk(q)[1]]
