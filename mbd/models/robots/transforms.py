"""Homogeneous transforms, orientation parametrisations and the transformation graph.

``T = [[A, p], [0, 1]]`` with ``A`` in SO(3) is the pose of a frame K' in K and maps point
coordinates from K' to K.  Orientations are parametrised by Euler z-y-z angles,
RPY angles (``Rot(z, phi) Rot(y, theta) Rot(x, psi)``, THEORY.md §2.2) or an axis and
angle (Rodrigues).  Every parametrisation has its inverse problem here, including the
singular cases: Euler ``theta = 0`` or ``pi``, RPY ``theta = +-pi/2``, Rodrigues
``phi = 0`` (any axis) and ``phi = pi`` (axis up to sign).  All functions take and
return NumPy arrays; angles in radians.

Example
-------
>>> import numpy as np
>>> R = euler_zyz(0.1, 0.2, 0.3)
>>> np.allclose(inverse_euler_zyz(R), (0.1, 0.2, 0.3))
True
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np

from mbd.errors import MbdError, ModelError

__all__ = [
    "InvalidTransform",
    "TransformGraph",
    "UnknownFrame",
    "euler_zyz",
    "homogeneous",
    "inverse_euler_zyz",
    "inverse_rodrigues",
    "inverse_rpy",
    "inverse_transform",
    "orientation_error",
    "rodrigues",
    "rot",
    "rotation",
    "rpy",
    "skew",
    "trans",
]

#: Below this |sin(theta)| (Euler) or |cos(theta)| (RPY) the inverse problem is treated as
#: singular and ``phi`` is taken from the previous solution; the result still reproduces
#: the matrix to about this size times the change of ``phi``.
SINGULAR_TOL = 1e-12


class UnknownFrame(MbdError, LookupError):
    """A transformation-graph query about a frame that is not connected to the others."""


class InvalidTransform(ModelError):
    """A rotation axis or a transform of a robot's geometry that cannot describe a rigid
    motion."""


def skew(v: Sequence[float]) -> np.ndarray:
    """The cross-product matrix ``[v x]`` with ``skew(v) @ w == np.cross(v, w)``."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation(axis: str, angle: float) -> np.ndarray:
    """The 3x3 rotation ``Rot(axis, angle)`` about the coordinate axis ``"x"``, ``"y"``, ``"z"``."""
    c, s = np.cos(angle), np.sin(angle)
    if axis == "x":
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == "y":
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    if axis == "z":
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    raise InvalidTransform(f"rotation axis {axis!r}: use 'x', 'y' or 'z'")


def homogeneous(A: np.ndarray | None = None, p: Sequence[float] | None = None) -> np.ndarray:
    """The 4x4 transform ``[[A, p], [0, 1]]`` (identity rotation / zero offset by default)."""
    T = np.eye(4)
    if A is not None:
        T[:3, :3] = A
    if p is not None:
        T[:3, 3] = p
    return T


def rot(axis: str, angle: float) -> np.ndarray:
    """The homogeneous rotation ``Rot(axis, angle)`` (4x4)."""
    return homogeneous(rotation(axis, angle))


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """The homogeneous translation ``Trans(x, y, z)`` (4x4)."""
    return homogeneous(p=(x, y, z))


def inverse_transform(T: np.ndarray) -> np.ndarray:
    """``T^-1 = [[A^T, -A^T p], [0, 1]]``."""
    A, p = T[:3, :3], T[:3, 3]
    return homogeneous(A.T, -A.T @ p)


def euler_zyz(phi: float, theta: float, psi: float) -> np.ndarray:
    """``Euler(phi, theta, psi) = Rot(z, phi) Rot(y, theta) Rot(z, psi)`` (3x3)."""
    return rotation("z", phi) @ rotation("y", theta) @ rotation("z", psi)


def inverse_euler_zyz(R: np.ndarray, phi_prev: float = 0.0) -> tuple[float, float, float]:
    """Euler z-y-z angles ``(phi, theta, psi)`` of ``R`` with ``theta`` in [0, pi].

    ``phi = atan2(R_12, R_02)``; ``psi`` then follows from the sum ``phi + psi`` (taken
    from the ``1 + cos(theta)`` terms) or the difference ``phi - psi`` (from the
    ``1 - cos(theta)`` terms), whichever is well conditioned, so the result reproduces
    ``R`` to rounding even next to the singular cases.  At ``theta = 0`` (only
    ``phi + psi`` is defined) and ``theta = pi`` (only ``phi - psi``) ``phi`` keeps the
    previous value ``phi_prev``.
    """
    R = np.asarray(R, dtype=float)
    s_theta = np.hypot(R[0, 2], R[1, 2])
    theta = float(np.arctan2(s_theta, R[2, 2]))
    phi = float(np.arctan2(R[1, 2], R[0, 2])) if s_theta > SINGULAR_TOL else float(phi_prev)
    if R[2, 2] >= 0:
        total = np.arctan2(R[1, 0] - R[0, 1], R[0, 0] + R[1, 1])
        psi = total - phi
    else:
        diff = np.arctan2(-(R[1, 0] + R[0, 1]), -(R[0, 0] - R[1, 1]))
        psi = phi - diff
    return phi, theta, _wrap(psi)


def rpy(phi: float, theta: float, psi: float) -> np.ndarray:
    """``RPY(phi, theta, psi) = Rot(z, phi) Rot(y, theta) Rot(x, psi)`` (3x3)."""
    return rotation("z", phi) @ rotation("y", theta) @ rotation("x", psi)


def inverse_rpy(R: np.ndarray, phi_prev: float = 0.0) -> tuple[float, float, float]:
    """RPY angles ``(phi, theta, psi)`` of ``R`` with ``theta`` in [-pi/2, pi/2].

    ``phi = atan2(R_10, R_00)``; ``psi`` follows from ``phi - psi`` (``1 + sin(theta)``
    terms) or ``phi + psi`` (``1 - sin(theta)`` terms), whichever is well conditioned.
    At ``theta = +-pi/2`` only ``phi -+ psi`` is defined and ``phi`` keeps ``phi_prev``.
    """
    R = np.asarray(R, dtype=float)
    c_theta = np.hypot(R[0, 0], R[1, 0])
    theta = float(np.arctan2(-R[2, 0], c_theta))
    phi = float(np.arctan2(R[1, 0], R[0, 0])) if c_theta > SINGULAR_TOL else float(phi_prev)
    if R[2, 0] <= 0:  # sin(theta) >= 0
        diff = np.arctan2(R[1, 2] - R[0, 1], R[1, 1] + R[0, 2])
        psi = phi - diff
    else:
        total = np.arctan2(-(R[1, 2] + R[0, 1]), R[1, 1] - R[0, 2])
        psi = total - phi
    return phi, theta, _wrap(psi)


def rodrigues(t: Sequence[float], phi: float) -> np.ndarray:
    """``Rot(t, phi) = C I + (1 - C) t t^T + S [t x]`` for a unit axis ``t`` (normalised here)."""
    t = np.asarray(t, dtype=float)
    norm = np.linalg.norm(t)
    if norm == 0:
        raise InvalidTransform("rodrigues: the rotation axis is the zero vector")
    t = t / norm
    c, s = np.cos(phi), np.sin(phi)
    return c * np.eye(3) + (1 - c) * np.outer(t, t) + s * skew(t)


def inverse_rodrigues(R: np.ndarray) -> tuple[np.ndarray, float]:
    """Axis ``t`` (unit) and angle ``phi`` in [0, pi] with ``rodrigues(t, phi) == R``.

    ``C = (trace - 1) / 2`` and ``S`` from the skew part (docs/THEORY.md §2.3).  For
    ``phi = 0`` any axis is valid and ``(0, 0, 1)`` is returned.  Where ``1 - C`` is
    small the skew part gives the axis accurately; near ``phi = pi`` the diagonal form
    ``t_i^2 = (A_ii - C) / (1 - C)`` does, with relative signs from the symmetric part
    and the overall sign from the skew part (both signs are valid at exactly ``pi``).
    """
    R = np.asarray(R, dtype=float)
    vee = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    s = np.linalg.norm(vee)
    phi = float(np.arctan2(s, c))
    if s == 0 and c > 0:
        return np.array([0.0, 0.0, 1.0]), 0.0
    if c > 0:
        t = vee / np.max(np.abs(vee))  # scaled first: |vee| may underflow when squared
        return t / np.linalg.norm(t), phi
    t_sq = np.clip((np.diag(R) - c) / (1.0 - c), 0.0, None)
    k = int(np.argmax(t_sq))
    t = np.empty(3)
    t[k] = np.sqrt(t_sq[k])
    sym = 0.5 * (R + R.T)
    for i in range(3):
        if i != k:
            t[i] = sym[i, k] / ((1.0 - c) * t[k])
    if vee[k] < 0:
        t = -t
    return t / np.linalg.norm(t), phi


def orientation_error(R_desired: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The orientation error ``phi t`` of ``R_desired R^T`` (inverse Rodrigues), base frame.

    Zero when the orientations agree; its direction is the axis that turns ``R`` into
    ``R_desired`` and its length the angle, as used by Cartesian controllers.
    """
    t, phi = inverse_rodrigues(np.asarray(R_desired) @ np.asarray(R).T)
    return phi * t


def _wrap(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


class TransformGraph:
    """Frames joined by known transforms (robot base, table, object, grip pose, camera...).

    Each :meth:`add` records the pose of ``child`` in ``parent``; :meth:`transform`
    closes the graph along any path (inverting edges as needed), so for example the
    grip pose in the robot base follows from base->table->object->grip, or from
    base->camera->object->grip.

    Example
    -------
    >>> g = TransformGraph()
    >>> g.add("base", "table", trans(1.0, 0.0, 0.0))
    >>> g.add("table", "object", trans(0.0, 0.5, 0.1))
    >>> g.transform("base", "object")[:3, 3].tolist()
    [1.0, 0.5, 0.1]
    """

    def __init__(self) -> None:
        self._edges: dict[str, dict[str, np.ndarray]] = {}

    @property
    def frames(self) -> list[str]:
        return list(self._edges)

    def add(self, parent: str, child: str, T: np.ndarray) -> None:
        """Record ``T``: the pose of frame ``child`` in frame ``parent``."""
        T = np.asarray(T, dtype=float)
        if T.shape != (4, 4):
            raise InvalidTransform(
                f"transform {parent}->{child}: expected a 4x4 matrix, got {T.shape}"
            )
        self._edges.setdefault(parent, {})[child] = T
        self._edges.setdefault(child, {})[parent] = inverse_transform(T)

    def transform(self, frame: str, target: str) -> np.ndarray:
        """The pose of ``target`` in ``frame`` along the shortest path of known transforms."""
        for name in (frame, target):
            if name not in self._edges:
                raise UnknownFrame(
                    f"frame '{name}' is not in the transformation graph; "
                    f"known frames: {', '.join(self.frames) or '(none)'}"
                )
        pose = {frame: np.eye(4)}
        queue = deque([frame])
        while queue:
            a = queue.popleft()
            if a == target:
                return pose[a]
            for b, T in self._edges[a].items():
                if b not in pose:
                    pose[b] = pose[a] @ T
                    queue.append(b)
        raise UnknownFrame(
            f"no chain of transforms joins frame '{frame}' to frame '{target}'; add the "
            "missing transform with TransformGraph.add"
        )
