"""FMU export: FMI 2.0 and 3.0, Model Exchange and Co-Simulation in one archive.

The FMI API is written once per version in C (``runtime/``), behind one small
``model.h`` interface; each export generates only ``config.h``, ``model.c`` and the
CasADi kernels of the exported partition (f, g and their forward/reverse
sensitivities, or F, G), all described by one variable table from which the
modelDescription.xml is written too.  Entry point: :func:`export_fmu`
(``mbd fmu MODEL --fmi 2|3 [--part plant|controller|loop] [--step S] [--integrator
rk4|dopri5] -o MODEL.fmu``).

What each part provides:

- plant: Model Exchange (unless its derivatives switch without declared events:
  if_else, comparisons, sign...) and Co-Simulation with fixed-step RK4 sub-steps or
  the error-controlled Dormand-Prince integrator, directional (and FMI 3 adjoint)
  derivatives, FMU state get/set/serialize; a plant with state events
  (:mod:`mbd.events`) adds its event indicators, modes and event iteration (a cycle of
  mode sets resolved by MIL's rule, :meth:`mbd.event_simulation._Run.resolve_cycle`) to
  Model Exchange (time events as ``nextEventTime``), and its Co-Simulation locates the state
  events inside a step and ends steps on the time events' instants
  (:mod:`~mbd.codegen.fmu.events` has its kernel functions);
- controller: Co-Simulation stepping whole sample periods;
- loop: plant and controller as one Co-Simulation FMU, reproducing the MIL simulation.

Public API (each name is imported on first use):

- :func:`export_fmu` (:mod:`~mbd.codegen.fmu.export`): write and validate an ``.fmu``;
- :func:`variable_table` and :class:`VariableTable` (:mod:`~mbd.codegen.fmu.variables`):
  the one table the XML, the C tables and the checks derive from;
- :func:`validate` (every problem of an archive, fmpy's checks and mbd's: binary,
  exported symbols, start values against the model's) and :func:`check_fmu` (raise if
  there is any), in :mod:`~mbd.codegen.fmu.validation`;
- errors (:mod:`~mbd.codegen.fmu.errors`): :class:`FmuError` and its children
  :class:`FmuValidationError`, :class:`UnsupportedFeature`.

Example
-------
>>> from mbd.catalog import load
>>> from mbd.codegen.fmu import variable_table
>>> table = variable_table(load("dc_motor"), "plant")
>>> table.model_identifier, [v.name for v in table.variables][:4]
('dc_motor', ['time', 'motor_inductor_i', 'load_phi', 'load_w'])
"""

from mbd._lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "mbd.codegen.fmu.export": ["export_fmu"],
        "mbd.codegen.fmu.variables": ["VariableTable", "variable_table"],
        "mbd.codegen.fmu.validation": ["check_fmu", "validate"],
        "mbd.codegen.fmu.errors": [
            "FmuError",
            "FmuValidationError",
            "UnsupportedFeature",
        ],
    },
)
