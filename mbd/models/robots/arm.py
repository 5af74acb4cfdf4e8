"""``RobotArm``: a serial DH manipulator with kinematics, dynamics and a plant System.

Theory and sources: docs/THEORY.md §5.

The arm keeps its links and builds CasADi functions once (``arm.functions``, callable
on SX symbols so controllers and plants embed them); the NumPy methods call those.
Dynamics are ``tau = H(q) q'' + h(q, q')`` where ``H`` includes the motor armature
``G^2 Jm`` (when ``armature=True``) and ``h = C(q, q') q' + g(q)`` includes the joint
friction (when ``friction=True``), the convention of Robotics Toolbox for Python's
``rne``: ``inverse_dynamics`` is that toolbox's ``rne``, ``mass_matrix`` its
``inertia``, ``gravity`` its ``gravload``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from functools import cached_property, partial
from typing import Any

import casadi as ca
import numpy as np

from mbd.models.robots.base_parameters import apply_map, base_parameter_map, sparse_regrouping
from mbd.models.robots.composite_inertia import mass_matrix
from mbd.models.robots.dh import DHLink, InvalidLink
from mbd.models.robots.inertials import (
    INERTIAL_NAMES,
    LinkInertials,
    inertial_parameters,
    link_inertials,
    parameter_values,
)
from mbd.models.robots.kinematics import (
    forward_kinematics,
    geometric_jacobian,
    jacobian_derivative,
)
from mbd.models.robots.lagrange import LagrangeDynamics
from mbd.models.robots.newton_euler import STANDARD_GRAVITY, Payload, joint_drive_torque, rnea
from mbd.system import Continuous, ModelError, Parameter, Signal, System

__all__ = ["InvalidJointValues", "RobotArm", "spd_solve"]

InverseGeometry = Callable[["RobotArm", np.ndarray, np.ndarray | None], np.ndarray]


class InvalidJointValues(ModelError):
    """Joint values (q, qd, qdd, tau) of the wrong size for the arm."""


def spd_solve(H: ca.SX, b: ca.SX) -> ca.SX:
    """Solve ``H x = b`` for symmetric positive definite ``H`` by Cholesky (symbolic)."""
    n = H.shape[0]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = H[j, j] - sum((L[j][k] ** 2 for k in range(j)), ca.SX(0))
        L[j][j] = ca.sqrt(s)
        for i in range(j + 1, n):
            L[i][j] = (H[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))) / L[j][j]
    y = [None] * n
    for i in range(n):
        y[i] = (b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))) / L[i][i]
    x = [None] * n
    for i in range(n - 1, -1, -1):
        x[i] = (y[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))) / L[i][i]
    return ca.vertcat(*x)


def _function(name: str, args: list, names: list[str], out: ca.SX, out_name: str) -> ca.Function:
    return ca.Function(name, args, [ca.densify(out)], names, [out_name], {"cse": True})


class _BufferCall:
    """Zero-copy evaluation of a dense CasADi Function on NumPy vectors (``Function.buffer``).

    Python-side conversion dominates a CasADi call on NumPy arrays (about 100 us for
    three vectors); writing into preallocated buffers takes a few microseconds.
    """

    def __init__(self, f: ca.Function) -> None:
        self._buf, self._eval = f.buffer()
        self._args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self._out = np.zeros(f.nnz_out(0))
        self._shape = (f.size1_out(0), f.size2_out(0))
        for i, a in enumerate(self._args):
            self._buf.set_arg(i, memoryview(a))
        self._buf.set_res(0, memoryview(self._out))

    def __call__(self, args: list[np.ndarray]) -> np.ndarray:
        for dst, src in zip(self._args, args):
            dst[:] = src
        self._eval()
        return self._out.reshape(self._shape, order="F").copy()


class RobotArm:
    """A serial manipulator from a standard DH table with inertials.

    Parameters
    ----------
    links:
        The DH links, base to tip.
    name:
        Identifier (a C identifier; used for the plant System).
    gravity:
        Gravitational acceleration in the world frame [m/s^2].
    base, tool:
        4x4 poses of frame 0 in the world and of the tool in frame n.
    armature, friction:
        Include the motor armature ``G^2 Jm`` and the joint friction in the dynamics.
    inverse_geometry:
        Closed-form solver ``f(arm, T, q_prev) -> q``; without it
        :meth:`inverse_kinematics` uses damped least squares.
    payload_max:
        Upper end of the payload mass range [kg] of the plant's ``payload`` parameter.
    q_home:
        The joint configuration a robot program starts from when none is given (ARPS
        ``RUN``, :func:`mbd.planning.arps.run`); default all zeros.
    description:
        One line for listings (say where the data come from).
    """

    def __init__(
        self,
        links: Sequence[DHLink],
        name: str = "arm",
        *,
        gravity: Sequence[float] = STANDARD_GRAVITY,
        base: np.ndarray | None = None,
        tool: np.ndarray | None = None,
        armature: bool = True,
        friction: bool = True,
        inverse_geometry: InverseGeometry | None = None,
        payload_max: float = 1.0,
        q_home: Sequence[float] | None = None,
        description: str = "",
    ) -> None:
        if not links:
            raise InvalidLink(f"robot '{name}': needs at least one link; give a list of DHLink")
        home = np.zeros(len(links)) if q_home is None else np.asarray(q_home, dtype=float)
        if home.shape != (len(links),) or not np.all(np.isfinite(home)):
            raise InvalidLink(
                f"robot '{name}': q_home must be {len(links)} finite joint values, got {q_home!r}"
            )
        self.links = tuple(links)
        self.name = name
        self.gravity_vector = np.asarray(gravity, dtype=float).reshape(3)
        self.base = np.eye(4) if base is None else np.asarray(base, dtype=float)
        self.tool = np.eye(4) if tool is None else np.asarray(tool, dtype=float)
        self.armature = armature
        self.friction = friction
        self.inverse_geometry = inverse_geometry
        self.payload_max = float(payload_max)
        self.q_home = home
        self.description = description
        self.functions = self._build_functions()
        self._callers: dict[str, _BufferCall] = {}

    # ----------------------------------------------------------------- structure
    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return len(self.links)

    @property
    def joint_names(self) -> list[str]:
        return [f"q{i + 1}" for i in range(self.n)]

    @property
    def qlim(self) -> np.ndarray:
        """Joint ranges (n x 2), ``+-inf`` where a link has none."""
        return np.array(
            [link.qlim if link.qlim is not None else (-np.inf, np.inf) for link in self.links],
            dtype=float,
        )

    @cached_property
    def base_map(self) -> np.ndarray:
        """``P`` (10n x 10n): the standard inertial parameters to their base parameters.

        ``tau(pi) = tau(P pi)`` for every motion; see
        :func:`~mbd.models.robots.base_parameters.base_parameter_map`.
        """
        return base_parameter_map(self.links, self.gravity_vector, self.base)

    @cached_property
    def lagrange(self) -> LagrangeDynamics:
        """The SymPy Lagrange equations (``D_ij``, ``D_ijk``, ``D_i``) of the rigid arm.

        Includes the armature when the arm has it; friction is not part of the Lagrangian.
        """
        g_base = self.base[:3, :3].T @ self.gravity_vector
        return LagrangeDynamics(self.links, g_base, armature=self.armature)

    def symbolic_dynamics(
        self,
        q: ca.SX,
        qd: ca.SX,
        qdd: ca.SX,
        *,
        payload: Payload | None = None,
        B: Any = None,
        Tc_plus: Any = None,
        Tc_minus: Any = None,
        gravity: bool = True,
        friction: bool | None = None,
        inertials: Any = None,
    ) -> ca.SX:
        """Inverse dynamics as an SX expression, with optional symbolic payload and friction.

        ``friction`` (default: the arm's setting) switches the friction terms, whose
        coefficients ``B``, ``Tc_plus``, ``Tc_minus`` may be given (e.g. as symbols);
        ``inertials`` are the links' standard inertial parameters (see :meth:`regrouped`).
        """
        g = self.gravity_vector if gravity else np.zeros(3)
        tau = rnea(self.links, q, qd, qdd, g, self.base, payload, self.regrouped(inertials))
        fr = self.friction if friction is None else friction
        return tau + joint_drive_torque(
            self.links, qd, qdd, self.armature, fr, B, Tc_plus, Tc_minus
        )

    def symbolic_mass_matrix(
        self, q: ca.SX, *, payload: Payload | None = None, inertials: Any = None
    ) -> ca.SX:
        """``H(q)`` as an SX expression by composite rigid bodies, armature included.

        ``payload`` and ``inertials`` as for :meth:`symbolic_dynamics`; the same ``H`` as
        the Jacobian of those forces by ``q''``, in about half the operations.
        """
        H = mass_matrix(self.links, q, self.regrouped(inertials), payload)
        if self.armature:
            H = H + ca.diag(ca.DM([lk.G**2 * lk.Jm for lk in self.links]))
        return H

    def regrouped(self, inertials: Any = None) -> list[LinkInertials]:
        """Each link's inertial data for the recursions, from its standard parameters.

        ``inertials`` holds the 10n standard inertial parameters (numbers or SX, in
        :meth:`inertial_parameters` order; default: the links' own).  The numbers among
        them are regrouped into base parameters (:attr:`base_map`), the symbols only where
        a parameter regroups into at most three others (a multiply-add each per call):
        ``Y P pi_c + Y Q pi_s = Y pi``, the same forces for every motion, fewer operations.
        """
        if inertials is None:
            inertials = [p.value for p in self.inertial_parameters()]
        values = [inertials[k] for k in range(self.base_map.shape[0])]
        numeric = [isinstance(v, (int, float, np.floating)) for v in values]
        pi = apply_map(self.base_map, [v if num else 0.0 for v, num in zip(values, numeric)])
        symbols = [ca.SX(0) if num else ca.SX(v) for v, num in zip(values, numeric)]
        pi = pi + apply_map(sparse_regrouping(self.base_map), symbols)
        k = len(INERTIAL_NAMES)
        return [link_inertials([pi[k * j + i] for i in range(k)]) for j in range(self.n)]

    def inertial_parameters(self, suffix: str = "", tunable: Iterable[str] = ()) -> list[Parameter]:
        """The links' standard inertial parameters as model parameters (10 per link).

        Named ``<NAME>_<joint><suffix>`` (``XX_q1 .. M_q1, XX_q2 ..``, see
        :mod:`~mbd.models.robots.inertials`), valued from the links; the names or
        ``fnmatch`` patterns in ``tunable`` are declared tunable, the rest constant.
        """
        return inertial_parameters(
            self.links,
            self.joint_names,
            suffix=suffix,
            tunable=tunable,
            owner=f"robot '{self.name}'",
        )

    def dynamics_functions(self, tunable: Iterable[str] = ()) -> dict[str, ca.Function]:
        """CasADi functions of the dynamics, with the ``tunable`` inertial parameters as inputs.

        ``inverse_dynamics(q, qd, qdd)``, ``mass_matrix(q)``, ``bias_forces(q, qd)``,
        ``gravity(q)``, ``forward_dynamics(q, qd, tau)``.  ``tunable`` names (or
        ``fnmatch`` patterns of) parameters of :meth:`inertial_parameters`; when it
        matches any, every function takes their values as a last input ``p`` (in that
        order) and the others are folded into the expressions as constants, as all are
        in :attr:`functions`.
        """
        n = self.n
        q, qd, qdd, tau = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd", "tau"))
        chosen = [p for p in self.inertial_parameters(tunable=tunable) if p.tunable]
        p = ca.SX.sym("p", len(chosen))
        extra, extra_name = ([p], ["p"]) if chosen else ([], [])
        inertials = parameter_values(
            self.inertial_parameters(), {par.name: p[i] for i, par in enumerate(chosen)}
        )
        zero = ca.SX.zeros(n)
        dyn = partial(self.symbolic_dynamics, inertials=inertials)
        inv = dyn(q, qd, qdd)
        H = self.symbolic_mass_matrix(q, inertials=inertials)
        h = dyn(q, qd, zero)
        g = dyn(q, zero, zero)
        qdd_fd = spd_solve(H, tau - h)

        def fn(name, args, names, out, out_name):
            return _function(name, args + extra, names + extra_name, out, out_name)

        return {
            "inverse_dynamics": fn(
                "inverse_dynamics", [q, qd, qdd], ["q", "qd", "qdd"], inv, "tau"
            ),
            "mass_matrix": fn("mass_matrix", [q], ["q"], H, "H"),
            "bias_forces": fn("bias_forces", [q, qd], ["q", "qd"], h, "h"),
            "gravity": fn("gravity", [q], ["q"], g, "g"),
            "forward_dynamics": fn(
                "forward_dynamics", [q, qd, tau], ["q", "qd", "tau"], qdd_fd, "qdd"
            ),
        }

    def _build_functions(self) -> dict[str, ca.Function]:
        q, qd = ca.SX.sym("q", self.n), ca.SX.sym("qd", self.n)
        T = forward_kinematics(self.links, q, self.base, self.tool)
        J = geometric_jacobian(self.links, q, self.base, self.tool)
        Jd = jacobian_derivative(self.links, q, qd, self.base, self.tool)
        fn = _function
        return {
            **self.dynamics_functions(),
            "forward_kinematics": fn("forward_kinematics", [q], ["q"], T, "T"),
            "jacobian": fn("jacobian", [q], ["q"], J, "J"),
            "jacobian_derivative": fn("jacobian_derivative", [q, qd], ["q", "qd"], Jd, "Jd"),
        }

    # ----------------------------------------------------------------- NumPy API
    def _vec(self, v: Any, what: str) -> np.ndarray:
        a = np.asarray(v, dtype=float).reshape(-1)
        if a.size != self.n:
            raise InvalidJointValues(
                f"robot '{self.name}': {what} has {a.size} values, expected {self.n} "
                f"({', '.join(self.joint_names)})"
            )
        return a

    def _call(self, name: str, *args: tuple[Any, str]) -> np.ndarray:
        if name not in self._callers:
            self._callers[name] = _BufferCall(self.functions[name])
        return self._callers[name]([self._vec(v, what) for v, what in args])

    def forward_kinematics(self, q: Sequence[float]) -> np.ndarray:
        """The 4x4 tool pose in the world."""
        return self._call("forward_kinematics", (q, "q"))

    def jacobian(self, q: Sequence[float]) -> np.ndarray:
        """The 6xn geometric Jacobian of the tool point (rows ``v``, then ``w``; world frame)."""
        return self._call("jacobian", (q, "q"))

    def jacobian_derivative(self, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
        """``J'(q, q')``, so that ``(a, eps) = J q'' + J' q'``."""
        return self._call("jacobian_derivative", (q, "q"), (qd, "qd"))

    def mass_matrix(self, q: Sequence[float]) -> np.ndarray:
        """``H(q)`` (n x n), including the armature when the arm has it."""
        return self._call("mass_matrix", (q, "q"))

    def bias_forces(self, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
        """``h(q, q') = C(q, q') q' + g(q)`` (plus joint friction when the arm has it)."""
        return self._call("bias_forces", (q, "q"), (qd, "qd")).reshape(-1)

    def gravity(self, q: Sequence[float]) -> np.ndarray:
        """``g(q)``: the joint forces that hold the arm at rest against gravity."""
        return self._call("gravity", (q, "q")).reshape(-1)

    def inverse_dynamics(
        self, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float]
    ) -> np.ndarray:
        """``tau = H(q) q'' + h(q, q')``."""
        return self._call("inverse_dynamics", (q, "q"), (qd, "qd"), (qdd, "qdd")).reshape(-1)

    def forward_dynamics(
        self, q: Sequence[float], qd: Sequence[float], tau: Sequence[float]
    ) -> np.ndarray:
        """``q'' = H(q)^-1 (tau - h(q, q'))``."""
        return self._call("forward_dynamics", (q, "q"), (qd, "qd"), (tau, "tau")).reshape(-1)

    def inverse_kinematics(
        self, T: np.ndarray, q_prev: Sequence[float] | None = None
    ) -> np.ndarray:
        """Joint values that put the tool at pose ``T``, closest to ``q_prev``.

        Uses the arm's closed-form inverse geometry when it has one, else damped least
        squares from ``q_prev`` (or zero).  Raises
        :class:`~mbd.models.robots.inverse_geometry.OutOfWorkspace` when no solution
        reaches ``T``.
        """
        from mbd.models.robots.inverse_geometry import damped_least_squares

        T = np.asarray(T, dtype=float)
        prev = None if q_prev is None else self._vec(q_prev, "q_prev")
        if self.inverse_geometry is not None:
            return self.inverse_geometry(self, T, prev)
        return damped_least_squares(self, T, prev)

    # ----------------------------------------------------------------- plant
    def component(self, **modifiers: Any) -> Any:
        """The arm as an :class:`~mbd.models.robots.component.ArmComponent` (joint flanges)."""
        from mbd.models.robots.component import ArmComponent

        return ArmComponent(self, **modifiers)

    def plant(self, name: str | None = None) -> System:
        """The arm as a continuous plant System (states ``q_i``, ``qd_i``; inputs ``tau_i``).

        Parameters are the payload mass ``payload`` (a point mass at the tool point,
        uncertain in ``[0, payload_max]``) and the friction of each joint,
        ``B_qi``, ``Tc_plus_qi``, ``Tc_minus_qi`` (motor side, as in :class:`DHLink`;
        zero when the arm was built without friction).
        """
        n, names = self.n, self.joint_names
        q, qd, tau = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("tau", n)
        m_p = ca.SX.sym("payload")
        B, Tp, Tm = (ca.SX.sym(s, n) for s in ("B", "Tc_plus", "Tc_minus"))
        payload = Payload(m_p, self.tool[:3, 3])
        zero = ca.SX.zeros(n)
        kw = {"payload": payload, "B": B, "Tc_plus": Tp, "Tc_minus": Tm, "friction": True}
        H = self.symbolic_mass_matrix(q, payload=payload)
        h = self.symbolic_dynamics(q, qd, zero, **kw)
        qdd = spd_solve(H, tau - h)
        units = [link.unit for link in self.links]
        eunits = [link.effort_unit for link in self.links]
        states = [Signal(k, u, description=f"joint {k} position") for k, u in zip(names, units)]
        states += [
            Signal(f"qd{i + 1}", f"{u}/s", description=f"joint {k} velocity")
            for i, (k, u) in enumerate(zip(names, units))
        ]
        inputs = [
            Signal(f"tau{i + 1}", e, description=f"joint {k} drive force/torque")
            for i, (k, e) in enumerate(zip(names, eunits))
        ]
        params = [
            Parameter(
                "payload",
                0.0,
                "kg",
                "payload point mass at the tool point",
                min=0.0,
                max=self.payload_max,
            )
        ]
        for i, link in enumerate(self.links):
            on = self.friction
            k = names[i]
            params += [
                Parameter(
                    f"B_{k}",
                    link.B if on else 0.0,
                    "N m s/rad",
                    f"motor viscous friction of joint {k} (motor side)",
                ),
                Parameter(
                    f"Tc_plus_{k}",
                    link.Tc[0] if on else 0.0,
                    "N m",
                    f"motor Coulomb friction of joint {k} for qd > 0 (motor side)",
                ),
                Parameter(
                    f"Tc_minus_{k}",
                    link.Tc[1] if on else 0.0,
                    "N m",
                    f"motor Coulomb friction of joint {k} for qd < 0 (motor side)",
                ),
            ]
        p = ca.vertcat(m_p, *[ca.vertcat(B[i], Tp[i], Tm[i]) for i in range(n)])
        x = ca.vertcat(q, qd)
        cont = Continuous.from_sx(
            states=states,
            inputs=inputs,
            outputs=states,
            x=x,
            u=tau,
            p=p,
            xdot=ca.vertcat(qd, qdd),
            y=x,
        )
        equations = self.lagrange.equations()
        metadata: dict[str, Any] = {
            "robot": {"dof": n, "joints": "".join(link.joint for link in self.links)},
            "equations": equations,
            "equation_counts": {
                k.split()[-1]: len(v) for k, v in equations.items() if k != "Lagrange form"
            },
        }
        return System(
            name or self.name,
            parameters=params,
            continuous=cont,
            description=self.description or f"{n}-DOF serial robot arm",
            metadata=metadata,
        )
