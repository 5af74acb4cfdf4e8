"""The template context of a generated controller: one plain, JSON-able dict.

The templates see nothing else, and the dict is written beside the sources as
``<model>_context.json``, so a generated tree can be explained (and re-rendered) from it.
It is built in two steps: :func:`controller_functions` checks the model's names and folds
the constant parameters into the kernel's CasADi function; :func:`controller_context`
adds the kernel work sizes once the kernel exists.
"""

from __future__ import annotations

import math
import re
from typing import Any

import casadi as ca

from mbd import __version__
from mbd.codegen.errors import CodegenError, NoSuchPartition
from mbd.codegen.names import check_c_identifier, check_model_name, check_printable, check_unique
from mbd.guard import StepGuard, input_fallback
from mbd.system import Discrete, Signal, System

__all__ = [
    "PARTS",
    "controller_context",
    "controller_functions",
    "controller_partition",
    "kernel_sizes",
]

PARTS = ("controller",)

_LP64 = {"real": 8, "pointer": 8, "int": 4, "long": 8}
_GUARD_COUNTERS = 4  # <model>_guard_t: unsigned long counters (mbd.guard.GuardCounts)


def controller_partition(system: System, part: str = "controller") -> Discrete:
    """The partition that ``part`` names, with every name checked for C; raises if absent."""
    if part not in PARTS:
        raise NoSuchPartition(
            f"model '{system.name}': unknown part '{part}'; code generation knows: "
            f"{', '.join(PARTS)}"
        )
    disc = system.discrete
    if disc is None:
        raise NoSuchPartition(
            f"model '{system.name}' has no discrete partition, so it has no controller to "
            "generate (part 'controller'); give the model a Discrete partition (z+ = F, y = G)"
        )
    name = system.name
    check_model_name(name)
    upper = name.upper()
    macros = frozenset(
        [f"{upper}_TS", f"{upper}_N_INPUTS", f"{upper}_N_OUTPUTS", f"{upper}_N_STATES"]
        + [f"{upper}_N_PARAMS", f"MBD_{upper}_H"]
    )
    owner = f"model '{name}'"
    for label, sigs in (("input", disc.inputs), ("output", disc.outputs)):
        for s in sigs:
            check_c_identifier(s.name, f"controller {label}", owner, reserved=macros)
        check_unique([s.name for s in sigs], f"controller {label}", owner)
    for s in disc.states:
        check_printable(s.name, "discrete state", owner)
    for g in disc.rates:  # they name the kernels and step functions of the groups
        check_c_identifier(g.name, "rate group", owner, reserved=macros)
    for p in system.parameters:
        if p.tunable:
            check_c_identifier(p.name, "tunable parameter", owner, reserved=macros)
    for s in disc.states:
        _finite(s.start, f"model '{name}': discrete state '{s.name}' start value")
    for s in disc.outputs:
        if s.safe is not None:
            _finite(s.safe, f"model '{name}': output '{s.name}' safe value")
    StepGuard.of(disc)  # refuses input ranges, safe and start values the guard cannot use
    return disc


def _finite(value: float, what: str) -> None:
    if not math.isfinite(value):
        raise CodegenError(f"{what} is {value}; C initialisers need a finite number")


def controller_functions(system: System, part: str = "controller") -> dict[str, ca.Function]:
    """The kernel function of the controller: ``<model>_GF(z, u, p) -> (y, z_next)``.

    One function evaluates the outputs ``y = G`` and the next state ``z_next = F``, so
    their common subexpressions (an anti-windup update needs the saturated output) are
    computed once.  ``p`` holds only the tunable parameters, in model order; constant
    parameters are substituted by their values, so CasADi folds them.  Without states
    the function has the single output ``y``.
    """
    disc = controller_partition(system, part)
    z = ca.SX.sym("z", len(disc.states))
    u = ca.SX.sym("u", len(disc.inputs))
    tunable = [p for p in system.parameters if p.tunable]
    pt = ca.SX.sym("p", len(tunable))
    index = {p.name: i for i, p in enumerate(tunable)}
    full = [pt[index[p.name]] if p.tunable else ca.SX(p.value) for p in system.parameters]
    p_full = ca.vertcat(*full) if full else ca.SX(0, 1)
    y, z_next = disc.G(z, u, p_full), disc.F(z, u, p_full)
    if disc.multirate:
        # one kernel per rate group: its output and state rows of G and F, nothing else
        # (CasADi keeps only the operations those rows depend on)
        kernels = {}
        for g in disc.groups:
            name = f"{system.name}_GF_{g.name}"
            outs = [_rows(y, disc.output_rows(g)), _rows(z_next, disc.state_rows(g))]
            kernels[name] = ca.Function(name, [z, u, pt], outs, ["z", "u", "p"], ["y", "z_next"])
        return kernels
    outs, names = [y], ["y"]
    if disc.states:
        outs.append(z_next)
        names.append("z_next")
    name = f"{system.name}_GF"
    return {name: ca.Function(name, [z, u, pt], outs, ["z", "u", "p"], names)}


def _rows(v: ca.SX, rows: list[int]) -> ca.SX:
    """The entries ``rows`` of the column ``v`` (an empty column for no rows)."""
    return ca.vertcat(*[v[i] for i in rows]) if rows else ca.SX(0, 1)


_SZ = re.compile(r"#define (\w+)_SZ_(ARG|RES|IW|W) (\d+)")


def kernel_sizes(header: str) -> dict[str, dict[str, int]]:
    """Work sizes of each kernel as the generated header declares them (``<fn>_SZ_*``)."""
    sizes: dict[str, dict[str, int]] = {}
    for fn, kind, n in _SZ.findall(header):
        sizes.setdefault(fn, {})[kind.lower()] = int(n)
    return sizes


def _num(x: float | None) -> float | None:
    """A plain float (models may carry NumPy scalars), None kept."""
    return None if x is None else float(x)


def _signal(s: Signal, index: int) -> dict[str, Any]:
    return {
        "index": index,
        "name": s.name,
        "unit": s.unit,
        "description": s.description,
        "start": _num(s.start),
        "min": _num(s.min),
        "max": _num(s.max),
        "safe": _num(s.safe),
    }


def controller_context(
    system: System,
    *,
    kernels_header: str,
    real: str,
    input_hash: str,
    part: str = "controller",
) -> dict[str, Any]:
    """The template context of ``system``'s controller (plain data, JSON-able)."""
    disc = controller_partition(system, part)
    name = system.name
    sizes = kernel_sizes(kernels_header)
    rates = _rate_groups(system, disc)
    if rates:
        kern = {"GF": None, "outputs": ["y", "z_next"]}
        work = {k: max(sizes[g["kernel"]][k] for g in rates) for k in ("arg", "res", "iw", "w")}
    else:
        kern = {"GF": f"{name}_GF", "outputs": ["y", "z_next"] if disc.states else ["y"]}
        work = {k: sizes[kern["GF"]][k] for k in ("arg", "res", "iw", "w")}
    every = [
        {
            "p_index": j,
            "name": p.name,
            "value": _num(p.value),
            "unit": p.unit,
            "description": p.description,
            "min": _num(p.min),
            "max": _num(p.max),
        }
        for j, p in enumerate(system.parameters)
    ]
    tunable = [d for d, p in zip(every, system.parameters) if p.tunable]
    params = [{"index": i, **d} for i, d in enumerate(tunable)]
    constants = [d for d, p in zip(every, system.parameters) if not p.tunable]
    n = {
        "inputs": len(disc.inputs),
        "outputs": len(disc.outputs),
        "states": len(disc.states),
        "params": len(params),
    }
    return {
        "generator": f"mbd {__version__} (CasADi {ca.__version__})",
        "input_hash": input_hash,
        "part": part,
        "real": real,
        "model": {
            "name": name,
            "upper": name.upper(),
            "description": system.description,
            "hash": system.hash,
        },
        "Ts": _num(disc.Ts),
        "n": n,
        "inputs": [
            {**_signal(s, i), "fallback": input_fallback(s)} for i, s in enumerate(disc.inputs)
        ],
        "outputs": [_signal(s, i) for i, s in enumerate(disc.outputs)],
        "states": [_signal(s, i) for i, s in enumerate(disc.states)],
        "params": params,
        "constants": constants,
        "kernels": {"basename": f"{name}_kernels", **kern, "work": work},
        "rates": rates,
        "hyperperiod": disc.hyperperiod,
        "memory": _memory(n, work, rates),
    }


def _rate_groups(system: System, disc: Discrete) -> list[dict[str, Any]]:
    """The rate groups of a multi-rate controller, rate-monotonic (none when single-rate):
    name, index, period in ticks and seconds, offset, kernel, and the rows it owns as
    ``(row in the partition, row in the kernel's result)``."""
    if not disc.multirate:
        return []
    return [
        {
            "index": i,
            "name": g.name,
            "every": g.every,
            "offset": g.offset,
            "period": _num(g.every * disc.Ts),
            "kernel": f"{system.name}_GF_{g.name}",
            "outputs": [{"index": r, "row": j} for j, r in enumerate(disc.output_rows(g))],
            "states": [{"index": r, "row": j} for j, r in enumerate(disc.state_rows(g))],
        }
        for i, g in enumerate(disc.groups)
    ]


def _memory(
    n: dict[str, int], work: dict[str, int], rates: list[dict[str, Any]] | None = None
) -> dict[str, Any]:
    """Bytes of ``<model>_t`` on an LP64 target with ``casadi_real = double``.

    Every array has at least one element (C99 has no empty arrays or structs); the layout
    is that of ``model.in.h``: parameters, states, the guard's counters, then the kernel
    work struct; a multi-rate controller adds its held outputs and tick counter, and the
    kernels' group-sized results.
    """
    r, ptr, i = _LP64["real"], _LP64["pointer"], _LP64["int"]
    params = r * max(1, n["params"])
    states = r * max(1, n["states"])
    guard = _LP64["long"] * _GUARD_COUNTERS
    counts = [n["states"], n["inputs"], n["params"], n["outputs"], n["states"]]
    if rates:
        states += r * max(1, n["outputs"]) + _LP64["long"]  # held outputs, tick
        counts += [max(len(g["outputs"]) for g in rates), max(len(g["states"]) for g in rates)]
    buffers = r * sum(max(1, k) for k in counts)
    tables = ptr * (max(1, work["arg"]) + max(1, work["res"]))
    kernel = r * max(1, work["w"]) + i * max(1, work["iw"])
    work_bytes = -(-(buffers + tables + kernel) // r) * r  # the struct is padded to doubles
    return {
        "target": "LP64, casadi_real = double",
        "params_bytes": params,
        "states_bytes": states,
        "guard_bytes": guard,
        "work_bytes": work_bytes,
        "instance_bytes": params + states + guard + work_bytes,
    }
