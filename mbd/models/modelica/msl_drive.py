"""The worked example of a Modelica plant under a controller written in mbd: the DC motor
drive of ``DCMotorDrive.mo`` (next to this module; motor, gear, load inertia and
Stribeck friction built from MSL 4.1.0 components, the same drive as mbd's
:mod:`mbd.models.dc_motor`) under mbd's speed PI.

- ``msl_dc_motor_speed_pi``: the sampled PI (1 ms, anti-windup, +-24 V), for C code,
  SIL and HIL;
- ``msl_dc_motor_speed_pi_ct``: the continuous PI with the same gains, the closed loop
  in one partition for a Gamma sweep (``mbd gamma ... --uncertain plant_load_J=LO:HI``).

Both need the MSL on the Modelica path (``MODELICAPATH``); without it they fail with
:class:`~mbd.models.modelica.ClassNotFound`, saying so.
"""

from __future__ import annotations

from pathlib import Path

from mbd.models.component import Component
from mbd.models.connectors import RealInput, RealOutput
from mbd.models.flatten import flatten
from mbd.models.library.blocks import PI, DiscretePI
from mbd.models.modelica.errors import ClassNotFound
from mbd.models.modelica.importer import import_component
from mbd.models.modelica.library import parse_class_spec
from mbd.system import System

__all__ = ["DRIVE_CLASS", "MslSpeedLoop", "msl_dc_motor_speed_pi", "msl_dc_motor_speed_pi_ct"]

#: The Modelica drive: a ``File.mo:Class`` spec.
DRIVE_CLASS = f"{Path(__file__).with_name('DCMotorDrive.mo')}:DCMotorDrive.Drive"
#: The speed PI of mbd's dc_motor_speed_pi: gain, integral and tracking time, limits.
PI_SETTINGS = {"k": 0.8, "Ti": 0.05, "Tt": 0.02, "u_min": -24.0, "u_max": 24.0}


class MslSpeedLoop(Component):
    """The MSL drive (``plant``) under a speed PI (``pi``): sampled at ``Ts`` seconds, or
    continuous when ``Ts`` is None."""

    def __init__(self, Ts: float | None = 1e-3, **modifiers) -> None:
        self.Ts = Ts
        super().__init__(**modifiers)

    def build(self) -> None:
        self.w_ref = RealInput("rad/s", "load speed reference", start=20.0, min=-100.0, max=100.0)
        self.w = RealOutput("rad/s", "load speed", min=-100.0, max=100.0)
        self.i = RealOutput("A", "armature current")
        try:  # the drive's own file is here; its components come from the MSL
            parse_class_spec("Modelica.Units.SI")
        except ClassNotFound as exc:
            raise ClassNotFound(f"the MSL drive of this model needs the MSL 4.1.0: {exc}") from None
        self.plant = import_component(DRIVE_CLASS)
        units = {"unit_in": "rad/s", "unit_out": "V"}
        self.pi = (
            PI(**units, **PI_SETTINGS)
            if self.Ts is None
            else DiscretePI(self.Ts, **units, **PI_SETTINGS)
        )
        self.connect(self.w_ref, self.pi.r)
        self.connect(self.plant.w, self.pi.y_m)
        self.connect(self.pi.u, self.plant.u)
        self.connect(self.plant.w, self.w)
        self.connect(self.plant.i, self.i)


def msl_dc_motor_speed_pi(**modifiers) -> System:
    """The MSL drive under the sampled (1 ms) speed PI."""
    return flatten(
        MslSpeedLoop(**modifiers),
        "msl_dc_motor_speed_pi",
        description="MSL 4.1.0 DC motor drive (DCMotorDrive.mo) under mbd's sampled speed PI",
    )


def msl_dc_motor_speed_pi_ct(**modifiers) -> System:
    """The MSL drive under the continuous speed PI (one partition, for Gamma analysis)."""
    return flatten(
        MslSpeedLoop(Ts=None, **modifiers),
        "msl_dc_motor_speed_pi_ct",
        description="MSL 4.1.0 DC motor drive under mbd's continuous speed PI",
    )
