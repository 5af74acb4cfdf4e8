"""The library catalog: every named model that ``mbd models`` lists.

Each entry maps a model name to the factory that builds its :class:`~mbd.system.System`
(``"module:function"``, imported only when that model is asked for) and one line of
description.  Library packages add their models here.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from mbd.system import ModelError, System

__all__ = ["CATALOG", "Entry", "UnknownModel", "load"]


class UnknownModel(ModelError):
    """A model name that the catalog does not have."""


@dataclass(frozen=True)
class Entry:
    factory: str
    summary: str


CATALOG: dict[str, Entry] = {}

# component models (mbd/models)
CATALOG["dc_motor"] = Entry(
    "mbd.models.dc_motor:dc_motor",
    "DC motor (R, L, k, J, b) driving a load inertia through a gear, with Stribeck friction",
)
CATALOG["dc_motor_speed_pi"] = Entry(
    "mbd.models.dc_motor:dc_motor_speed_pi",
    "dc_motor under a sampled (1 ms) speed PI with anti-windup and voltage limits",
)
CATALOG["msl_dc_motor_speed_pi"] = Entry(
    "mbd.models.modelica.msl_drive:msl_dc_motor_speed_pi",
    "the DC motor drive built from MSL 4.1.0 components under the sampled speed PI (MSL needed)",
)
CATALOG["msl_dc_motor_speed_pi_ct"] = Entry(
    "mbd.models.modelica.msl_drive:msl_dc_motor_speed_pi_ct",
    "the same MSL drive under the continuous speed PI, for Gamma sweeps (MSL needed)",
)

# models with state events (mbd/models/hybrid.py)
CATALOG["bouncing_ball"] = Entry(
    "mbd.models.hybrid:bouncing_ball",
    "ball bouncing on a floor (restitution e): impacts as state events with re-initialisation",
)
CATALOG["stick_slip"] = Entry(
    "mbd.models.hybrid:stick_slip",
    "mass on a spring on a moving belt, Coulomb friction with stiction: stick-slip cycles",
)
CATALOG["backlash_drive"] = Entry(
    "mbd.models.hybrid_components:backlash_drive",
    "motor -> gear -> elastic backlash -> load: contact at the gap's edges as state events",
)
CATALOG["scara_stiction"] = Entry(
    "mbd.models.robots.library:scara_stiction_plant",
    "the scara plant with stiction: each joint stuck or sliding (BearingFriction modes)",
)
CATALOG["puma560_stiction"] = Entry(
    "mbd.models.robots.library:puma560_stiction_plant",
    "the puma560 plant with stiction: each joint stuck or sliding (BearingFriction modes)",
)

# vehicles (mbd/models/vehicles)
CATALOG["ackermann_bus"] = Entry(
    "mbd.models.vehicles.bus:ackermann_bus",
    "track-guided O 305 city bus (Ackermann benchmark), uncertain mass and speed",
)
CATALOG["car"] = Entry(
    "mbd.models.vehicles.car:car",
    "passenger car, single-track lateral dynamics (linear or Pacejka tyres)",
)
CATALOG["unicycle"] = Entry(
    "mbd.models.vehicles.mobile_robots:unicycle", "unicycle kinematic mobile robot"
)
CATALOG["diff_drive"] = Entry(
    "mbd.models.vehicles.mobile_robots:diff_drive",
    "differential-drive robot: wheel speeds with limits, unicycle kinematics",
)
CATALOG["diff_drive_tracking"] = Entry(
    "mbd.models.vehicles.tracking:diff_drive_tracking",
    "differential drive tracking a reference robot, sampled Lyapunov controller (10 ms)",
)
CATALOG["eps"] = Entry(
    "mbd.models.vehicles.eps:eps",
    "electric power steering (Parmar-Hung data) with boost-curve torque assist, 1 ms",
)
CATALOG["eps_lane_keeping"] = Entry(
    "mbd.models.vehicles.eps:eps_lane_keeping",
    "car steered by a steer-by-wire EPS: lane keeping, yaw stabilisation, angle loop",
)
CATALOG["ackermann_bus_eps"] = Entry(
    "mbd.models.vehicles.bus_steering:ackermann_bus_eps",
    "O 305 guided bus, steer-by-wire actuator: 10 ms lateral guidance + angle servo",
)
CATALOG["puma560"] = Entry(
    "mbd.models.robots.library:puma560_plant",
    "Unimation Puma 560 arm, 6R rigid-body dynamics with armature and friction",
)
CATALOG["stanford"] = Entry(
    "mbd.models.robots.library:stanford_plant",
    "Stanford arm, RRTRRR rigid-body dynamics with armature",
)
CATALOG["scara"] = Entry(
    "mbd.models.robots.library:scara_plant",
    "4-DOF RRTR SCARA (Adept Cobra s600 geometry), dynamics with armature and friction",
)
CATALOG["scara_pick_place"] = Entry(
    "mbd.models.robots.pick_place:scara_pick_place",
    "SCARA pick-and-place: DC drives + arm, 1 ms computed-torque feed-forward + cascades",
)
CATALOG["puma560_computed_torque"] = Entry(
    "mbd.models.robots.pick_place:puma560_computed_torque",
    "Puma 560 rigid-body plant under 1 ms discrete computed torque, joint-space motion",
)

# robust Gamma-stability examples (mbd/models/gamma_examples.py), closed loops
CATALOG["gamma_seed"] = Entry(
    "mbd.models.gamma_examples:gamma_seed",
    "worked example W(s) = 1/((39 + 2 q1) s^3 + 54 s^2 + (14.5 + q1) s + 1), q1 in [0, 1]",
)
CATALOG["ackermann_bus_guidance"] = Entry(
    "mbd.models.gamma_examples:ackermann_bus_guidance",
    "O 305 bus under lateral guidance (closed loop), uncertain mass and speed",
)
CATALOG["joint_servo_pid"] = Entry(
    "mbd.models.gamma_examples:joint_servo_pid",
    "robot joint DC-motor servo, PID position loop, uncertain payload inertia and friction",
)

# planning (mbd/planning)
CATALOG["diff_drive_planned"] = Entry(
    "mbd.planning.closed_loops:diff_drive_planned",
    "differential drive tracking an RRT path across the cluttered standard map",
)


def load(name: str, **kwargs) -> System:
    """Build the library model ``name`` as a System.

    A Modelica class (``Package.Class`` on the Modelica path, or ``File.mo:Class``) is
    imported through :func:`mbd.models.modelica.import_class` (``modelica_path=`` adds
    path entries).
    """
    from mbd.models.modelica.importer import import_class, is_modelica_spec

    if name not in CATALOG and is_modelica_spec(name):
        return import_class(name, **kwargs)
    kwargs.pop("modelica_path", None)
    try:
        entry = CATALOG[name]
    except KeyError:
        raise UnknownModel(
            f"no library model '{name}'; `mbd models` lists them: {', '.join(sorted(CATALOG))}"
        ) from None
    module, func = entry.factory.split(":")
    return getattr(importlib.import_module(module), func)(**kwargs)
