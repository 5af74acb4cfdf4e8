"""Robot arms: kinematics, inverse geometry, Lagrange and Newton-Euler dynamics, library.

``RobotArm`` wraps a standard DH table with inertials; ``puma560()``, ``stanford()`` and
``scara()`` are the library robots (each also a plant System through ``arm.plant()``).
The formulas and their sources are in docs/THEORY.md §2-9.

Public API:

- arms: :class:`RobotArm` (kinematics, Jacobians, inverse kinematics, dynamics as NumPy
  and CasADi functions, ``plant()``) from :class:`DHLink` tables
  (:mod:`~mbd.models.robots.arm`, :mod:`~mbd.models.robots.dh`); the library robots
  :func:`puma560`, :func:`scara`, :func:`stanford` (:mod:`~mbd.models.robots.library`);
  :class:`InvalidJointValues`, and :class:`OutOfWorkspace` when no joint values reach a
  pose (:mod:`~mbd.models.robots.inverse_geometry`);
- the Lagrange form :class:`LagrangeDynamics` (``D_ij``, ``D_ijk``, ``D_i`` in SymPy,
  :mod:`~mbd.models.robots.lagrange`); an arm as a component with joint flanges,
  :class:`ArmComponent` (:mod:`~mbd.models.robots.component`);
- poses: :class:`TransformGraph` (:mod:`~mbd.models.robots.transforms`, with the Euler,
  RPY and Rodrigues functions);
- trajectories with continuous acceleration (:mod:`~mbd.models.robots.trajectory`):
  :func:`plan_joint_motion`, :func:`plan_cartesian_motion`, sampled as a
  :class:`Trajectory`; :class:`TrajectoryError`;
- control: :func:`computed_torque_loop` (:mod:`~mbd.models.robots.computed_torque`); the
  DC drive :class:`DCDrive`, its :class:`CascadeGains` and the cascade
  :func:`servo_loop` (:mod:`~mbd.models.robots.servo`);
- the cascade's design (:mod:`~mbd.models.robots.servo_tuning`, imported on first use
  because it loads python-control): :func:`tune_cascade` for a :class:`ServoSpec`,
  giving a :class:`ServoDesign`; :class:`TuningError`.

Example
-------
>>> import numpy as np
>>> from mbd.models.robots import scara
>>> arm = scara()
>>> q = [0.3, -0.5, -0.1, 0.2]
>>> T = arm.forward_kinematics(q)
>>> np.round(T[:3, 3], 4).tolist()
[0.58, 0.0414, 0.287]
>>> np.allclose(arm.inverse_kinematics(T, q_prev=q), q)
True
"""

from mbd._lazy import lazy_exports
from mbd.models.robots.arm import InvalidJointValues, RobotArm
from mbd.models.robots.component import ArmComponent
from mbd.models.robots.computed_torque import computed_torque_loop
from mbd.models.robots.dh import DHLink
from mbd.models.robots.inverse_geometry import OutOfWorkspace
from mbd.models.robots.lagrange import LagrangeDynamics
from mbd.models.robots.library import puma560, scara, stanford
from mbd.models.robots.servo import CascadeGains, DCDrive, servo_loop
from mbd.models.robots.trajectory import (
    Trajectory,
    TrajectoryError,
    plan_cartesian_motion,
    plan_joint_motion,
)
from mbd.models.robots.transforms import TransformGraph

_SERVO_DESIGN, __getattr__, __dir__ = lazy_exports(
    __name__,
    {"mbd.models.robots.servo_tuning": ["ServoDesign", "ServoSpec", "TuningError", "tune_cascade"]},
)

__all__ = [
    "ArmComponent",
    "CascadeGains",
    "DCDrive",
    "DHLink",
    "InvalidJointValues",
    "LagrangeDynamics",
    "OutOfWorkspace",
    "RobotArm",
    "Trajectory",
    "TrajectoryError",
    "TransformGraph",
    "computed_torque_loop",
    "plan_cartesian_motion",
    "plan_joint_motion",
    "puma560",
    "scara",
    "servo_loop",
    "stanford",
    *_SERVO_DESIGN,
]
