"""Computed torque: exact decoupling with exact parameters, docs/THEORY.md eq. 9.2a with
mismatched ones."""

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from mbd.models.robots import scara
from mbd.models.robots.computed_torque import (
    computed_torque_loop,
    error_residual,
    gains_from_poles,
    mismatched_model_acceleration,
    pd_gains,
    pid_gains,
    rigid_body_terms,
)
from mbd.models.robots.trajectory import plan_joint_motion
from mbd.simulation import simulate
from mbd.system import ModelError

OMEGA, ZETA = 10.0, 0.8
E0 = np.array([-0.05, 0.03, 0.01, -0.1])  # initial errors q_ref(0) - q(0)


@pytest.fixture(scope="module")
def arm():
    return scara(armature=True, friction=False)


@pytest.fixture(scope="module")
def refs():
    path = plan_joint_motion([[0, 0, 0, 0], [0.5, -0.6, -0.1, 1.0]], [1, 1, 0.2, 2], [8, 8, 2, 16])
    assert path.duration < 1.2  # the tests below see the whole motion
    tr = path.sample(5e-4, stop=2.0)
    return {k: (v["t"], v["value"]) for k, v in tr.stimuli().items()}


def errors(res, n=4):
    return np.stack([res[f"q{j + 1}_ref"] - res[f"q{j + 1}"] for j in range(n)], axis=1)


def companion_solution(coeffs, x0, t):
    """Free response of e^(m) + c1 e^(m-1) + .. + cm e = 0 (state: e, e', ..), uniform t."""
    m = len(coeffs)
    A = np.zeros((m, m))
    A[:-1, 1:] = np.eye(m - 1)
    A[-1] = -np.asarray(coeffs)[::-1]
    Phi = expm(A * (t[1] - t[0]))
    x, out = np.asarray(x0, dtype=float), []
    for _ in t:
        out.append(x[0])
        x = Phi @ x
    return np.array(out)


def test_gains_place_the_requested_poles():
    kd, kp = pd_gains(OMEGA, ZETA)
    assert sorted(np.roots([1, kd, kp]), key=np.imag) == pytest.approx(
        sorted(np.roots([1, 2 * ZETA * OMEGA, OMEGA**2]), key=np.imag)
    )
    poles = [-4.0, -3 + 2j, -3 - 2j]
    kd, kp, ki = gains_from_poles(poles)
    assert sorted(np.roots([1, kd, kp, ki]), key=np.imag) == pytest.approx(
        sorted(poles, key=np.imag)
    )
    assert gains_from_poles([-OMEGA, -ZETA * OMEGA + 6j, -ZETA * OMEGA - 6j]) == pytest.approx(
        pid_gains(OMEGA, ZETA, 1.0)
    )
    with pytest.raises(ModelError, match="left half plane"):
        gains_from_poles([-1.0, 2.0])


def test_exact_parameters_give_the_designed_decoupled_error(arm, refs):
    loop = computed_torque_loop(arm, omega=OMEGA, zeta=ZETA, payload=2.0)
    x0 = {f"q{j + 1}": -E0[j] for j in range(4)}
    res = simulate(loop, 1.2, dt=1e-3, inputs=refs, x0=x0)
    kd, kp = pd_gains(OMEGA, ZETA)
    for j in range(4):
        want = companion_solution([kd, kp], [E0[j], 0.0], res.t)
        np.testing.assert_allclose(errors(res)[:, j], want, atol=1e-9)


def test_exact_parameters_pid_error_obeys_the_cubic(arm, refs):
    loop = computed_torque_loop(arm, omega=OMEGA, zeta=ZETA, alpha=0.5, payload=1.0)
    res = simulate(loop, 1.2, dt=1e-3, inputs=refs, x0={"q2": 0.02})
    kd, kp, ki = pid_gains(OMEGA, ZETA, 0.5)
    # state (int e, e, e'): int e obeys the cubic with int e(0) = 0, e(0) = -0.02, e'(0) = 0
    want = companion_solution([kd, kp, ki], [0.0, -0.02, 0.0], res.t)
    np.testing.assert_allclose(res["e_int2"], want, atol=1e-9)
    np.testing.assert_allclose(errors(res)[:, [0, 2, 3]], 0, atol=1e-9)


def test_mismatched_payload_breaks_decoupling_as_eq_9_2a_says(arm, refs):
    loop = computed_torque_loop(arm, omega=OMEGA, zeta=ZETA, payload=4.0, payload_hat=0.0)
    res = simulate(loop, 1.2, dt=1e-3, inputs=refs)
    e = errors(res)
    assert np.max(np.abs(e)) > 1e-2  # no longer the zero error of the designed dynamics
    # eq. 9.2a against the plant's own forward dynamics at states along the run
    q, qd = ca.SX.sym("q", 4), ca.SX.sym("qd", 4)
    terms = ca.Function("terms", [q, qd], [*rigid_body_terms(arm, q, qd, 4.0),
                                           *rigid_body_terms(arm, q, qd, 0.0)])  # fmt: skip
    kd, kp = pd_gains(OMEGA, ZETA)
    p = loop.p0
    for k in range(0, res.t.size, 150):
        qk = np.array([res[f"q{j + 1}"][k] for j in range(4)])
        qdk = np.array([res[f"qd{j + 1}"][k] for j in range(4)])
        ref = {n: np.interp(res.t[k], *refs[n]) for n in refs}
        qdd_ref = np.array([ref[f"qdd{j + 1}_ref"] for j in range(4)])
        ek = np.array([ref[f"q{j + 1}_ref"] for j in range(4)]) - qk
        edk = np.array([ref[f"qd{j + 1}_ref"] for j in range(4)]) - qdk
        u = qdd_ref + kd * edk + kp * ek
        uvec = [ref[n.name] for n in loop.continuous.inputs]
        qdd_plant = np.array(loop.continuous.f(np.r_[qk, qdk], uvec, p)).ravel()[4:]
        H, h, Hh, hh = (np.array(m, dtype=float).squeeze() for m in terms(qk, qdk))
        np.testing.assert_allclose(
            qdd_plant, mismatched_model_acceleration(H, h, Hh, hh, u), atol=1e-9
        )
        edd = qdd_ref - qdd_plant
        np.testing.assert_allclose(
            edd + kd * edk + kp * ek, error_residual(H, h, Hh, hh, u), atol=1e-9
        )


def test_pd_steady_state_error_under_payload_mismatch(arm):
    """At rest H^ K_P e = g - g^, so e = K_P^-1 H^-1 (g - g^) (the quill sags)."""
    loop = computed_torque_loop(arm, omega=OMEGA, zeta=ZETA, payload=3.0, payload_hat=0.0)
    q_ref = {"q1_ref": 0.3, "q2_ref": -0.5, "q3_ref": -0.1, "q4_ref": 0.2}
    x0 = {f"q{j}": v for j, v in zip(range(1, 5), q_ref.values())}
    res = simulate(loop, 3.0, dt=1e-3, inputs=q_ref, x0=x0)
    q_end = np.array([res[f"q{j}"][-1] for j in range(1, 5)])
    H_hat, _ = rigid_body_terms(arm, q_end, np.zeros(4), 0.0)
    dg = np.zeros(4)
    dg[2] = 3.0 * 9.81  # the payload's weight on the prismatic quill (z up)
    _, kp = pd_gains(OMEGA, ZETA)
    want = np.linalg.solve(np.array(ca.DM(H_hat)), dg) / kp
    e_end = np.array(list(q_ref.values())) - q_end
    np.testing.assert_allclose(e_end, want, atol=1e-8)
    assert e_end[2] > 1e-3


def test_discrete_controller_approximates_the_design_and_limits_torque(arm, refs):
    tau_max = [80.0, 40.0, 300.0, 10.0]
    loop = computed_torque_loop(arm, omega=OMEGA, zeta=ZETA, Ts=1e-3, tau_max=tau_max)
    assert [(s.min, s.max, s.safe) for s in loop.discrete.outputs] == [
        (-t, t, 0.0) for t in tau_max
    ]
    res = simulate(loop, 1.2, inputs=refs, x0={"q1": 0.05})
    kd, kp = pd_gains(OMEGA, ZETA)
    want = companion_solution([kd, kp], [-0.05, 0.0], res.t)
    assert np.max(np.abs(errors(res)[:, 0] - want)) < 0.03 * 0.05
    assert np.max(np.abs(res["tau1"])) <= 80.0


@pytest.mark.slow
def test_generated_controller_with_folded_or_tunable_inertials_equals_pinocchio(
    tmp_path, make_pinocchio
):
    """tau = H^ u + h^ is Pinocchio's RNEA at ``u`` on the nominal model, whether the nominal
    link inertials are folded (the default) or declared tunable and then changed on the
    target (link 3 half again as heavy)."""
    from dataclasses import replace

    from mbd.codegen import CompiledController, build_shared, generate
    from mbd.models.robots import RobotArm, puma560

    pin = pytest.importorskip("pinocchio")
    arm = puma560(armature=True, friction=False)
    folded = computed_torque_loop(arm, omega=20.0, zeta=1.0, Ts=1e-3, name="ct_inertials")
    tunable = folded.with_tunable(["*_q3_hat"])
    n_tunable = [sum(p.tunable for p in s.parameters) for s in (folded, tunable)]
    assert n_tunable[1] == n_tunable[0] + 10
    n = arm.n
    Kd = np.array([folded.parameter(f"Kd_q{j + 1}").value for j in range(n)])
    Kp = np.array([folded.parameter(f"Kp_q{j + 1}").value for j in range(n)])
    links = list(arm.links)
    links[2] = replace(links[2], m=1.5 * links[2].m, I=1.5 * links[2].I)
    heavier = RobotArm(links, "puma_heavier", armature=True, friction=False)
    rng = np.random.default_rng(8)

    def check(ctrl, model):
        data = model.createData()
        for _ in range(3):
            q, qd = rng.uniform(*arm.qlim.T), rng.uniform(-1, 1, n)
            q_ref, qd_ref = q + rng.uniform(-0.1, 0.1, n), qd + rng.uniform(-0.1, 0.1, n)
            qdd_ref = rng.uniform(-2, 2, n)
            tau = ctrl.output(np.concatenate([q_ref, qd_ref, qdd_ref, q, qd]))
            u = qdd_ref + Kd * (qd_ref - qd) + Kp * (q_ref - q)
            np.testing.assert_allclose(tau, pin.rnea(model, data, q, qd, u), rtol=1e-10, atol=1e-9)

    controllers = {}
    for label, system in (("folded", folded), ("tunable", tunable)):
        gen = generate(system, tmp_path / label)
        assert gen.context["n"]["params"] == sum(p.tunable for p in system.parameters)
        controllers[label] = ctrl = CompiledController(gen, build_shared(gen))
        ctrl.reset(system.discrete.x0, system.p0)
        check(ctrl, make_pinocchio(arm))
    for p in heavier.inertial_parameters(suffix="_hat", tunable=["*_q3_hat"]):
        if p.tunable:
            controllers["tunable"].set_param(p.name, p.value)
    check(controllers["tunable"], make_pinocchio(heavier))
