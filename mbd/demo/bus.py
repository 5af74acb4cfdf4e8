"""The guided-bus case of ``mbd demo``: the steer-by-wire O 305 bus through the pipeline.

Model (:func:`mbd.models.vehicles.bus_steering.ackermann_bus_eps`: Ackermann's bus, a
steer-by-wire actuator from the EPS components, 10 ms lateral guidance and angle servo),
MIL tracking of a lane change and a curve of the guide wire, generated controller and
POSIX target, plant FMUs (FMI 2 and 3, validated), SIL back to back, a HIL session over
the bus this machine offers, and the robust Gamma-stability of the continuous-time
design over mass and speed.
"""

from __future__ import annotations

import numpy as np

from mbd.demo import plots
from mbd.demo.case import DemoCase
from mbd.demo.steps import StepFailed, StepRecord
from mbd.simulation import simulate
from mbd.system import System

__all__ = ["BusCase"]

MODEL = "ackermann_bus_eps"
#: Simulated seconds in quick mode: the lane change (2-6 s) and its settling.
QUICK_DURATION = 8.0


class BusCase(DemoCase):
    """The guided bus through the pipeline."""

    title = "Guided city bus (O 305) with steer-by-wire actuator"
    model_name = MODEL
    titles = {
        "model": "Model and guide-wire reference",
        "gamma": "Robust Gamma-stability over mass and speed",
    }
    gamma_parameters = ("m", "v")

    def choose_duration(self, system: System) -> tuple[float, dict]:
        t_end = system.metadata.duration
        uncertain = ", ".join(
            f"{p.name} in [{p.min:g}, {p.max:g}] {p.unit}"
            for p in system.parameters
            if p.min is not None and p.max is not None
        )
        duration = min(t_end, QUICK_DURATION) if self.quick else t_end
        return duration, {"uncertain": uncertain, "reference length [s]": t_end}

    def mil(self, rec: StepRecord) -> None:
        s = self.system
        res = simulate(s, self.duration)
        csv = res.to_csv(self.out / "model" / "mil.csv")
        pairs = [
            ("sensor offset y_s", res["y_ref"], res["y_s"], "m"),
            ("road-wheel angle delta", res["delta_ref"], res["delta"], "rad"),
        ]
        png = plots.tracking(
            res.t,
            pairs,
            self.out / "model" / "tracking.png",
            "Guided bus: lateral offset and steering angle (MIL)",
        )
        bound = s.metadata.tracking_error_bound["y_s - y_ref"]
        err = float(np.max(np.abs(res["y_s"] - res["y_ref"])))
        servo = float(np.max(np.abs(res["delta"] - res["delta_ref"])))
        rec.summary = {
            "max |y_s - y_ref| [m]": f"{err:.3e} (bound {bound:g})",
            "max |delta - delta_ref| [rad]": f"{servo:.3e}",
            "max |i_ref| [A]": f"{np.max(np.abs(res['i_ref'])):.1f}",
        }
        rec.artefacts.update(
            {
                "tracking plot": self._rel(png),
                "MIL trace (CSV)": self._rel(csv),
            }
        )
        if err > bound:
            raise StepFailed(f"MIL tracking error {err:.3g} m exceeds the bound {bound:g} m")

    def gamma_system(self) -> System:
        from mbd.models.vehicles.bus_steering import ackermann_bus_eps_closed_loop

        return ackermann_bus_eps_closed_loop()
