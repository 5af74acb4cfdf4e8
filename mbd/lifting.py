"""Linearisation of a sampled (multi-rate) model over one frame: the lifted system.

A multi-rate controller is periodically time-varying at its base period ``Ts``: at each
tick only the rate groups due take their rows of ``F`` and ``G`` (mbd.system.RateGroup).
It has no single-period transfer function, but over one *frame*, the hyperperiod
``N Ts`` (``N`` the least common multiple of the groups' ``every``), it is time-invariant.
Lifting stacks the ``N`` ticks of a frame: the lifted input holds ``u_0 .. u_(N-1)``, the
lifted output ``y_0 .. y_(N-1)`` and the state is sampled at the frame's first tick, so
``xi_(j+1) = A xi_j + B U_j`` and ``Y_j = C xi_j + D U_j`` with period ``N Ts``
(docs/THEORY.md §1.9: Chen and Francis, *Optimal Sampled-Data Control Systems*, 1995,
ch. 8; Kranc's switch decomposition, IRE Trans. Automatic Control, 1957).  The eigenvalues of
``A`` are the frame's poles: the model near its operating point decays like
``rho(A)^j`` per frame.

With a plant the frame map is the closed loop's sampled-data linearisation: the plant's
Jacobians discretised exactly under the zero-order hold of one base period
(``exp([[A, B], [0, 0]] Ts)``, Franklin, Powell & Workman, *Digital Control of Dynamic
Systems*, 3rd ed., section 4.3.3), and each tick ordered as mbd's MIL simulation orders it
(docs/THEORY.md §1.3): the plant outputs with the held controller outputs, then the due
groups' ``G`` and ``F``, then the plant over the base period with the new controller
outputs.  External inputs are held over each base period.

The state ``xi`` is the plant state, the controller state and the held outputs: in a
closed loop every controller output (the plant reads it held), alone the outputs of
groups not due at every tick (the value held from the group's last tick is state).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg

from mbd.system import InconsistentSystem, System, input_sources

__all__ = ["FrameLinearization", "frame_linearization"]


@dataclass(frozen=True)
class FrameLinearization:
    """The lifted linear system of one frame (``N`` base ticks, period ``dt = N Ts``).

    ``inputs`` and ``outputs`` are named ``name[k]`` for tick ``k`` of the frame; the
    ``states`` are the plant's, the controller's, then ``hold(name)`` for a held output.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    ticks: int
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    @property
    def poles(self) -> np.ndarray:
        """The eigenvalues of ``A``: the frame's poles (discrete time, period ``dt``)."""
        return np.linalg.eigvals(self.A) if self.A.size else np.zeros(0, dtype=complex)


def _jacobians(fa: ca.Function, fb: ca.Function, x: np.ndarray, u: np.ndarray, p: np.ndarray):
    xs, us = ca.SX.sym("x", fa.size1_in(0)), ca.SX.sym("u", fa.size1_in(1))
    fx, gx = fa(xs, us, p), fb(xs, us, p)
    lin = ca.Function(
        "frame_jacobians",
        [xs, us],
        [ca.jacobian(fx, xs), ca.jacobian(fx, us), ca.jacobian(gx, xs), ca.jacobian(gx, us)],
    )
    return tuple(m.full() for m in lin(x, u))  # keeps empty shapes such as (n, 0)


def _vector(given, signals, label: str, where: str) -> np.ndarray:
    names = [s.name for s in signals]
    if given is None:
        return np.array([s.start for s in signals], dtype=float)
    if isinstance(given, Mapping):
        unknown = sorted(set(given) - set(names))
        if unknown:
            raise InconsistentSystem(
                f"{where}: no {label} {unknown[0]!r}; its {label}s are: {', '.join(names)}"
            )
        return np.array([float(given.get(s.name, s.start)) for s in signals])
    v = np.asarray(given, dtype=float).ravel()
    if v.size != len(names):
        raise InconsistentSystem(f"{where}: {v.size} {label} values given, expected {len(names)}")
    return v


def _zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation under a zero-order hold of period ``T``."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A * T, B * T
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:]


def frame_linearization(
    system: System,
    x0: Sequence[float] | Mapping[str, float] | None = None,
    z0: Sequence[float] | Mapping[str, float] | None = None,
    u0: Sequence[float] | Mapping[str, float] | None = None,
    params: Mapping[str, float] | None = None,
) -> FrameLinearization:
    """Linearise ``system`` (a discrete partition, with or without a plant) over one frame.

    The Jacobians are taken at the plant state ``x0``, the controller state ``z0`` and the
    external inputs ``u0`` (default: their start values), with the controller outputs at
    their start values for the plant's operating input: an equilibrium gives the
    linearisation about it, any other point the Jacobians there.
    """
    from mbd.events import require_no_events

    disc, cont = system.discrete, system.continuous
    where = f"model '{system.name}'"
    if disc is None:
        raise InconsistentSystem(
            f"{where} has no discrete partition, hence no frame; use System.linearize()"
        )
    if cont is not None and getattr(cont, "events", None) is not None:
        require_no_events(system, "linearisation")
    p = system.parameter_vector(params)
    n = disc.hyperperiod
    groups = disc.groups
    z = _vector(z0, disc.states, "discrete state", where)
    e = _vector(u0, system.inputs, "input", where)
    yd0 = np.array([s.start for s in disc.outputs], dtype=float)
    src_d = input_sources(system, disc)
    pools0 = {"ext": e, "disc": yd0}
    if cont is not None:
        x = _vector(x0, cont.states, "state", where)
        src_c = input_sources(system, cont)
        uc0 = np.array([pools0[k][i] for k, i in src_c], dtype=float)
        pools0["cont"] = np.asarray(cont.g(x, uc0, p), dtype=float).ravel()
        Ac, Bc, Cc, Dc = _jacobians(cont.f, cont.g, x, uc0, p)
        Phi, Gam = _zoh(Ac, Bc, disc.Ts)
    ud0 = np.array([pools0[k][i] for k, i in src_d], dtype=float)
    Ad, Bd, Cd, Dd = _jacobians(disc.F, disc.G, z, ud0, p)

    nx = len(cont.states) if cont is not None else 0
    nz, nyd, ne = len(disc.states), len(disc.outputs), len(system.inputs)
    every_tick = {r for g in groups if g.every == 1 for r in disc.output_rows(g)}
    held = [r for r in range(nyd) if cont is not None or r not in every_tick]
    nxi = nx + nz + len(held)
    width = nxi + n * ne  # every quantity is a matrix acting on [xi_0; e_0; ..; e_(N-1)]
    X = np.eye(nx, width)
    Z = np.eye(nz, width, nx)
    Y = np.zeros((nyd, width))  # the controller outputs as the plant reads them
    for j, r in enumerate(held):
        Y[r, nx + nz + j] = 1.0
    out_names = system.output_names
    rows_out = []
    for k in range(n):
        E = np.zeros((ne, width))
        E[:, nxi + k * ne : nxi + (k + 1) * ne] = np.eye(ne)
        pools = {"ext": E, "disc": Y}
        if cont is not None:
            Uc = np.vstack([pools[s][i] for s, i in src_c]) if src_c else np.zeros((0, width))
            pools["cont"] = Cc @ X + Dc @ Uc
        Ud = np.vstack([pools[s][i] for s, i in src_d]) if src_d else np.zeros((0, width))
        Yn, Zn = Cd @ Z + Dd @ Ud, Ad @ Z + Bd @ Ud
        Y, Z = Y.copy(), Z.copy()
        for g in groups:
            if g.due(k):
                Y[disc.output_rows(g)] = Yn[disc.output_rows(g)]
                Z[disc.state_rows(g)] = Zn[disc.state_rows(g)]
        pools["disc"] = Y
        if cont is not None:
            Uc = np.vstack([pools[s][i] for s, i in src_c]) if src_c else np.zeros((0, width))
            pools["cont"] = Cc @ X + Dc @ Uc  # the plant outputs of the tick, as recorded
            X = Phi @ X + Gam @ Uc
        tick_out = {name: pools["disc"][i] for i, name in enumerate(disc.output_names)}
        if cont is not None:
            tick_out.update({nm: pools["cont"][i] for i, nm in enumerate(cont.output_names)})
        rows_out.append(np.vstack([tick_out[nm] for nm in out_names]) if out_names else
                        np.zeros((0, width)))  # fmt: skip
    nxt = np.vstack([X, Z, Y[held]])
    Yl = np.vstack(rows_out)
    state_names = (
        *(cont.state_names if cont is not None else ()),
        *disc.state_names,
        *(f"hold({disc.output_names[r]})" for r in held),
    )
    return FrameLinearization(
        A=nxt[:, :nxi],
        B=nxt[:, nxi:],
        C=Yl[:, :nxi],
        D=Yl[:, nxi:],
        dt=n * disc.Ts,
        ticks=n,
        states=tuple(state_names),
        inputs=tuple(f"{s.name}[{k}]" for k in range(n) for s in system.inputs),
        outputs=tuple(f"{nm}[{k}]" for k in range(n) for nm in out_names),
    )
