"""Modelica-like modeling: components, connectors, flattening to the System IR.

The semantics and the flattening algorithms, with their sources, are in docs/THEORY.md §1.

Public API:

- :class:`Component` with :func:`der` (:mod:`~mbd.models.component`): parameters,
  variables, equations, sub-components, ``connect()``;
- the connectors (:mod:`~mbd.models.connectors`): :class:`Connector`, :class:`Pin`,
  :class:`RotationalFlange`, :class:`TranslationalFlange`, :class:`RealInput`,
  :class:`RealOutput`;
- :func:`flatten` (:mod:`~mbd.models.flatten`), which turns a component tree into a
  :class:`mbd.system.System`, and :func:`ir_name`, the IR name of a dotted path;
- events in equations (:mod:`~mbd.models.relations`): held relations (``if_else``,
  ``abs_``, ``sign``, ``min_``, ``max_``), ``no_event``, ``pre``, and the actions
  ``reinit``/``assign`` of ``Component.when``, with ``Component.mode_variable`` and
  ``Component.mode_equation``; flattening emits the event partition of
  :mod:`mbd.events` (:mod:`~mbd.models.event_flattening`);
- the errors (:mod:`~mbd.models.errors`), all :class:`ModelingError`:
  :class:`DeclarationError`, :class:`IncompatibleConnectors`, :class:`UnitMismatch`,
  :class:`UnknownModifier`, :class:`UnconnectedInput`, :class:`UnbalancedModel`,
  :class:`StructurallySingular`, :class:`NonlinearLoop`, :class:`MultirateError`,
  :class:`InitializationError`.

The standard library lives in :mod:`mbd.models.library` (rotational, translational,
electrical, blocks, friction), the robot arms in :mod:`mbd.models.robots` and the
vehicles in :mod:`mbd.models.vehicles`; library models with events in
:mod:`mbd.models.hybrid` (written in the event IR) and :mod:`mbd.models.hybrid_components`
(written as components).

Example: a voltage-driven DC motor with its speed as the output.

>>> from mbd.models import Component, RealInput, RealOutput, flatten
>>> from mbd.models.library.electrical import DCMotor, Ground, VoltageSource
>>> from mbd.models.library.rotational import SpeedSensor
>>> class Bench(Component):
...     def build(self):
...         self.u = RealInput("V")                 # a system input
...         self.w = RealOutput("rad/s")            # a system output
...         self.src, self.gnd = VoltageSource(), Ground()
...         self.motor = DCMotor(R=1.2, k=0.06)     # modifiers override parameters
...         self.sensor = SpeedSensor()
...         self.connect(self.u, self.src.u)
...         self.connect(self.src.p, self.motor.p)
...         self.connect(self.src.n, self.motor.n)
...         self.connect(self.src.n, self.gnd.p)
...         self.connect(self.motor.flange, self.sensor.flange)
...         self.connect(self.sensor.w, self.w)
>>> sys = flatten(Bench())
>>> [s.name for s in sys.states]
['motor_inductor_i', 'motor_rotor_w']
>>> sys.parameter("motor_R").value
1.2
"""

from mbd.models.component import Component, der
from mbd.models.connectors import (
    Connector,
    Pin,
    RealInput,
    RealOutput,
    RotationalFlange,
    TranslationalFlange,
)
from mbd.models.errors import (
    DeclarationError,
    IncompatibleConnectors,
    InitializationError,
    ModelingError,
    MultirateError,
    NonlinearLoop,
    StructurallySingular,
    UnbalancedModel,
    UnconnectedInput,
    UnitMismatch,
    UnknownModifier,
)
from mbd.models.flatten import flatten, ir_name

__all__ = [
    "Component",
    "Connector",
    "DeclarationError",
    "IncompatibleConnectors",
    "InitializationError",
    "ModelingError",
    "MultirateError",
    "NonlinearLoop",
    "Pin",
    "RealInput",
    "RealOutput",
    "RotationalFlange",
    "StructurallySingular",
    "TranslationalFlange",
    "UnbalancedModel",
    "UnconnectedInput",
    "UnitMismatch",
    "UnknownModifier",
    "der",
    "flatten",
    "ir_name",
]
