"""Generated code as deployed: the parameter values it starts with, against the model's.

A real-time target calls only ``<model>_init()``, so the defaults that function writes are
the parameters the controller runs with until someone calibrates it.  SIL therefore does
not set them: :func:`compare_parameters` reads back every value the code holds after
``init()`` (by name, through the code: ``<model>_get_param`` and ``<model>_param_names``)
and compares it with the model's value, exactly, since the generator writes each default
as the shortest decimal that reads back as the model's double.
:class:`DeployedController` runs the compiled controller from those defaults, setting only
the parameters a scenario overrides.  HIL reads the same values from the target
executable (``<model>_rt --info``).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from dataclasses import asdict, dataclass

import numpy as np

from mbd.codegen import CompiledController
from mbd.system import System

__all__ = ["DeployedController", "ParameterVerdict", "compare_parameters"]


@dataclass(frozen=True)
class ParameterVerdict:
    """One tunable parameter: the value the deployed code starts with and the model's.

    ``code`` is None when the code holds no parameter of that name, ``model`` is None when
    the code holds one that is not a tunable parameter of the model.
    """

    name: str
    passed: bool
    model: float | None
    code: float | None
    source: str  # where the code's value was read, e.g. "scara_init()"

    @property
    def kind(self) -> str:
        return "parameter"

    @property
    def detail(self) -> str:
        """What was compared, with both values (without the parameter's name)."""
        if self.code is None:
            return f"the model's value is {self.model!r}; {self.source} holds none"
        if self.model is None:
            return f"{self.source} holds {self.code!r}; the model has no such tunable parameter"
        if self.passed:
            return f"{self.source} holds {self.code!r}, equal to the model's value"
        rel = (self.code - self.model) / abs(self.model) if self.model else math.inf
        return (
            f"{self.source} holds {self.code!r}, the model's value is {self.model!r} "
            f"(relative difference {rel:+.3e})"
        )

    @property
    def message(self) -> str:
        """One line for people: the parameter, what differs, both values."""
        return f"parameter '{self.name}': {self.detail}"

    def to_dict(self) -> dict:
        return {**asdict(self), "kind": self.kind, "message": self.message}


def compare_parameters(
    system: System, held: Mapping[str, float], source: str
) -> list[ParameterVerdict]:
    """Compare the tunable parameters ``held`` by the code (name -> value) with ``system``.

    Every tunable parameter of the model must be held with its exact value, and the code
    must hold no other; the verdicts are in model order, unknown names last.  Constant
    parameters are folded into the kernels and checked where the code is run
    (:meth:`mbd.codegen.CompiledController.start`).
    """
    tunable = {p.name: float(p.value) for p in system.parameters if p.tunable}
    out = []
    for name, model in tunable.items():
        code = held.get(name)
        code = None if code is None else float(code)
        out.append(ParameterVerdict(name, code is not None and code == model, model, code, source))
    for name, code in held.items():
        if name not in tunable:
            out.append(ParameterVerdict(name, False, None, float(code), source))
    return out


class DeployedController:
    """The compiled controller started as the target starts it, for the simulation loop.

    ``reset`` calls ``<model>_init()`` and sets only the parameters in ``overridden``
    (:meth:`~mbd.codegen.CompiledController.start`); the discrete states keep the start
    values ``init()`` writes, so a changed start value shows in the state comparison of
    the first sample.  ``starts`` (state name -> value) replace the values ``init()``
    writes for those states: a sweep over a parameter their start is bound to, where code
    generated at each value would hold them.
    """

    def __init__(
        self,
        ctrl: CompiledController,
        overridden: Collection[str] = (),
        starts: Mapping[str, float] | None = None,
    ) -> None:
        self.ctrl = ctrl
        self.overridden = frozenset(overridden)
        names = [s["name"] for s in ctrl.context["states"]]
        unknown = sorted(set(starts or {}) - set(names))
        if unknown:
            raise ValueError(f"the code of '{ctrl.name}' has no state '{unknown[0]}'")
        self.starts = {names.index(k): float(v) for k, v in (starts or {}).items()}

    def reset(self, z0: np.ndarray, p: np.ndarray) -> None:
        """Start from ``init()``; ``z0`` is the model's start, which the code must have."""
        self.ctrl.start(p, self.overridden)
        if self.starts:
            z = np.array(self.ctrl.z, dtype=float)
            z[list(self.starts)] = list(self.starts.values())
            self.ctrl.z = z

    def step(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.ctrl.step(u)
