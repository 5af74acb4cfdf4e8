"""Time-optimal differential-drive paths: PMP relations, bounds, symmetries, and an
independent minimum-time optimal control problem solved with CasADi/IPOPT."""

import casadi as ca
import numpy as np
import pytest

from mbd.models.vehicles import diff_drive_tracking
from mbd.planning.diff_drive_optimal import (
    eta,
    extremal,
    polyline_path,
    switching_functions,
    time_optimal,
    wheel_positions,
)
from mbd.planning.maps import standard_map
from mbd.planning.plan import shortcut
from mbd.planning.rrt import rrt_bidirectional
from mbd.simulation import simulate

B = 0.25
RNG = np.random.default_rng(7)
GOALS = [np.array([*RNG.uniform(-1, 1, 2), RNG.uniform(-np.pi, np.pi)]) for _ in range(6)]


def test_switching_functions_are_wheel_distances_to_the_eta_line():
    rng = np.random.default_rng(0)
    for _ in range(50):
        q, c = rng.normal(size=3), rng.normal(size=3)
        phi1, phi2 = switching_functions(q, c, B)
        w1, w2 = wheel_positions(q, B)
        assert phi1 == pytest.approx(-eta(w2, c) / (2 * B))
        assert phi2 == pytest.approx(eta(w1, c) / (2 * B))
        assert np.hypot(*(w1 - w2)) == pytest.approx(2 * B)


def test_extremal_switches_when_the_other_wheel_crosses_the_eta_line():
    c = np.array([0.3, -1.0, 0.2])
    E = extremal(np.array([0.0, 0.0, 0.3]), c, B, T=6.0, dt=1e-3)
    u = E[:-1, 3:]
    assert set(np.unique(u)) <= {-1.0, 1.0}  # generic controls only at the vertices
    switches1 = np.flatnonzero(np.diff(u[:, 0]) != 0)
    switches2 = np.flatnonzero(np.diff(u[:, 1]) != 0)
    assert len(switches1) + len(switches2) > 0
    tol = 1e-3 * np.hypot(c[0], c[1]) * 1.01  # a wheel moves <= dt per step; |grad eta| = |c12|
    for k in switches1:  # u1 = sign(eta(wheel 2))
        assert abs(eta(wheel_positions(E[k + 1, :3], B)[1], c)) < tol
    for k in switches2:  # u2 = -sign(eta(wheel 1))
        assert abs(eta(wheel_positions(E[k + 1, :3], B)[0], c)) < tol


def test_known_answers_and_lower_bounds():
    p = time_optimal((0, 0, 0), (1.5, 0, 0), B)
    assert p.word == "F" and p.time == pytest.approx(1.5)
    p = time_optimal((0, 0, 0), (0, 0, 2.0), B)
    assert p.word == "L" and p.time == pytest.approx(2.0 * B)
    p = time_optimal((0, 0, 0), (-0.7, 0, 0), B)
    assert p.word == "B" and p.time == pytest.approx(0.7)
    for g in GOALS:
        p = time_optimal((0, 0, 0), g, B)
        assert np.allclose(p.end_pose()[:2], g[:2], atol=1e-9)
        assert np.cos(p.end_pose()[2] - g[2]) == pytest.approx(1.0)
        assert p.time >= np.hypot(g[0], g[1]) - 1e-9  # speed <= 1
        assert p.time >= B * abs(np.angle(np.exp(1j * g[2]))) - 1e-9  # turn rate <= 1/b


def test_symmetries():
    for g in GOALS[:3]:
        x, y, th = g
        T = time_optimal((0, 0, 0), g, B).time
        assert time_optimal((0, 0, 0), (x, -y, -th), B).time == pytest.approx(T, abs=1e-6)  # L<->R
        assert time_optimal((0, 0, 0), (-x, y, -th), B).time == pytest.approx(T, abs=1e-6)  # F<->B
        assert time_optimal(tuple(g), (0, 0, 0), B).time == pytest.approx(T, abs=1e-6)  # reversed


def _ocp_time(q1, T0, init=None, N=60):
    opti = ca.Opti()
    X, U, T = opti.variable(3, N + 1), opti.variable(2, N), opti.variable()
    h = T / N

    def f(x, u):
        v, w = (u[0] + u[1]) / 2, (u[1] - u[0]) / (2 * B)
        return ca.vertcat(v * ca.cos(x[2]), v * ca.sin(x[2]), w)

    for k in range(N):
        x, u = X[:, k], U[:, k]
        k1 = f(x, u)
        k2 = f(x + h / 2 * k1, u)
        k3 = f(x + h / 2 * k2, u)
        k4 = f(x + h * k3, u)
        opti.subject_to(X[:, k + 1] == x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
    opti.subject_to(X[:, 0] == np.zeros(3))
    opti.subject_to(X[:, N] == q1)
    opti.subject_to(opti.bounded(-1, U, 1))
    opti.subject_to(T >= 0.01)
    opti.minimize(T)
    opti.set_initial(T, T0)
    if init is not None:
        opti.set_initial(X, init[0])
        opti.set_initial(U, init[1])
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 3000})
    return float(opti.solve().value(T))


@pytest.mark.slow
@pytest.mark.parametrize("g", GOALS[:4], ids=lambda g: str(np.round(g, 2)))
def test_against_a_minimum_time_optimal_control_problem(g):
    p = time_optimal((0, 0, 0), g, B)
    S = p.sample(p.time / 300)
    idx = np.linspace(0, len(S) - 1, 61).astype(int)
    init = (S[idx, :3].T, np.nan_to_num(S[idx[:-1], 3:5]).T)
    T_local = _ocp_time(g, p.time, init)  # started on our path: no better path nearby
    assert T_local == pytest.approx(p.time, rel=2e-3)
    rng = np.random.default_rng(1)
    for _ in range(2):  # started elsewhere: IPOPT finds nothing faster than ours
        guess = (np.linspace(np.zeros(3), g, 61).T, rng.uniform(-1, 1, (2, 60)))
        assert _ocp_time(g, 1.5 * p.time, guess) >= p.time * (1 - 2e-3)


def test_planner_path_becomes_a_tracked_reference(collision_free):
    m = standard_map("box")
    plan = rrt_bidirectional(m.space, m.start, m.goal, seed=1)
    path = shortcut(m.space, plan.path)
    assert (
        len(path) <= len(plan.path)
        and np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)) <= plan.length
    )
    collision_free(m.world, path, m.start, m.goal)
    half_track = 0.15  # the library diff-drive robot's track is 0.30 m
    dd = polyline_path(path, 0.0, half_track)
    assert np.allclose(dd.end_pose()[:2], m.goal)
    ref = dd.reference(wheel_speed=0.5, dt=0.01, hold=1.0)
    assert np.allclose([ref.x[-1], ref.y[-1]], m.goal)
    closed = diff_drive_tracking("lyapunov", reference=ref, start=(*m.start, 0.0))
    res = simulate(closed, float(ref.t[-1]), dt=0.01)
    err = np.hypot(
        res["x"] - np.interp(res.t, ref.t, ref.x), res["y"] - np.interp(res.t, ref.t, ref.y)
    )
    assert err.max() < 0.02 and err[-1] < 0.01


def test_bad_input_is_named():
    from mbd.system import ModelError

    with pytest.raises(ModelError, match="half track b > 0"):
        time_optimal((0, 0, 0), (1, 0, 0), b=0.0)
    with pytest.raises(ModelError, match="wheel_speed"):
        time_optimal((0, 0, 0), (1, 0, 0), B).reference(wheel_speed=-1.0)
