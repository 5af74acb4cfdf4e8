"""The arm as a Component: joint flanges, motors and gears connected Modelica-style."""

from __future__ import annotations

import numpy as np
import pytest

from mbd.models import Component, RealInput, flatten
from mbd.models.connectors import RotationalFlange, TranslationalFlange
from mbd.models.library.rotational import IdealGear, Inertia, TorqueSource
from mbd.models.library.translational import ForceSource
from mbd.models.robots import puma560, scara
from mbd.simulation import simulate


class DrivenArm(Component):
    """Each joint driven by an input through a source, optionally via motor inertia + gear."""

    def __init__(self, robot, motors: bool, **modifiers):
        self._robot, self._motors = robot, motors
        super().__init__(**modifiers)

    def build(self):
        self.arm = self._robot.component()
        for i, link in enumerate(self._robot.links):
            u = self.add(f"u{i + 1}", RealInput("N.m" if link.revolute else "N"))
            src = self.add(f"src{i + 1}", TorqueSource() if link.revolute else ForceSource())
            self.connect(u, src.tau if link.revolute else src.f)
            joint = getattr(self.arm, f"flange_{i + 1}")
            if self._motors:
                motor = self.add(f"motor{i + 1}", Inertia(J=link.Jm))
                gear = self.add(f"gear{i + 1}", IdealGear(ratio=link.G))
                self.connect(src.flange, motor.flange_a)
                self.connect(motor.flange_b, gear.flange_a)
                self.connect(gear.flange_b, joint)
            else:
                self.connect(src.flange, joint)


def test_flanges_follow_the_joint_types(scara_arm):
    comp = scara_arm.component()
    kinds = [type(comp.subcomponents[f"flange_{i}"]) for i in range(1, 5)]
    assert kinds == [RotationalFlange, RotationalFlange, TranslationalFlange, RotationalFlange]
    assert comp.parameters["payload"].max == scara_arm.payload_max


@pytest.mark.slow
def test_motor_inertias_through_gears_equal_the_built_in_armature():
    """Rigid Puma + Inertia(Jm) + IdealGear(G) per joint == puma560(armature=True)."""
    rigid = puma560(armature=False, friction=False)
    sys_ = flatten(
        DrivenArm(rigid, motors=True),
        "puma_drives",
        outputs=[f"arm.q{i + 1}" for i in range(6)],
        prune_states=False,
    )
    assert sys_.metadata["equation_counts"]["differentiated"] > 0  # index reduced
    ref = puma560(friction=False)
    G = np.array([link.G for link in ref.links])
    q0 = np.array([0.1, 0.5, -1.0, 0.2, 0.3, 0.1])
    tau_m = np.array([0.5, -0.8, 0.3, 0.02, 0.01, -0.02])
    start = {}
    for i in range(6):
        start |= {f"motor{i + 1}_phi": G[i] * q0[i], f"motor{i + 1}_w": 0.0}
    # the flattened drive keeps the motor angles and speeds as its states
    x0 = [start[s.name] for s in sys_.states]
    res = simulate(sys_, 0.3, dt=1e-3, x0=x0, inputs={f"u{i + 1}": tau_m[i] for i in range(6)})
    ref_res = simulate(
        ref.plant(),
        0.3,
        dt=1e-3,
        x0=np.r_[q0, np.zeros(6)],
        inputs={f"tau{i + 1}": G[i] * tau_m[i] for i in range(6)},
    )
    for i in range(6):
        assert np.ptp(ref_res[f"q{i + 1}"]) > 0.1  # the arm really moves
        np.testing.assert_allclose(res[f"arm_q{i + 1}"], ref_res[f"q{i + 1}"], atol=1e-10)


def test_directly_driven_scara_with_friction_equals_the_plant():
    arm = scara()
    sys_ = flatten(
        DrivenArm(arm, motors=False, **{"arm.payload": 1.5}),
        "scara_direct",
        outputs=[f"arm.q{i + 1}" for i in range(4)],
        prune_states=False,
    )
    x0 = np.array([0.2, -0.4, -0.05, 0.1, 1.0, -0.5, 0.05, 0.3])
    names = ["q1", "q2", "q3", "q4", "qd1", "qd2", "qd3", "qd4"]
    x0_comp = [dict(zip(["arm_" + n for n in names], x0))[s.name] for s in sys_.states]
    u = [2.0, -1.0, 20.0, 0.05]
    res = simulate(sys_, 0.2, dt=1e-3, x0=x0_comp, inputs={f"u{i + 1}": u[i] for i in range(4)})
    plant = arm.plant()
    ref = simulate(
        plant,
        0.2,
        dt=1e-3,
        x0=x0,
        params={"payload": 1.5},
        inputs={f"tau{i + 1}": u[i] for i in range(4)},
    )
    for i in range(4):
        np.testing.assert_allclose(res[f"arm_q{i + 1}"], ref[f"q{i + 1}"], atol=1e-10)
