"""The SCARA pick-and-place case of ``mbd demo``: every stage of the pipeline on one cell.

Model and plan, MIL tracking, generated controller and POSIX target, plant FMUs (FMI 2
and 3, validated), SIL back to back, a HIL session over the bus this machine offers, and
the robust Gamma-stability of a joint servo loop over payload and friction.
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np

from mbd.demo import plots
from mbd.demo.case import DemoCase
from mbd.demo.steps import StepRecord
from mbd.simulation import simulate
from mbd.system import System

__all__ = ["ScaraCase", "scara_joint_servo"]


def scara_joint_servo(joint: int = 0, b_max: float = 2.0) -> System:
    """Joint ``joint`` of the SCARA cell under its tuned cascade, as one continuous loop.

    The cascade is the cell's own (:func:`mbd.models.robots.pick_place.scara_pick_place`
    tunes it for the diagonal inertia at the middle of the plan); the uncertain
    parameters are the load inertia seen by the joint, from an empty gripper to the
    arm's maximum payload, and an added viscous friction ``b_load`` in ``[0, b_max]``.
    The sampled controller (1 ms) is analysed in continuous time: its bandwidth
    (15 rad/s) is far below the sampling rate.
    """
    from mbd.models.robots import scara
    from mbd.models.robots.computed_torque import rigid_body_terms
    from mbd.models.robots.pick_place import (
        SCARA_DRIVES,
        SCARA_PAYLOAD,
        SCARA_SERVO_SPEC,
        TS,
        scara_pick_place_plan,
    )
    from mbd.models.robots.servo import servo_loop
    from mbd.models.robots.servo_tuning import tune_cascade

    arm = scara(armature=False, friction=False)
    tr = scara_pick_place_plan().joints
    q_mid = tr.q[tr.t.size // 2]

    def inertia(payload: float) -> float:
        H = rigid_body_terms(arm, q_mid, np.zeros(arm.n), payload)[0]
        return float(np.array(ca.DM(H))[joint, joint])

    drive, name = SCARA_DRIVES[joint], arm.joint_names[joint]
    J_nom = inertia(SCARA_PAYLOAD)
    gains = tune_cascade(drive, J_nom, SCARA_SERVO_SPEC, Ts=TS, joint=name).gains
    loop = servo_loop(drive, J_nom, gains, b_load=0.0, name=f"scara_{name}_servo")
    ranges = {"J_load": (inertia(0.0), inertia(arm.payload_max)), "b_load": (0.0, b_max)}
    params = [
        replace(p, min=ranges[p.name][0], max=ranges[p.name][1]) if p.name in ranges else p
        for p in loop.parameters
    ]
    return loop.replace(
        parameters=params,
        description=f"SCARA joint {name} under its cascade; uncertain payload inertia and "
        "viscous friction",
        metadata={**loop.metadata, "gamma_region": {"sigma": 2.0, "zeta": 0.4}},
    )


class ScaraCase(DemoCase):
    """The SCARA pick-and-place cell through the pipeline."""

    title = "SCARA pick-and-place cell"
    model_name = "scara_pick_place"
    titles = {
        "model": "Model and planned pick-and-place",
        "gamma": "Robust Gamma-stability of the joint servo",
    }
    gamma_parameters = ("J_load", "b_load")

    def choose_duration(self, system: System) -> tuple[float, dict]:
        t_end = system.metadata.stimuli["q1_ref"].end
        return (min(t_end, 2.0) if self.quick else t_end), {"plan length [s]": t_end}

    def mil(self, rec: StepRecord) -> None:
        res = simulate(self.system, self.duration)
        csv = res.to_csv(self.out / "model" / "mil.csv")
        units = ["rad", "rad", "m", "rad"]
        pairs = [(f"q{j}", res[f"q{j}_ref"], res[f"q{j}_meas"], units[j - 1]) for j in range(1, 5)]
        png = plots.tracking(
            res.t, pairs, self.out / "model" / "tracking.png",
            "SCARA pick-and-place: joint tracking (MIL)",
        )  # fmt: skip
        err = {f"{n} max |error|": float(np.max(np.abs(a - r))) for n, r, a, _ in pairs}
        rec.summary = {
            "largest tracking error": f"{max(err.values()):.3e} (rad or m)",
            **{k: f"{v:.3e}" for k, v in err.items()},
        }
        rec.artefacts.update({"tracking plot": self._rel(png), "MIL trace (CSV)": self._rel(csv)})

    def gamma_system(self) -> System:
        return scara_joint_servo()
