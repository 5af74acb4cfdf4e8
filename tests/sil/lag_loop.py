"""Test support: a first-order lag imported from Modelica, its start bound to a parameter
(``x(start = x0)``), under a sampling controller written in mbd; importable by name so
that a sweep's worker processes can build it again at each value."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from mbd.models.modelica import import_class
from mbd.system import Discrete, Signal, System

__all__ = ["LAG", "TS", "LagLoop"]

LAG = """\
model Lag
  parameter Real tau = 0.5 "time constant";
  parameter Real x0 = 1 "initial value";
  Real x(start = x0, fixed = true);
  output Real y;
equation
  der(x) = -x/tau;
  y = x;
end Lag;
"""

#: The controller's period.
TS = 0.01


@dataclass(frozen=True)
class LagLoop:
    """``LagLoop(path)(name, value)``: the loop with the class in ``path`` (:data:`LAG`)
    imported at ``name = value`` (a :func:`mbd.sil.run_sweep` rebuild); ``build()`` at the
    class's own values.

    The controller holds the last sample, ``z[k+1] = y[k]``, and outputs it: its state
    follows the plant without acting on it, so both are known in closed form."""

    path: Path

    def build(self, parameters: Mapping[str, float] | None = None) -> System:
        plant = import_class(f"{self.path}:Lag", parameters=parameters)
        y, z = ca.SX.sym("y"), ca.SX.sym("z")
        ctrl = Discrete.from_sx(
            Ts=TS, states=[Signal("z")], inputs=["y"], outputs=[Signal("u")], z=z, u=y,
            p=ca.SX.sym("p", len(plant.parameters)), z_next=y, y=z,
        )  # fmt: skip
        return System(
            "lag_loop", parameters=plant.parameters, continuous=plant.continuous, discrete=ctrl
        )

    def __call__(self, name: str, value: float) -> System:
        return self.build({name: value})
