"""Directional and adjoint derivatives of a plant, as CasADi functions for the kernels.

For ``e = [f(x, u, q); g(x, u, q)]`` (state derivatives, then outputs; ``q`` the kernels'
parameter vector: the parameters, then a hybrid plant's modes):

- ``jvp(x, u, q, sx, su, sq) = de/d(x, u, q) [sx; su; sq]`` (forward, FMI directional
  derivative);
- ``vjp(x, u, q, w) = (de/d(x, u, q))^T w`` (reverse, FMI 3 adjoint derivative).

The parameters are knowns because FMI 3 counts them as such wherever the model structure
lists them as dependencies (FMI 3.0 section 2.4.8), and so does FMI 2 for the initial
unknowns in Initialization Mode (FMI 2.0.4, ``fmi2GetDirectionalDerivative``).  Both are
exact (algorithmic differentiation), generated C like ``f`` and ``g``.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["sensitivity_functions"]


def sensitivity_functions(f: ca.Function, g: ca.Function) -> dict[str, ca.Function]:
    """``{"jvp": ..., "vjp": ...}`` for the plant functions ``f`` and ``g``."""
    x, u, q = (ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(("x", "u", "q")))
    e = ca.vertcat(f(x, u, q), g(x, u, q))
    v = ca.vertcat(x, u, q)
    sx, su, sq = (ca.SX.sym(n, s.numel()) for n, s in (("sx", x), ("su", u), ("sq", q)))
    w = ca.SX.sym("w", e.numel())
    jvp = ca.Function("jvp", [x, u, q, sx, su, sq], [ca.jtimes(e, v, ca.vertcat(sx, su, sq))])
    vjp = ca.Function("vjp", [x, u, q, w], [ca.jtimes(e, v, w, True)])
    return {"jvp": jvp, "vjp": vjp}
