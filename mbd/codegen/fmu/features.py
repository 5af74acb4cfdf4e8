"""Model features that decide which FMI interfaces an FMU can honestly provide.

Model Exchange hands the right-hand side to the importer's variable-step integrator, so
it must be smooth between events.  A plant with state events (:mod:`mbd.events`) switches
only through its modes, which change at events, and exports its indicators; a plant whose
derivatives switch without declared events (comparisons, ``if_else``, ``sign``,
``floor``, ...) is exported for Co-Simulation only (fixed-step RK4, like mbd's MIL
reference), and the reason is named.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["discontinuities"]

_DISCONTINUOUS = {
    "OP_LT": "comparison '<'",
    "OP_LE": "comparison '<='",
    "OP_EQ": "comparison '=='",
    "OP_NE": "comparison '!='",
    "OP_NOT": "logical not",
    "OP_AND": "logical and",
    "OP_OR": "logical or",
    "OP_IF_ELSE_ZERO": "if_else",
    "OP_SIGN": "sign",
    "OP_COPYSIGN": "copysign",
    "OP_FLOOR": "floor",
    "OP_CEIL": "ceil",
    "OP_FMOD": "fmod",
    "OP_REMAINDER": "remainder",
}
_CODES = {getattr(ca, k): v for k, v in _DISCONTINUOUS.items() if hasattr(ca, k)}


def discontinuities(fn: ca.Function) -> list[str]:
    """The discontinuous operations in ``fn`` (sorted labels; empty: smooth)."""
    sx = fn if fn.is_a("SXFunction") else fn.expand()
    found = {
        _CODES[op]
        for op in (sx.instruction_id(k) for k in range(sx.n_instructions()))
        if op in _CODES
    }
    return sorted(found)
