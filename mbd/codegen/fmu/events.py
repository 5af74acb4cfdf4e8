"""The event functions of a hybrid plant in the argument layout of the FMU kernels.

The FMU runtime keeps every Float64 variable in one array indexed by value reference
(:mod:`mbd.codegen.fmu.variables`); a hybrid plant's modes sit right after its
parameters, so the kernels read ``q = [p; m]`` as one contiguous slice.  The functions of
:class:`mbd.events.Events` take ``(x, u, p, m, t)`` and the plant's ``f``/``g`` take
``(x, u, p, m)``; :func:`event_kernel_functions` returns them with ``p`` and ``m`` merged:

- ``f(x, u, q) -> xdot`` and ``g(x, u, q) -> y`` (the signature of a smooth plant, so the
  sensitivities and the Co-Simulation integrator work unchanged);
- ``zc(x, u, q, t) -> z`` (event indicators), ``h(x, u, q, t) -> m+`` (mode update) and
  ``r(x, u, q, t) -> x+`` (re-initialisation, evaluated with the updated modes).

Any code that generates C for these functions (the FMU, a compiled simulation loop) can
pass the result to :func:`mbd.codegen.kernels.generate_kernels`.
"""

from __future__ import annotations

import casadi as ca

from mbd.system import Continuous

__all__ = ["event_kernel_functions"]


def event_kernel_functions(cont: Continuous, n_parameters: int) -> dict[str, ca.Function]:
    """``{"f", "g", "zc", "h", "r"}`` of the hybrid partition ``cont`` with ``q = [p; m]``.

    ``n_parameters`` is the length of the System's parameter vector ``p``.
    """
    events = cont.events
    nx, nu, nm = len(cont.states), len(cont.inputs), len(events.modes)
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    q, t = ca.SX.sym("q", n_parameters + nm), ca.SX.sym("t")
    p, m = q[:n_parameters], q[n_parameters:]
    opts = {"cse": True}
    smooth = ["x", "u", "q"]
    out = {
        "f": ca.Function("f", [x, u, q], [cont.f(x, u, p, m)], smooth, ["xdot"], opts),
        "g": ca.Function("g", [x, u, q], [cont.g(x, u, p, m)], smooth, ["y"], opts),
    }
    for name, fn, res in (
        ("zc", events.zc, "z"),
        ("h", events.h, "m_next"),
        ("r", events.r, "x_next"),
    ):
        out[name] = ca.Function(
            name, [x, u, q, t], [fn(x, u, p, m, t)], [*smooth, "t"], [res], opts
        )
    return out
