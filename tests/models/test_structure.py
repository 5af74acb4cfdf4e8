"""Structural algorithms against SciPy's graph routines and textbook index-reduction results."""

import casadi as ca
import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, maximum_bipartite_matching

from mbd.models.structure import (
    LinearityError,
    SingularityError,
    blt,
    dummy_derivatives,
    maximum_matching,
    pantelides,
    solve_blocks,
)


def random_incidence(rng, n_eq, n_var, density):
    return [sorted(set(rng.choice(n_var, size=rng.integers(1, max(2, int(density * n_var))),
                                  replace=False).tolist())) for _ in range(n_eq)]  # fmt: skip


def biadjacency(incidence, n_var):
    rows = [e for e, inc in enumerate(incidence) for _ in inc]
    cols = [v for inc in incidence for v in inc]
    return csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(incidence), n_var))


@pytest.mark.parametrize("seed", range(8))
def test_matching_is_maximum_like_scipy(seed):
    rng = np.random.default_rng(seed)
    n_eq, n_var = int(rng.integers(5, 60)), int(rng.integers(5, 60))
    inc = random_incidence(rng, n_eq, n_var, 0.08)
    e2v, v2e = maximum_matching(n_var, inc)
    ref = maximum_bipartite_matching(biadjacency(inc, n_var), perm_type="column")
    assert sum(v >= 0 for v in e2v) == int(np.sum(ref >= 0))
    for e, v in enumerate(e2v):  # a valid matching: incident, one-to-one
        if v >= 0:
            assert v in inc[e] and v2e[v] == e


@pytest.mark.parametrize("seed", range(8))
def test_blt_blocks_are_the_strong_components_in_solution_order(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(5, 50))
    perm = rng.permutation(n)
    inc = [sorted({int(perm[e])} | set(rng.choice(n, size=2, replace=False).tolist()))
           for e in range(n)]  # fmt: skip
    e2v, _ = maximum_matching(n, inc)
    assert all(v >= 0 for v in e2v)
    blocks = blt(inc, e2v)
    assert sorted(e for b in blocks for e in b) == list(range(n))
    v2e = {v: e for e, v in enumerate(e2v)}
    rows = [e for e in range(n) for v in inc[e] if v2e[v] != e]
    cols = [v2e[v] for e in range(n) for v in inc[e] if v2e[v] != e]
    graph = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, labels = connected_components(graph, directed=True, connection="strong")
    for b in blocks:
        assert len({labels[e] for e in b}) == 1
        assert sum(labels == labels[b[0]]) == len(b)
    position = {e: k for k, b in enumerate(blocks) for e in b}
    for e in range(n):  # every equation only needs variables solved before or with it
        assert all(position[v2e[v]] <= position[e] for v in inc[e])


def pendulum():
    """x' = u, y' = v, u' = -lam x, v' = -lam y - g, x^2 + y^2 = L^2 (index 3)."""
    names = ["x", "y", "u", "v", "lam", "dx", "dy", "du", "dv"]
    der = {"x": "dx", "y": "dy", "u": "du", "v": "dv"}
    idx = {n: k for k, n in enumerate(names)}
    eqs = [{"dx", "u"}, {"dy", "v"}, {"du", "lam", "x"}, {"dv", "lam", "y"}, {"x", "y"}]
    incidence = [sorted(idx[n] for n in e) for e in eqs]
    var_der = [idx[der[n]] if n in der else -1 for n in names]
    return names, incidence, var_der


def test_pantelides_differentiates_the_pendulum_constraint_twice():
    names, incidence, var_der = pendulum()

    def diff_var(v):
        names.append(f"d{names[v]}")
        var_der.append(-1)
        var_der[v] = len(names) - 1
        return len(names) - 1

    def diff_eq(e):
        new = set(incidence[e])
        new |= {var_der[v] for v in incidence[e] if var_der[v] >= 0}
        incidence.append(sorted(new))
        return len(incidence) - 1

    eq_der = pantelides(incidence, var_der, diff_eq, diff_var)

    def times(e):
        k = 0
        while eq_der[e] >= 0:
            e, k = eq_der[e], k + 1
        return k

    assert [times(e) for e in range(5)] == [1, 1, 0, 0, 2]
    assert sorted(names[9:]) == ["ddx", "ddy"]
    # dummy derivatives: 3 at the top level (ddx or ddy, du, dv...), 1 below (dx or dy)
    rng = np.random.default_rng(0)
    dummies = dummy_derivatives(
        eq_der,
        var_der,
        lambda g, z: rng.random((len(g), len(z))),
        lambda v: names[v],
    )
    assert len(dummies) == 4
    assert len({names[d] for d in dummies} & {"dx", "dy"}) == 1


def test_pantelides_rejects_a_structurally_singular_system():
    with pytest.raises(SingularityError) as err:
        pantelides([[0], [0]], [-1, -1], lambda e: 0, lambda v: 0)
    assert err.value.equations == [1]


def test_linear_blocks_are_solved_like_numpy():
    rng = np.random.default_rng(3)
    n = 6
    A = rng.normal(size=(n, n))
    A[np.abs(A) < 0.6] = 0.0
    A += 3 * np.eye(n)
    b = rng.normal(size=n)
    x = [ca.SX.sym(f"x{k}") for k in range(n)]
    p = ca.SX.sym("p")  # a symbolic coefficient keeps the solution symbolic
    res = [sum(A[i, j] * x[j] for j in range(n)) - p * b[i] for i in range(n)]
    inc = [[j for j in range(n) if A[i, j] != 0] for i in range(n)]
    e2v, _ = maximum_matching(n, inc)
    blocks = blt(inc, e2v)
    sol, torn = solve_blocks(res, x, blocks, e2v)
    assert torn == {}
    f = ca.Function("f", [p], [ca.vertcat(*sol)])
    assert np.allclose(np.array(f(2.0)).ravel(), np.linalg.solve(A, 2.0 * b), rtol=1e-12)


def test_nonlinear_block_is_refused_without_start_values_and_torn_with_them():
    x = ca.SX.sym("x")
    with pytest.raises(LinearityError):
        solve_blocks([x * x - 2], [x], [[0]], [0])
    (sol,), torn = solve_blocks([x * x - 2], [x], [[0]], [0], guesses=[1.0])
    assert float(ca.evalf(sol)) == pytest.approx(np.sqrt(2), rel=1e-15)
    assert list(torn) == [0] and torn[0].tearing == (0,)
