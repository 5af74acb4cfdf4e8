"""Closed-loop library models: a SCARA pick-and-place cell and a Puma 560 under computed torque.

Theory and sources: docs/THEORY.md §9.3.

``scara_pick_place``
    Plant (continuous): the SCARA's rigid-body dynamics with a point payload, each joint
    driven by a DC motor through its gear (armature circuit, rotor inertia, smoothed
    Stribeck friction; :mod:`~mbd.models.robots.servo`):
    ``(H(q) + diag(N^2 J_m)) q'' + h(q, q') + N^2 b_m q' + tau_f(q') = N k_t i``,
    ``L i' = u - R i - k_e N q'``.  Controller (discrete, ``Ts = 1 ms``): computed-torque
    feed-forward with the nominal model (payload estimate ``payload_hat``, nominal
    friction ``F_c_hat``, ``F_v_hat``) evaluated on the references, plus per-joint
    cascades (current PI, velocity I-P, position P) designed by
    :func:`~mbd.models.robots.servo_tuning.tune_cascade`.  The reference is a Cartesian
    pick-and-place (above pick, down, up, over, down, up) planned through the fictitious
    TTTRRR robot, solved by inverse geometry at every 1 ms sample, and stored as the
    default stimuli.  Outputs: the motor voltages ``u{i}`` (limits ``+-u_max``, safe 0 V).
    With nominal parameters it tracks the plan within :data:`SCARA_TRACKING_BOUND`.
    Input ranges (:func:`scara_input_ranges`; the controller's guard clamps to them,
    :mod:`mbd.guard`): positions within the joint limits of :func:`scara` (the data
    sheet's), speeds within each drive's no-load speed ``u_max / (k_e N)`` (the back-EMF
    equals the supply), accelerations within ``k_t i_max / (N J_m)`` (the rotor alone at
    the peak current), currents within ``2 u_max / R`` (the supply across the winding
    against the back-EMF at the no-load speed).

``puma560_computed_torque``
    The Puma 560's rigid-body plant (with armature) under a discrete computed-torque
    controller (``Ts = 1 ms``) tracking a coordinated joint-space motion; outputs the
    joint torques ``tau{i}`` limited to :data:`PUMA560_TAU_MAX`.  Input ranges (the
    controller's guard clamps to them): positions within the joint limits of
    :func:`puma560` (Robotics Toolbox's ``qlim``), speeds within
    ``tau_max / (G^2 B)``, the speed at which the motor's viscous friction (Robotics
    Toolbox's ``B`` at the motor, ``G`` the gear ratio) takes the joint's whole peak
    torque, and accelerations within ``tau_max / (G^2 J_m)``, the armature alone under
    the peak torque.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import pi
from typing import Any

import casadi as ca
import numpy as np

from mbd.models.robots.arm import spd_solve
from mbd.models.robots.computed_torque import computed_torque_loop, rigid_body_terms
from mbd.models.robots.library import SCARA_D1, puma560, scara
from mbd.models.robots.servo import (
    DCDrive,
    ParameterTable,
    cascade_law,
    drive_dynamics,
    friction_torque,
)
from mbd.models.robots.servo_tuning import ServoSpec, tune_cascade
from mbd.models.robots.trajectory import plan_cartesian_motion, plan_joint_motion
from mbd.system import Continuous, Discrete, Parameter, Signal, System

__all__ = [
    "PUMA560_TAU_MAX",
    "SCARA_DRIVES",
    "SCARA_TRACKING_BOUND",
    "ScaraCell",
    "puma560_computed_torque",
    "puma560_input_ranges",
    "puma560_stiction_computed_torque",
    "scara_input_ranges",
    "scara_pick_place",
    "scara_cell",
    "scara_feed_forward",
    "scara_pick_place_plan",
    "scara_stiction_pick_place",
]

TS = 1e-3

#: The reference signals per joint: name prefix, unit suffix, what.
REFERENCES = (
    ("q", "", "position reference"),
    ("qd", "/s", "velocity reference"),
    ("qdd", "/s2", "acceleration reference"),
)

#: SCARA joint drives (estimates sized for the Cobra s600 geometry and 5.5 kg payload;
#: rotor inertias, gear ratios and motor damping are those of :func:`scara`'s links).
SCARA_DRIVES = (
    DCDrive(R=0.8, L=1.6e-3, k_t=0.12, k_e=0.12, J_m=1.2e-4, b_m=8e-5, N=100.0,
            u_max=48.0, i_max=15.0, F_c=1.2, F_s=1.6, v_s=0.05, F_v=0.2),
    DCDrive(R=1.2, L=2.4e-3, k_t=0.08, k_e=0.08, J_m=6e-5, b_m=5e-5, N=100.0,
            u_max=48.0, i_max=12.0, F_c=0.8, F_s=1.1, v_s=0.05, F_v=0.1),
    DCDrive(R=1.5, L=3.0e-3, k_t=0.05, k_e=0.05, J_m=2e-5, b_m=2e-5, N=2 * pi / 0.02,
            u_max=48.0, i_max=10.0, F_c=8.0, F_s=10.0, v_s=0.01, F_v=20.0, v_smooth=0.005,
            prismatic=True),
    DCDrive(R=2.0, L=4.0e-3, k_t=0.04, k_e=0.04, J_m=2e-5, b_m=1e-5, N=30.0,
            u_max=48.0, i_max=5.0, F_c=0.06, F_s=0.08, v_s=0.05, F_v=0.01),
)  # fmt: skip

#: Position-loop spec of every SCARA joint cascade.
SCARA_SERVO_SPEC = ServoSpec(bandwidth=15.0, overshoot=0.05)

#: Largest tracking error |q_ref - q| with nominal parameters [rad, rad, m, rad].
SCARA_TRACKING_BOUND = (2e-3, 2e-3, 5e-4, 2e-3)

#: Nominal payload (gripper + part) [kg].
SCARA_PAYLOAD = 2.0

#: Puma 560 joint torque limits [N m] (typical peak values quoted in the literature).
PUMA560_TAU_MAX = (97.6, 186.4, 89.4, 24.2, 20.1, 21.3)


def scara_input_ranges() -> dict[str, tuple[float, float]]:
    """The ranges of the cell controller's inputs, by name (see the module docstring)."""
    qlim = scara(armature=False, friction=False).qlim
    out = {}
    for j, d in enumerate(SCARA_DRIVES):
        k, q = j + 1, (float(qlim[j, 0]), float(qlim[j, 1]))
        qd, qdd, i = d.u_max / (d.k_e * d.N), d.k_t * d.i_max / (d.N * d.J_m), 2 * d.u_max / d.R
        out[f"q{k}_ref"] = out[f"q{k}_meas"] = q
        out[f"qd{k}_ref"] = out[f"qd{k}_meas"] = (-qd, qd)
        out[f"qdd{k}_ref"] = (-qdd, qdd)
        out[f"i{k}_meas"] = (-i, i)
    return out


def puma560_input_ranges() -> dict[str, tuple[float, float]]:
    """The ranges of the computed-torque controller's inputs (see the module docstring)."""
    arm = puma560(armature=True, friction=True)
    out = {}
    for j, (link, tau) in enumerate(zip(arm.links, PUMA560_TAU_MAX)):
        k, g2 = j + 1, link.G**2
        qd, qdd = tau / (g2 * link.B), tau / (g2 * link.Jm)
        out[f"q{k}_ref"] = out[f"q{k}_meas"] = tuple(float(q) for q in link.qlim)
        out[f"qd{k}_ref"] = out[f"qd{k}_meas"] = (-qd, qd)
        out[f"qdd{k}_ref"] = (-qdd, qdd)
    return out


def scara_pick_place_plan(Ts: float = TS):
    """The cell's Cartesian pick-and-place and its joint solution (a CartesianTrajectory)."""
    z_hi, z_lo = SCARA_D1 - 0.02, SCARA_D1 - 0.18
    pick, place = (0.35, -0.25), (0.30, 0.35)
    poses = [
        (*pick, z_hi, 0.0, 0.0, 0.0),
        (*pick, z_lo, 0.0, 0.0, 0.0),
        (*pick, z_hi, 0.0, 0.0, 0.0),
        (*place, z_hi, pi / 2, 0.0, 0.0),
        (*place, z_lo, pi / 2, 0.0, 0.0),
        (*place, z_hi, pi / 2, 0.0, 0.0),
    ]
    v_max = (0.8, 0.8, 0.3, 2.0, 1.0, 1.0)
    a_max = (8.0, 8.0, 3.0, 20.0, 10.0, 10.0)
    return plan_cartesian_motion(
        poses, v_max, a_max, scara(armature=False, friction=False), Ts, exact=[1, 4]
    )


@dataclass(frozen=True)
class ScaraCell:
    """What every SCARA pick-and-place controller shares: the plant, the plan, the
    parameter table and the controller-side symbols and signals (:func:`scara_cell`)."""

    arm: Any
    plan: Any
    tab: ParameterTable
    drives: list[dict[str, Any]]
    gains: list[dict[str, Any]]
    fc_hat: list[Any]
    fv_hat: list[Any]
    payload_hat: Any
    plant: Continuous
    refs: list[Signal]
    measured: list[Signal]
    volts: list[Signal]
    i0: list[float]
    q0: np.ndarray

    def metadata(self, name: str, doc: str) -> dict[str, Any]:
        """The cell's metadata: the plan as stimuli, its duration, the tracking bound."""
        return {
            "stimuli": self.plan.joints.stimuli(),
            "duration": float(self.plan.joints.t[-1]),
            "tracking_error_bound": dict(zip(self.arm.joint_names, SCARA_TRACKING_BOUND)),
            "equations": {name: [doc]},
        }


def scara_cell() -> ScaraCell:
    """The SCARA cell's plant, plan and controller-side data (see the module docstring)."""
    arm = scara(armature=False, friction=False)
    n, names = arm.n, arm.joint_names
    plan = scara_pick_place_plan()
    tr = plan.joints
    tab = ParameterTable()
    payload = tab.add(
        Parameter("payload", SCARA_PAYLOAD, "kg", "payload at the tool point (plant)",
                  min=0.0, max=arm.payload_max)
    )  # fmt: skip
    drives = [d.symbols(tab, k) for d, k in zip(SCARA_DRIVES, names)]
    # nominal model of the controller
    payload_hat = tab.add(
        Parameter("payload_hat", SCARA_PAYLOAD, "kg", "payload assumed by the controller")
    )
    fc_hat = [
        tab.add(
            Parameter(f"F_c_hat_{k}", d.F_c, description=f"joint {k}: nominal Coulomb friction")
        )
        for d, k in zip(SCARA_DRIVES, names)
    ]
    fv_hat = [
        tab.add(
            Parameter(f"F_v_hat_{k}", d.F_v, description=f"joint {k}: nominal viscous friction")
        )
        for d, k in zip(SCARA_DRIVES, names)
    ]
    # cascades tuned for the diagonal inertia at the middle of the plan
    q_mid = tr.q[tr.t.size // 2]
    H_mid = np.array(ca.DM(rigid_body_terms(arm, q_mid, np.zeros(n), SCARA_PAYLOAD)[0]))
    gains = []
    for j, (d, k) in enumerate(zip(SCARA_DRIVES, names)):
        design = tune_cascade(d, float(H_mid[j, j]), SCARA_SERVO_SPEC, Ts=TS, joint=k)
        gains.append(design.gains.symbols(tab, k))
    p = tab.vector

    # ---------------------------------------------------------------- plant
    q, qd, i, u = (ca.SX.sym(s, n) for s in ("q", "qd", "i", "u"))
    H, h = rigid_body_terms(arm, q, qd, payload)
    tau, di, J_r = [], [], []
    for j, d in enumerate(drives):
        t_j, J_j, di_j = drive_dynamics(qd[j], i[j], u[j], d)
        tau.append(t_j)
        J_r.append(J_j)
        di.append(di_j)
    qdd = spd_solve(H + ca.diag(ca.vertcat(*J_r)), ca.vertcat(*tau) - h)
    units = [link.unit for link in arm.links]

    # ---------------------------------------------------------------- start at rest on the plan
    q0 = tr.q[0]
    p0 = np.array([par.value for par in tab.parameters])
    q_s, qd_s, qdd_s = (ca.SX.sym(s, n) for s in ("q_ref", "qd_ref", "qdd_ref"))
    H_hat, h_hat = rigid_body_terms(arm, q_s, qd_s, payload_hat)
    tau_rb = ca.mtimes(H_hat, qdd_s) + h_hat
    hold = ca.Function("hold", [q_s, qd_s, qdd_s, p], [tau_rb])(q0, 0, 0, p0)
    i0 = [float(hold[j]) / (d.N * d.k_t) for j, d in enumerate(SCARA_DRIVES)]
    states = (
        [Signal(k, units[j], q0[j], f"joint {k} position") for j, k in enumerate(names)]
        + [Signal(f"qd{j + 1}", f"{units[j]}/s", 0.0, f"joint {k} velocity")
           for j, k in enumerate(names)]
        + [Signal(f"i{j + 1}", "A", i0[j], f"joint {k} motor current")
           for j, k in enumerate(names)]
    )  # fmt: skip
    ranges = scara_input_ranges()

    def ranged(name: str) -> dict[str, float]:
        lo, hi = ranges[name]
        return {"min": float(lo), "max": float(hi)}

    measured = [Signal(f"{s.name}_meas", s.unit, description=f"measured {s.description}",
                       **ranged(f"{s.name}_meas")) for s in states]  # fmt: skip
    volts = [
        Signal(f"u{j + 1}", "V", description=f"joint {k} motor voltage", min=-d.u_max,
               max=d.u_max, safe=0.0)
        for j, (d, k) in enumerate(zip(SCARA_DRIVES, names))
    ]  # fmt: skip
    refs = []
    for pre, suffix, what in REFERENCES:
        for j, k in enumerate(names):
            start = float(tr.q[0, j]) if pre == "q" else 0.0
            name = f"{pre}{j + 1}_ref"
            refs.append(
                Signal(name, f"{units[j]}{suffix}", start, f"joint {k} {what}", **ranged(name))
            )
    plant = Continuous.from_sx(
        states=states,
        inputs=volts,
        outputs=measured,
        x=ca.vertcat(q, qd, i),
        u=u,
        p=p,
        xdot=ca.vertcat(qd, qdd, *di),
        y=ca.vertcat(q, qd, i),
    )
    return ScaraCell(arm, plan, tab, drives, gains, fc_hat, fv_hat, payload_hat, plant, refs,
                     measured, volts, i0, q0)  # fmt: skip


def scara_feed_forward(cell: ScaraCell, q_ref: Any, qd_ref: Any, qdd_ref: Any) -> list[Any]:
    """Each joint's computed-torque feed-forward on the references, with the nominal model:
    rigid body (payload estimate), reflected rotor inertia and damping, nominal friction."""
    H_hat, h_hat = rigid_body_terms(cell.arm, q_ref, qd_ref, cell.payload_hat)
    tau_rb = ca.mtimes(H_hat, qdd_ref) + h_hat
    out = []
    for j, d in enumerate(cell.drives):
        nominal = {**d, "F_c": cell.fc_hat[j], "F_s": cell.fc_hat[j], "F_v": cell.fv_hat[j]}
        out.append(
            tau_rb[j]
            + d["N"] ** 2 * (d["J_m"] * qdd_ref[j] + d["b_m"] * qd_ref[j])
            + friction_torque(qd_ref[j], nominal)
        )
    return out


def scara_pick_place() -> System:
    """The SCARA pick-and-place cell (see the module docstring)."""
    cell = scara_cell()
    arm, n, names = cell.arm, cell.arm.n, cell.arm.joint_names
    q_ref, qd_ref, qdd_ref = (ca.SX.sym(s, n) for s in ("q_ref", "qd_ref", "qdd_ref"))
    qm, qdm, im = (ca.SX.sym(s, n) for s in ("q_meas", "qd_meas", "i_meas"))
    I_v, I_i = ca.SX.sym("I_v", n), ca.SX.sym("I_i", n)
    tau_ff = scara_feed_forward(cell, q_ref, qd_ref, qdd_ref)
    u_out, z_next = [], []
    for j, d in enumerate(cell.drives):
        u_j, rates, _ = cascade_law(
            q_ref=q_ref[j], qd_ref=qd_ref[j], tau_ff=tau_ff[j], q=qm[j], qd=qdm[j], i=im[j],
            integrators=(I_v[j], I_i[j]), gains=cell.gains[j], drive=d,
        )  # fmt: skip
        u_out.append(u_j)
        z_next.append((I_v[j] + TS * rates[0], I_i[j] + TS * rates[1]))
    integ = [Signal(f"I_v{j + 1}", arm.links[j].effort_unit,
                    description=f"joint {k} velocity-loop integrator")
             for j, k in enumerate(names)]  # fmt: skip
    integ += [Signal(f"I_i{j + 1}", "V", d.R * cell.i0[j], f"joint {k} current-loop integrator")
              for j, (d, k) in enumerate(zip(SCARA_DRIVES, names))]  # fmt: skip
    ctrl = Discrete.from_sx(
        Ts=TS,
        states=integ,
        inputs=cell.refs + cell.measured,
        outputs=cell.volts,
        z=ca.vertcat(I_v, I_i),
        u=ca.vertcat(q_ref, qd_ref, qdd_ref, qm, qdm, im),
        p=cell.tab.vector,
        z_next=ca.vertcat(*[z[0] for z in z_next], *[z[1] for z in z_next]),
        y=ca.vertcat(*u_out),
    )
    return System(
        "scara_pick_place",
        parameters=cell.tab.parameters,
        continuous=cell.plant,
        discrete=ctrl,
        description="SCARA pick-and-place: DC drives + arm, discrete computed-torque "
        "feed-forward with per-joint cascades (1 ms)",
        metadata=cell.metadata("scara_pick_place", __doc__.split("\n\n")[1].strip()),
    )


def puma560_computed_torque(stiction: bool = False) -> System:
    """The Puma 560 under discrete computed torque (see the module docstring); with
    ``stiction`` on the ``puma560_stiction`` plant (its joints' friction sticks)."""
    arm = puma560(armature=True, friction=stiction)
    qn = np.array([0.0, pi / 4, -pi, 0.0, pi / 4, 0.0])
    corners = [qn, [0.6, 0.5, -2.5, 0.4, 0.8, 0.5], [-0.4, 1.0, -2.9, -0.3, 0.3, -0.6], qn]
    path = plan_joint_motion(
        corners, [1.5, 1.5, 1.5, 3, 3, 3], [6, 6, 6, 12, 12, 12], exact=[1], quantum=TS
    )
    tr = path.sample(TS)
    loop = computed_torque_loop(
        arm,
        omega=20.0,
        zeta=1.0,
        Ts=TS,
        payload=0.5,
        payload_hat=0.5,
        tau_max=PUMA560_TAU_MAX,
        stimuli=tr.stimuli(),
        q0=qn,
        name="puma560_stiction_computed_torque" if stiction else "puma560_computed_torque",
        description="Puma 560 rigid-body plant"
        + (" with stiction in every joint" if stiction else "")
        + " under discrete computed torque (1 ms), tracking a coordinated joint-space motion",
        input_ranges=puma560_input_ranges(),
        stiction=stiction,
    )
    return loop.with_metadata(duration=float(tr.t[-1]))


def puma560_stiction_computed_torque() -> System:
    """``puma560_computed_torque`` on the Puma 560 plant with stiction."""
    return puma560_computed_torque(stiction=True)


def scara_stiction_pick_place() -> System:
    """The SCARA pick-and-place plan under computed torque on the SCARA plant with
    stiction (torques limited to each drive's ``N k_t i_max``; see the module docstring)."""
    arm = scara(armature=True, friction=True)
    tr = scara_pick_place_plan().joints
    names = {f"{k}{j + 1}_{s}" for j in range(arm.n) for k in ("q", "qd", "qdd")
             for s in ("ref", "meas")}  # fmt: skip
    loop = computed_torque_loop(
        arm,
        omega=20.0,
        zeta=1.0,
        Ts=TS,
        payload=SCARA_PAYLOAD,
        payload_hat=SCARA_PAYLOAD,
        tau_max=[d.N * d.k_t * d.i_max for d in SCARA_DRIVES],
        stimuli=tr.stimuli(),
        q0=tr.q[0],
        name="scara_stiction_pick_place",
        description="SCARA pick-and-place under discrete computed torque (1 ms), on the "
        "SCARA plant with stiction in every joint",
        input_ranges={k: v for k, v in scara_input_ranges().items() if k in names},
        stiction=True,
    )
    return loop.with_metadata(duration=float(tr.t[-1]))
