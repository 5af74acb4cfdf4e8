"""Dubins and Reeds-Shepp shortest paths against independent references.

- Reeds-Shepp lengths: the ``rsplan`` package (a separate implementation), test-only.
- Dubins: the ``dubins`` package does not build on Python 3.11 (its shipped C code
  predates the current CPython headers), so two independent checks stand in for it.
  (1) Forward-only paths are a subset of Reeds-Shepp paths: the Dubins length is never
  shorter than rsplan's optimum, and equals it whenever rsplan's optimum drives forward
  only.  (2) Shooting: for each of the six words, the end-pose equations are solved
  numerically from several starts; no solution is shorter than the planner's path.
- Both, also against OMPL's DubinsStateSpace and ReedsSheppStateSpace (test-only ``ompl``).
- End poses: every segment is integrated numerically (unicycle ODE with constant v, w),
  not with the planner's closed-form arc formula.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

from mbd.models.vehicles.paths import (
    DUBINS_WORDS,
    dubins_path,
    reeds_shepp_candidates,
    reeds_shepp_path,
)
from mbd.models.vehicles.tracking import diff_drive_tracking
from mbd.simulation import simulate

rsplan_planner = pytest.importorskip("rsplan.planner")


def random_problems(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        start = (*rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi))
        goal = (*rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi))
        yield start, goal, rng.uniform(0.4, 2.0)


def integrate(path):
    pose = np.array(path.start, dtype=float)
    for seg in path.segments:
        if seg.length == 0:
            continue
        v = math.copysign(1.0, seg.length)
        w = v * {"L": 1 / path.rho, "R": -1 / path.rho, "S": 0.0}[seg.kind]
        sol = solve_ivp(
            lambda t, q, v=v, w=w: [v * math.cos(q[2]), v * math.sin(q[2]), w],
            (0, abs(seg.length)),
            pose,
            rtol=1e-11,
            atol=1e-12,
        )
        pose = sol.y[:, -1]
    return pose


def assert_reaches(pose, goal, tol=1e-7):
    assert abs(pose[0] - goal[0]) < tol and abs(pose[1] - goal[1]) < tol
    assert abs(math.remainder(pose[2] - goal[2], 2 * math.pi)) < tol


def rsplan_shortest(start, goal, rho):
    paths = rsplan_planner._solve_path(start, goal, rho, 100.0)
    best = min(paths, key=lambda p: p.total_length)
    return best.total_length, all(s.direction > 0 for s in best.segments)


def test_reeds_shepp_lengths_equal_rsplan_and_paths_end_at_goal():
    for start, goal, rho in random_problems(300, seed=11):
        path = reeds_shepp_path(start, goal, rho)
        ref, _ = rsplan_shortest(start, goal, rho)
        assert path.length == pytest.approx(ref, rel=1e-9, abs=1e-9)
        assert_reaches(integrate(path), goal)


def test_dubins_lengths_against_reeds_shepp_and_paths_end_at_goal():
    forward_only = 0
    for start, goal, rho in random_problems(300, seed=12):
        path = dubins_path(start, goal, rho)
        assert all(s.length >= 0 for s in path.segments)
        ref, forward = rsplan_shortest(start, goal, rho)
        assert path.length >= ref - 1e-9
        if forward:
            forward_only += 1
            assert path.length == pytest.approx(ref, rel=1e-9, abs=1e-9)
        assert_reaches(integrate(path), goal)
    assert forward_only >= 40  # 48 of these 300 have a forward-only optimum


def _word_end(word, lengths, rho):
    x = y = th = 0.0
    for k, s in zip(word, lengths):
        if k == "S":
            x, y = x + s * math.cos(th), y + s * math.sin(th)
        else:
            sg = 1.0 if k == "L" else -1.0
            cx, cy = x - sg * rho * math.sin(th), y + sg * rho * math.cos(th)
            th = th + sg * s / rho
            x, y = cx + sg * rho * math.sin(th), cy - sg * rho * math.cos(th)
    return x, y, th


def test_dubins_is_not_beaten_by_numerical_shooting():
    rng = np.random.default_rng(13)
    solved = matched = 0
    for start, goal, rho in random_problems(15, seed=14):
        c, s = math.cos(start[2]), math.sin(start[2])
        dx, dy = goal[0] - start[0], goal[1] - start[1]
        gx, gy, gth = c * dx + s * dy, -s * dx + c * dy, goal[2] - start[2]
        best = dubins_path(start, goal, rho).length
        shortest = math.inf
        for word in DUBINS_WORDS:

            def residual(n, word=word, rho=rho, g=(gx, gy, gth)):
                x, y, th = _word_end(word, n, rho)
                return [x - g[0], y - g[1], math.sin(th - g[2]), 1 - math.cos(th - g[2])]

            for _ in range(3):
                n0 = rng.uniform(0, 2 * math.pi * rho, 3)
                sol = least_squares(residual, n0, bounds=(0, np.inf), xtol=1e-14, ftol=1e-14)
                if np.max(np.abs(sol.fun)) < 1e-9:
                    solved += 1
                    shortest = min(shortest, sum(sol.x))
        assert shortest >= best - 1e-7
        matched += shortest < best + 1e-7
    assert solved > 100  # the check is not vacuous (134 with these seeds)
    assert matched >= 8  # shooting finds the planner's optimum itself in 10 of 15


def test_all_48_reeds_shepp_and_6_dubins_words_occur():
    rng = np.random.default_rng(15)
    rs_words, dubins_words = set(), set()
    for _ in range(1500):
        goal = (*rng.uniform(-4, 4, 2), rng.uniform(-np.pi, np.pi))
        for p in reeds_shepp_candidates((0.0, 0.0, 0.0), goal, 1.0):
            if all(abs(s.length) > 1e-9 for s in p.segments):
                rs_words.add(p.word)
        dubins_words.add("".join(s.kind for s in dubins_path((0, 0, 0), goal, 1.0).segments))
    assert len(rs_words) == 48
    assert dubins_words == set(DUBINS_WORDS)


def test_timed_trajectory_is_consistent_with_the_unicycle():
    path = reeds_shepp_path((0.0, 0.0, 0.0), (0.5, 1.0, math.pi), 0.6)
    assert any(s.length < 0 for s in path.segments)  # the path reverses
    tr = path.trajectory(speed=0.25, dt=0.01)
    assert tr.t[-1] == pytest.approx(path.length / 0.25)
    np.testing.assert_allclose(np.abs(tr.v[:-1]), 0.25)
    assert_reaches((tr.x[-1], tr.y[-1], tr.theta[-1]), path.goal, tol=1e-9)
    assert_reaches(tr.at(tr.t[-1] + 1.0)[:3], path.goal, tol=1e-9)  # held beyond the end
    # integrating the sampled (v, w) with the segment-wise constant values reproduces pose
    th = tr.theta[0] + np.concatenate([[0], np.cumsum(tr.w[:-1] * np.diff(tr.t))])
    np.testing.assert_allclose(th, tr.theta, atol=1e-9)


@pytest.mark.parametrize("planner", [dubins_path, reeds_shepp_path])
def test_tracking_a_planned_path_reaches_the_goal(planner):
    goal = (1.0, 1.2, math.pi)
    path = planner((0.0, 0.0, 0.0), goal, 0.5)
    tr = path.trajectory(speed=0.25, dt=0.01, hold=2.0)
    res = simulate(diff_drive_tracking(reference=tr, start=(0.0, 0.0, 0.0)), tr.t[-1], dt=0.01)
    end = (res["x_meas"][-1], res["y_meas"][-1], res["theta_meas"][-1])
    assert_reaches(end, goal, tol=1e-2)


def test_dubins_and_reeds_shepp_lengths_equal_ompl():
    """OMPL's DubinsStateSpace and ReedsSheppStateSpace: a third, independent implementation."""
    ob = pytest.importorskip("ompl.base")
    for start, goal, rho in random_problems(300, seed=13):
        dub, rs = ob.DubinsStateSpace(rho), ob.ReedsSheppStateSpace(rho)
        a, b = dub.allocState(), dub.allocState()
        for state, (x, y, th) in ((a, start), (b, goal)):
            state.setX(x)
            state.setY(y)
            state.setYaw(th)
        assert dubins_path(start, goal, rho).length == pytest.approx(
            dub.distance(a, b), rel=1e-9, abs=1e-9
        )
        assert reeds_shepp_path(start, goal, rho).length == pytest.approx(
            rs.distance(a, b), rel=1e-9, abs=1e-9
        )
