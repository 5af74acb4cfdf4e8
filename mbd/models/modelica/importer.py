"""Import a Modelica class as a :class:`~mbd.system.System` (load, translate, flatten).

The System's inputs and outputs are the class's top-level ``input`` and ``output``
variables; every other variable (states, algebraic variables) is an output of the
continuous partition but not of the System, so a simulation records all of them.  The
metadata holds what later stages need:

- ``paths``: IR name -> Modelica name (``inertia3_w`` -> ``inertia3.w``);
- ``duration``: the ``experiment`` annotation's stop time, when it has one;
- ``modelica``: the class, the ``experiment`` annotation, the parameters evaluated
  before simulation (constants of the model), the relations decided before simulation
  and the asserts that the IR does not check.
"""

from __future__ import annotations

import fnmatch
import os
from collections.abc import Sequence

from mbd.models.flatten import flatten
from mbd.models.modelica.dae import DaeDocument
from mbd.models.modelica.errors import ModelicaError
from mbd.models.modelica.library import experiment, load_dae_json, parse_class_spec
from mbd.models.modelica.translate import TIME_STATE, modelica_ir_name, translate
from mbd.system import System

__all__ = ["import_class", "is_modelica_spec"]


def is_modelica_spec(spec: str) -> bool:
    """Whether a MODEL argument names a Modelica class (``A.B.C`` or ``File.mo:Name``)."""
    if ".mo:" in spec or spec.endswith(".mo"):
        return True
    return "." in spec and not spec.endswith(".json") and all(
        part.isidentifier() for part in spec.split(".")
    )


def import_class(
    spec: str,
    *,
    modelica_path: Sequence[str | os.PathLike] = (),
    name: str | None = None,
    variables: Sequence[str] | None = None,
) -> System:
    """The System of a Modelica class.

    Parameters
    ----------
    spec:
        ``Package.Class`` on the Modelica path, or ``path/File.mo:Class``.
    modelica_path:
        Modelica path entries searched before ``MODELICAPATH``'s.
    name:
        The System's name (a C identifier); default: the class's last name part.
    variables:
        Modelica names or patterns (``inertia*.w``) of the variables recorded as
        partition outputs; default all of them.

    Raises
    ------
    ModelicaError
        ClassNotFound, ModelicaSourceError, UnsupportedConstruct, DaeFormatError, with
        the file and the line.
    ModelingError
        From flattening (unbalanced, singular, nonlinear loop), naming the variables.
    """
    cls = parse_class_spec(spec, modelica_path)
    dae = DaeDocument(load_dae_json(cls), cls.name)
    tr = translate(dae)
    observed = tr.observed
    if variables is not None:
        chosen = []
        for pattern in variables:
            hits = [ir for ir in observed if fnmatch.fnmatchcase(tr.names[ir], pattern)
                    or fnmatch.fnmatchcase(ir, pattern)]  # fmt: skip
            if not hits:
                raise ModelicaError(
                    f"class '{cls.name}' has no variable matching '{pattern}'; it has: "
                    + ", ".join(tr.names[ir] for ir in observed[:12])
                    + (", ..." if len(observed) > 12 else "")
                )
            chosen += hits
        observed = list(dict.fromkeys(chosen))
    top_outputs = {n for n, c in tr.component.subcomponents.items() if type(c).__name__ == "RealOutput"}
    system = flatten(
        tr.component,
        name or modelica_ir_name(cls.name.rsplit(".", 1)[-1]),
        observe=[ir for ir in observed if ir not in top_outputs],
        description=f"Modelica class {cls.name}",
        prune_states=False,
    )
    paths = dict(system.metadata.get("paths", {}))
    paths.update({ir: tr.names[ir] for ir in observed if ir in tr.names})
    paths[TIME_STATE] = "time"
    exp = experiment(cls)
    meta = dict(system.metadata)
    meta["paths"] = paths
    if exp.get("StopTime", 0) > exp.get("StartTime", 0):
        meta["duration"] = exp["StopTime"] - exp.get("StartTime", 0.0)
    meta["modelica"] = {
        "class": cls.name,
        "file": str(cls.file),
        "experiment": exp,
        "constants": tr.constants,
        "decided": tr.decided,
        "unchecked_asserts": tr.unchecked_asserts,
    }
    if exp.get("StartTime", 0.0) != 0.0:
        raise ModelicaError(
            f"class '{cls.name}': experiment StartTime = {exp['StartTime']:g}; mbd simulates "
            f"from t = 0 only"
        )
    return System(
        system.name,
        parameters=system.parameters,
        continuous=system.continuous,
        discrete=system.discrete,
        outputs=system.output_names,
        description=system.description,
        metadata=meta,
    )
