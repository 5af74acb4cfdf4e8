"""Standard Denavit-Hartenberg links with inertials, motor and friction data.

Theory and sources: docs/THEORY.md §3.1.

A link's transform is ``T(i-1, i) = Rot(z, theta) Trans(z, d) Trans(x, a) Rot(x, alpha)``
with ``theta = q + offset`` for a rotational joint and ``d = q + offset`` for a
translational one.  Inertial data follow Robotics Toolbox for Python: mass ``m``, the
centre of mass ``r`` and the inertia ``I`` about the centre of mass, both in the link's
own frame i; ``Jm`` motor inertia, ``G`` gear ratio, ``B`` motor viscous friction and
``Tc = (Tc+, Tc-)`` motor Coulomb friction (both referred to the motor side).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import casadi as ca
import numpy as np

from mbd.system import ModelError

__all__ = ["DHLink", "InvalidLink", "dh_transform"]


class InvalidLink(ModelError):
    """A DH link whose data cannot describe a physical link."""


def _inertia_matrix(I: Any) -> np.ndarray:
    a = np.asarray(I, dtype=float)
    if a.shape == (3, 3):
        return a
    if a.shape == (3,):
        return np.diag(a)
    if a.shape == (6,):  # Robotics Toolbox order: Ixx Iyy Izz Ixy Iyz Ixz
        xx, yy, zz, xy, yz, xz = a
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    raise InvalidLink(f"inertia {I!r}: give a 3x3 matrix, 3 principal or 6 (xx yy zz xy yz xz)")


@dataclass(frozen=True)
class DHLink:
    """One standard-DH link with its joint (``"R"`` rotational, ``"P"`` translational).

    Parameters
    ----------
    joint:
        ``"R"`` (variable ``theta``) or ``"P"`` (variable ``d``).
    d, a, alpha, theta:
        DH parameters; the one that is the joint variable is ignored.
    offset:
        Added to ``q`` to give the joint variable (``theta`` or ``d``).
    m, r, I:
        Mass [kg], centre of mass in frame i [m], inertia about the centre of mass in
        frame i [kg m^2] (3x3, 3 principal values, or 6 as ``xx yy zz xy yz xz``).
    Jm, G, B, Tc:
        Motor inertia [kg m^2], gear ratio, motor viscous friction [N m s/rad] and motor
        Coulomb friction ``(Tc+, Tc-)`` [N m], all motor side.
    qlim:
        Joint range ``(min, max)`` or ``None``.
    """

    joint: Literal["R", "P"] = "R"
    d: float = 0.0
    a: float = 0.0
    alpha: float = 0.0
    theta: float = 0.0
    offset: float = 0.0
    m: float = 0.0
    r: Sequence[float] = (0.0, 0.0, 0.0)
    I: Any = field(default=(0.0, 0.0, 0.0))
    Jm: float = 0.0
    G: float = 1.0
    B: float = 0.0
    Tc: Sequence[float] = (0.0, 0.0)
    qlim: Sequence[float] | None = None

    def __post_init__(self) -> None:
        if self.joint not in ("R", "P"):
            raise InvalidLink(f"joint type {self.joint!r}: use 'R' (rotational) or 'P'")
        try:
            inertia = _inertia_matrix(self.I)
        except ValueError as exc:
            raise InvalidLink(str(exc)) from None
        object.__setattr__(self, "I", inertia)
        object.__setattr__(self, "r", np.asarray(self.r, dtype=float).reshape(3))
        object.__setattr__(self, "Tc", tuple(float(v) for v in self.Tc))
        if self.m < 0:
            raise InvalidLink(f"mass {self.m} kg is negative")
        if not np.allclose(inertia, inertia.T):
            raise InvalidLink(f"inertia {inertia.tolist()} is not symmetric")
        if np.linalg.eigvalsh(inertia).min() < -1e-12:
            raise InvalidLink(f"inertia {inertia.tolist()} is not positive semidefinite")
        if len(self.Tc) != 2:
            raise InvalidLink(f"Tc {self.Tc}: give (Tc+, Tc-)")
        if self.qlim is not None and not (len(self.qlim) == 2 and self.qlim[0] <= self.qlim[1]):
            raise InvalidLink(f"joint range {self.qlim}: give (min, max) with min <= max")

    @property
    def revolute(self) -> bool:
        return self.joint == "R"

    @property
    def unit(self) -> str:
        """Unit of the joint variable."""
        return "rad" if self.revolute else "m"

    @property
    def effort_unit(self) -> str:
        """Unit of the joint's generalised force."""
        return "N m" if self.revolute else "N"

    def transform(self, q: Any) -> ca.SX:
        """``T(i-1, i)`` for joint value ``q`` (CasADi SX/MX/DM or a number)."""
        if self.revolute:
            return dh_transform(q + self.offset, self.d, self.a, self.alpha)
        return dh_transform(self.theta, q + self.offset, self.a, self.alpha)


def dh_transform(theta: Any, d: Any, a: Any, alpha: Any) -> Any:
    """``Rot(z, theta) Trans(z, d) Trans(x, a) Rot(x, alpha)`` as a 4x4 CasADi matrix."""
    ct, st = ca.cos(theta), ca.sin(theta)
    ca_, sa = np.cos(alpha), np.sin(alpha)
    # exact zeros for the usual twists keep the expressions small
    ca_, sa = (
        (round(ca_) if abs(ca_ - round(ca_)) < 1e-15 else ca_),
        (round(sa) if abs(sa - round(sa)) < 1e-15 else sa),
    )
    return ca.vertcat(
        ca.horzcat(ct, -st * ca_, st * sa, a * ct),
        ca.horzcat(st, ct * ca_, -ct * sa, a * st),
        ca.horzcat(0, sa, ca_, d),
        ca.horzcat(0, 0, 0, 1),
    )
