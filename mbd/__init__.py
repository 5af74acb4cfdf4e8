"""mbd: model-based design for robot and vehicle control.

Symbolic models (:mod:`mbd.models`) flatten to one causal IR (:class:`System`); every
later stage (code generation, FMUs, SIL, HIL, robust analysis) reads only that.  The
formulas each module implements, and their published sources, are in ``docs/THEORY.md``.

Public API (each name is imported on first use, so ``import mbd`` stays fast):

- the IR (:mod:`mbd.system`): :class:`System`, its partitions :class:`Continuous` (the
  plant) and :class:`Discrete` (the sampled controller), :class:`Parameter`,
  :class:`Signal`; :class:`ModelError`, the base of every error in the user's model, and
  :class:`InconsistentSystem`; its read-only :class:`Metadata` (:mod:`mbd.metadata`) with
  default input series as :class:`Stimulus`;
- MIL simulation (:mod:`mbd.simulation`): :func:`simulate`, :class:`SimulationResult`,
  :class:`SimulationError`;
- the model library (:mod:`mbd.catalog`): :func:`load` a model by name, :data:`CATALOG`,
  :class:`UnknownModel`;
- :class:`MbdError` (:mod:`mbd.errors`), the root of every exception mbd raises.

The stages are subpackages, each with its own API: :mod:`mbd.models` (components,
flattening; ``robots``, ``vehicles``), :mod:`mbd.analysis`, :mod:`mbd.planning`,
:mod:`mbd.codegen` (and ``codegen.fmu``), :mod:`mbd.targets.posix`, :mod:`mbd.sil`,
:mod:`mbd.hil`, :mod:`mbd.demo`; :mod:`mbd.cli` is the ``mbd`` command.

Example
-------
>>> import mbd
>>> loop = mbd.load("dc_motor_speed_pi")
>>> [s.name for s in loop.inputs], [s.name for s in loop.outputs], loop.discrete.Ts
(['w_ref'], ['w', 'i'], 0.001)
>>> run = mbd.simulate(loop, 0.5, inputs={"w_ref": 10.0})
>>> round(float(run["w"][-1]), 2)
10.0
"""

from mbd._lazy import lazy_exports

__version__ = "0.1.0"

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "mbd.system": [
            "Continuous",
            "Discrete",
            "InconsistentSystem",
            "ModelError",
            "Parameter",
            "Signal",
            "System",
        ],
        "mbd.metadata": ["Metadata", "Stimulus"],
        "mbd.simulation": ["SimulationError", "SimulationResult", "simulate"],
        "mbd.catalog": ["CATALOG", "UnknownModel", "load"],
        "mbd.errors": ["MbdError"],
    },
)
