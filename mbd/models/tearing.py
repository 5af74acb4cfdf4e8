"""Tearing of nonlinear algebraic loops and their damped Newton solution in the expression graph.

Theory and sources: docs/THEORY.md §1.2.

A BLT block that is not linear in its unknowns is *torn* [Elmqvist and Otter 1994,
"Methods for tearing systems of equations in object-oriented modeling", Proc. ESM'94;
Cellier and Kofman 2006, *Continuous System Simulation*, ch. 7]: a few unknowns, the
*tearing variables*, are taken as known, after which the other unknowns follow one by
one from equations that are linear in them, and the equations left over are the
*residuals*, as many as there are tearing variables.  The choice is the greedy
heuristic of Elmqvist and Otter: while some unused equation has exactly one unknown left
and is linear in it (with a coefficient that is not zero), that equation computes it;
when none has, the unknown that occurs in the most unused equations is torn.

The residuals ``R(t) = 0`` are solved by Newton's method with step halving (a damped
Newton method [Deuflhard 2004, *Newton Methods for Nonlinear Problems*, §3.1; Nocedal and
Wright 2006, ch. 11]), unrolled into the CasADi expression graph: :data:`ITERATIONS`
iterations, each trying the steps ``lambda = 1, 1/2, 1/4, 1/8`` and taking the first that
lowers ``|R|``, from the start values of the tearing variables.  So the solution stays a
plain SX expression of the knowns, which MIL evaluates, CasADi differentiates (the
derivative of a converged iterate is that of the implicit function) and code generation
writes to C99 like any other expression.  The loop has converged when the last Newton
step is below :data:`TOLERANCE` relative to the iterate (that step is then taken too, so
the error is of its square); otherwise every unknown of the block is NaN, which a
controller's guard (:mod:`mbd.guard`) counts and holds and MIL reports by the loop's
names (:func:`mbd.simulation.simulate`), never a wrong number.

An unrolled iteration cannot start from the previous solution (the IR's functions are
pure): every evaluation starts from the start values, which is why they are worth
setting near the operating point, as in Modelica.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca

from mbd.models.errors import ModelingError

__all__ = [
    "HALVINGS",
    "ITERATIONS",
    "MAX_TEARING_VARIABLES",
    "MAX_UNROLLED_OPERATIONS",
    "TOLERANCE",
    "TornBlock",
    "TearingError",
    "solve_torn",
    "tear",
]

#: Newton iterations unrolled per loop (a bound, not a count run until convergence).
ITERATIONS = 20
#: Step halvings tried per iteration: lambda = 1, 1/2, ..., 1/2**HALVINGS.
HALVINGS = 3
#: Convergence: the last Newton step is below TOLERANCE * (1 + |t|) (infinity norm).
TOLERANCE = 1e-10
#: Most tearing variables of one loop: the unrolled graph grows with their cube.
MAX_TEARING_VARIABLES = 8
#: Most operations the unrolled iteration of one loop may hold (estimated before unrolling).
MAX_UNROLLED_OPERATIONS = 2_000_000


class TearingError(ModelingError):
    """A loop beyond :data:`MAX_TEARING_VARIABLES` or :data:`MAX_UNROLLED_OPERATIONS`."""


@dataclass(frozen=True)
class TornBlock:
    """The tearing of one block (positions in the block's own lists).

    ``tearing``: the torn unknowns; ``causal``: ``(equation, unknown)`` pairs solved
    explicitly, in order; ``residuals``: the equations left for Newton's method.
    """

    tearing: tuple[int, ...]
    causal: tuple[tuple[int, int], ...]
    residuals: tuple[int, ...]


def _linear_coefficient(res: ca.SX, x: ca.SX) -> ca.SX | None:
    """``d res / d x`` when ``res`` is linear in ``x`` with a coefficient not zero."""
    a = ca.jacobian(res, x)
    if a.is_zero() or ca.depends_on(a, x):
        return None
    return a


def tear(
    residuals: Sequence[ca.SX], unknowns: Sequence[ca.SX], guesses: Sequence[float]
) -> TornBlock:
    """Choose tearing variables and a causal order for one square block.

    Greedy, after Elmqvist and Otter (1994): solve explicitly what one equation linear in
    one remaining unknown gives, else tear the unknown that occurs in the most unused
    equations; ties go to an unknown with a start value (not 0: the modeller said where
    its solution is, and Newton's method starts there), then to the first.  Raises
    :class:`TearingError` beyond :data:`MAX_TEARING_VARIABLES`.
    """
    n = len(unknowns)
    x = ca.vertcat(*unknowns)
    incidence = []
    for r in residuals:
        incidence.append(set(ca.jacobian(r, x).sparsity().get_triplet()[1]))
    known: set[int] = set()
    unused = set(range(len(residuals)))
    causal: list[tuple[int, int]] = []
    tearing: list[int] = []
    while len(known) < n:
        progress = True
        while progress:
            progress = False
            for e in sorted(unused):
                left = incidence[e] - known
                if len(left) != 1:
                    continue
                (v,) = left
                if _linear_coefficient(residuals[e], unknowns[v]) is None:
                    continue
                causal.append((e, v))
                known.add(v)
                unused.discard(e)
                progress = True
        if len(known) == n:
            break
        candidates = [v for v in range(n) if v not in known]
        v = max(candidates, key=lambda c: (sum(c in incidence[e] for e in unused), guesses[c] != 0))
        tearing.append(v)
        known.add(v)
        if len(tearing) > MAX_TEARING_VARIABLES:
            raise TearingError(f"more than {MAX_TEARING_VARIABLES} tearing variables")
    return TornBlock(tuple(tearing), tuple(causal), tuple(sorted(unused)))


def _solve_linear_system(J: ca.SX, b: ca.SX) -> ca.SX:
    return b / J if J.numel() == 1 else ca.solve(J, b)


def solve_torn(
    residuals: Sequence[ca.SX], unknowns: Sequence[ca.SX], guesses: Sequence[float]
) -> tuple[TornBlock, list[ca.SX]]:
    """Tear one block and solve it; return the tearing and every unknown's expression.

    ``residuals`` may hold any symbols besides ``unknowns`` (the knowns of the block);
    the expressions returned hold only those.  ``guesses`` are the unknowns' start values.
    The size of the unrolled iteration is estimated first (:class:`TearingError` beyond
    :data:`MAX_UNROLLED_OPERATIONS`).
    """
    torn = tear(residuals, unknowns, guesses)
    t = ca.vertcat(*(unknowns[v] for v in torn.tearing))
    # the explicit unknowns as expressions of the tearing variables and the knowns
    explicit_syms: list[ca.SX] = []
    explicit_vals: list[ca.SX] = []
    for e, v in torn.causal:
        r = residuals[e]
        if explicit_syms:
            r = ca.substitute([r], explicit_syms, explicit_vals)[0]
        a = ca.jacobian(r, unknowns[v])
        val = -ca.substitute(r, unknowns[v], ca.SX(0)) / a
        explicit_syms.append(unknowns[v])
        explicit_vals.append(val)
    R = ca.vertcat(*(residuals[e] for e in torn.residuals))
    if explicit_syms:
        R = ca.substitute([R], explicit_syms, explicit_vals)[0]
    knowns = [s for s in ca.symvar(R) if not ca.depends_on(s, t)]
    k = ca.vertcat(*knowns) if knowns else ca.SX(0, 1)
    residual_fn = ca.Function("torn_residual", [t, k], [R])
    newton_fn = ca.Function("torn_newton", [t, k], [R, ca.jacobian(R, t)])
    per_iteration = HALVINGS * residual_fn.n_instructions() + newton_fn.n_instructions()
    estimate = (ITERATIONS + 1) * (per_iteration + t.numel() ** 3)  # with the linear solves
    if estimate > MAX_UNROLLED_OPERATIONS:
        raise TearingError(
            f"its unrolled Newton iteration would hold about {estimate:.3g} operations, more "
            f"than {MAX_UNROLLED_OPERATIONS:.3g}"
        )
    ti = ca.SX(ca.DM([guesses[v] for v in torn.tearing]))
    for _ in range(ITERATIONS):
        r, J = newton_fn(ti, k)
        step = _solve_linear_system(J, -r)
        level = ca.norm_2(r)
        lam = 0.5**HALVINGS
        nxt = ti + lam * step
        for h in reversed(range(HALVINGS)):  # the largest step that lowers |R| wins
            lam = 0.5**h
            trial = ti + lam * step
            nxt = ca.if_else(ca.norm_2(residual_fn(trial, k)) < level, trial, nxt)
        ti = nxt
    r, J = newton_fn(ti, k)
    step = _solve_linear_system(J, -r)
    converged = ca.norm_inf(step) <= TOLERANCE * (1 + ca.norm_inf(ti))
    t_sol = ca.if_else(converged, ti + step, ca.SX.nan(t.shape))  # NaN compares false: unconverged
    values: list[ca.SX] = [ca.SX(0)] * len(unknowns)
    for j, v in enumerate(torn.tearing):
        values[v] = t_sol[j]
    if explicit_vals:
        solved = ca.substitute(explicit_vals, [t], [t_sol])
        for (_, v), val in zip(torn.causal, solved):
            values[v] = val
    return torn, values
