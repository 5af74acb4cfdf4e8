"""Nonlinear algebraic loops torn and solved by damped Newton iterations (mbd.models.tearing).

References no one here wrote: the Dottie number, the fixed point of cos (0.7390851332151607,
OEIS A003957); the diode-resistor circuit's current in closed form through Lambert's W
(Banwell and Jayakumar, Electronics Letters 36(4), 2000), evaluated by SciPy's
``lambertw``; SciPy's Brent root finder.
Each is checked in MIL and in generated C: the compiled controller, the compiled MIL
engine (the plant's C) and FMUs run by fmpy.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.special import lambertw

from mbd.codegen import CompiledController, build_shared, generate
from mbd.codegen.compiled_loop import simulate_compiled
from mbd.codegen.fmu import export_fmu
from mbd.guard import GuardCounts
from mbd.models import Component, flatten
from mbd.models.component import der
from mbd.models.connectors import RealInput, RealOutput
from mbd.models.errors import InitializationError
from mbd.models.tearing import tear
from mbd.simulation import ModelController, SimulationError, simulate
from mbd.system import InconsistentSystem, System

DOTTIE = 0.7390851332151607


class DottieRate(Component):
    """``der(s) = x`` with ``x = cos(x)``: s(t) = D t exactly (also for RK4)."""

    def build(self):
        s = self.variable("s", start=0.0, fixed=True)
        x = self.variable("x", start=0.0)
        self.y = RealOutput()
        self.equation(x == ca.cos(x))
        self.equation(der(s) == x)
        self.equation(self.y.s == s)


class Diode(Component):
    """A source ``vs`` driving a resistor and a Shockley diode in series."""

    def build(self):
        self.vs = RealInput("V")
        R = self.parameter("R", 1e3, "Ohm")
        Is = self.parameter("Is", 1e-12, "A")
        Vt = self.parameter("Vt", 0.025, "V")
        i = self.variable("i", "A")
        vd = self.variable("vd", "V", start=0.6)
        self.current = RealOutput("A")
        self.equation(i == Is * (ca.exp(vd / Vt) - 1))
        self.equation(self.vs.s == R * i + vd)
        self.equation(self.current.s == i)


def diode_current(vs: float, R=1e3, Is=1e-12, Vt=0.025) -> float:
    """``i = Vt/R W(Is R/Vt exp((vs + Is R)/Vt)) - Is`` (Banwell and Jayakumar 2000)."""
    return float(Vt / R * lambertw(Is * R / Vt * np.exp((vs + Is * R) / Vt)).real - Is)


class SampledRoot(Component):
    """A controller solving ``x = u cos(x)`` (Dottie at u = 1) and ``w**2 = u`` each sample;
    its state sums x + w.  For u < 0 the second has no real root."""

    def build(self):
        self.sample(0.01)
        self.u = RealInput()
        x = self.variable("x", start=0.0)
        w = self.variable("w", start=1.0)
        z = self.discrete_state("z")
        self.x_out = RealOutput()
        self.w_out = RealOutput()
        self.equation(x == self.u.s * ca.cos(x))
        self.equation(w**2 == self.u.s)
        self.equation(self.x_out.s == x)
        self.equation(self.w_out.s == w)
        self.update(z, z + x + w)


def test_dottie_number_in_mil():
    system = flatten(DottieRate())
    assert system.metadata.nonlinear_loops == (("x",),)
    res = simulate(system, 1.0, dt=0.01)
    assert res["y"][-1] == pytest.approx(DOTTIE, abs=1e-10)
    assert res["y"] == pytest.approx(DOTTIE * res.t, abs=1e-10)


@pytest.mark.parametrize("vs", [0.1, 0.7, 5.0, 10.0, -1.0])
def test_diode_current_equals_lambert_w(vs):
    system = flatten(Diode())
    (line,) = system.metadata.equations["algebraic loops"]
    assert "nonlinear in i, vd: torn at vd" in line  # the unknown with a start value
    got = float(system.continuous.g([], [vs], system.p0))
    assert got == pytest.approx(diode_current(vs), rel=1e-10, abs=1e-22)


def test_diode_conductance_is_the_implicit_functions_derivative():
    """d i / d vs through the unrolled iteration equals implicit differentiation of the
    circuit, 1 / (R + Vt / (i + Is)), which linearisation and FMU derivatives rely on."""
    system = flatten(Diode())
    u = ca.SX.sym("vs")
    di = ca.Function("di", [u], [ca.jacobian(system.continuous.g([], u, system.p0), u)])
    for vs in (0.7, 5.0):
        i = diode_current(vs)
        assert float(di(vs)) == pytest.approx(1 / (1e3 + 0.025 / (i + 1e-12)), rel=1e-9)


def test_compiled_engine_solves_the_loops():
    """The plant's generated C in the compiled MIL engine, against Dottie and Lambert W."""
    dottie = flatten(DottieRate())
    res = simulate_compiled(dottie, 1.0, dt=0.01)
    assert res["y"] == pytest.approx(DOTTIE * res.t, abs=1e-12)
    diode = flatten(Diode())
    res = simulate_compiled(diode, 1.0, dt=0.01, inputs={"vs": lambda t: 10 * t})
    ref = [diode_current(10 * t) for t in res.t]
    assert res["current"] == pytest.approx(ref, rel=1e-12, abs=1e-22)


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmus_solve_the_loops(fmi, tmp_path):
    """FMI 2 and 3 FMUs run by fmpy (Co-Simulation and Model Exchange)."""
    import fmpy

    path = str(export_fmu(flatten(DottieRate()), tmp_path / "dottie.fmu", fmi=fmi))
    for kind in ("CoSimulation", "ModelExchange"):
        out = fmpy.simulate_fmu(path, stop_time=1.0, output_interval=0.01, fmi_type=kind)
        assert out["y"][-1] == pytest.approx(DOTTIE, abs=1e-12)
    path = str(export_fmu(flatten(Diode()), tmp_path / "diode.fmu", fmi=fmi))
    for vs in (0.7, 5.0):
        out = fmpy.simulate_fmu(path, stop_time=0.1, output_interval=0.01, start_values={"vs": vs})
        assert out["current"] == pytest.approx(diode_current(vs), rel=1e-12)


def test_tearing_leaves_one_residual_for_a_chain():
    """A ring a -> b -> c -> a of equations linear in the next unknown: one tear suffices
    (Elmqvist and Otter 1994), and the other two follow explicitly in ring order."""
    a, b, c = (ca.SX.sym(n) for n in "abc")
    residuals = [b - ca.sin(a), c - b**3, a - ca.exp(-c)]
    torn = tear(residuals, [a, b, c], [0.0, 0.0, 0.0])
    assert torn.tearing == (0,)
    assert torn.causal == ((0, 1), (1, 2))
    assert torn.residuals == (2,)


def test_a_loop_without_solution_is_reported_by_name_in_mil():
    """``w**2 = 1 - t`` has a (double) root at t = 1 that Newton's method reaches only
    linearly, and none after: the run stops there, naming the loop."""

    class Root(Component):
        def build(self):
            self.u = RealInput()
            s = self.variable("s", fixed=True)
            w = self.variable("w", start=1.0)
            self.y = RealOutput()
            self.equation(w**2 == self.u.s)
            self.equation(der(s) == w)
            self.equation(self.y.s == s)

    system = flatten(Root())
    for method in ("rk4", "cvodes"):
        with pytest.raises(SimulationError, match=r"at t = 1 s; .*nonlinear .* in w \(torn at w\)"):
            simulate(system, 2.0, dt=0.01, inputs={"u": lambda t: 1 - t}, method=method)


@pytest.fixture(scope="module")
def sampled_root(tmp_path_factory):
    system = flatten(SampledRoot(), outputs=[])
    gen = generate(system, tmp_path_factory.mktemp("sampled_root"))
    return system, CompiledController(gen, build_shared(gen))


def test_generated_c_solves_the_loops_like_mil(sampled_root):
    system, compiled = sampled_root
    disc = system.discrete
    names = disc.output_names
    outputs = []
    for ctrl in (ModelController(disc), compiled):
        ctrl.reset(disc.x0, system.p0)
        for u in (1.0, 0.25, 3.0):
            y = dict(zip(names, ctrl.step(np.array([u]))[1]))
            outputs.append(y)
            w_ref = np.sqrt(u)
            assert y["w_out"] == pytest.approx(w_ref, rel=1e-12)
            # x = u cos x: the residual at the result is round-off, and at u = 1 it is Dottie
            assert y["x_out"] - u * np.cos(y["x_out"]) == pytest.approx(0.0, abs=1e-14)
        ctrl.reset(disc.x0, system.p0)
        y = dict(zip(names, ctrl.step(np.array([1.0]))[1]))
        assert y["x_out"] == pytest.approx(DOTTIE, abs=1e-12)
    mil, c = outputs[:3], outputs[3:]
    for a, b in zip(mil, c):  # the same iteration in both, to round-off
        assert a == pytest.approx(b, rel=1e-15, abs=1e-15)


def test_generated_c_counts_a_loop_without_solution(sampled_root):
    """u = -1: ``w**2 = -1`` has no root; the C step replaces that output by its safe
    value and holds the state, counted by the guard as in MIL (never NaN in z)."""
    system, compiled = sampled_root
    disc = system.discrete
    for ctrl in (ModelController(disc), compiled):
        ctrl.reset(disc.x0, system.p0)
        ctrl.step(np.array([1.0]))
        z1 = float(ctrl.z[0])
        assert z1 == pytest.approx(DOTTIE + 1.0, abs=1e-12)
        y = dict(zip(disc.output_names, ctrl.step(np.array([-1.0]))[1]))
        assert y["x_out"] == pytest.approx(-DOTTIE, abs=1e-12)  # x = -cos(x) has a root
        assert y["w_out"] == 0.0  # the safe value (none declared) instead of NaN
        assert float(ctrl.z[0]) == z1
        counts = ctrl.guard if isinstance(ctrl, CompiledController) else ctrl.guard.counts
        assert counts == GuardCounts(states_held=1, outputs_replaced=1)


def test_a_torn_loop_survives_the_ir_json_and_its_record_is_checked():
    system = flatten(Diode())
    again = System.from_json(system.to_json())
    assert again.hash == system.hash
    assert again.metadata.nonlinear_loops == (("vd", "i"),)
    for vs in (0.7, 5.0):
        assert float(again.continuous.g([], [vs], again.p0)) == float(
            system.continuous.g([], [vs], system.p0)
        )
    with pytest.raises(InconsistentSystem, match=r"metadata\[.nonlinear_loops.\] must be a list"):
        system.with_metadata(nonlinear_loops=[["vd", 1]])


def test_initial_equations_through_a_loop_without_solution_are_refused_by_name():
    class Start(Component):
        def build(self):
            c = self.parameter("c", -1.0)
            s = self.variable("s")
            w = self.variable("w", start=1.0)
            self.y = RealOutput()
            self.equation(w**2 == c)  # no real root for c < 0
            self.equation(der(s) == -s)
            self.equation(self.y.s == s + w)
            self.initial_equation(s == w)

    with pytest.raises(InitializationError, match=r"s = w \(initial equation\).* loops in w "):
        flatten(Start())


def test_a_chain_of_loops_grows_linearly_and_matches_brent():
    """Six scalar loops in a row, x_k - cos(x_k) = x_(k-1): each iteration takes the
    previous loop's result as one shared node, so the graph holds six iterations, not
    80**6; every root equals SciPy's Brent solution."""
    from scipy.optimize import brentq

    from mbd.models.structure import blt, maximum_matching, solve_blocks

    n = 6
    xs = [ca.SX.sym(f"x{k}") for k in range(n)]
    u = ca.SX.sym("u")
    res = [xs[k] - ca.cos(xs[k]) - (xs[k - 1] if k else u) for k in range(n)]
    incidence = [[k - 1, k] if k else [0] for k in range(n)]
    e2v, _ = maximum_matching(n, incidence)
    sol, torn = solve_blocks(res, xs, blt(incidence, e2v), e2v, guesses=[0.0] * n)
    chain = ca.Function("chain", [u], [ca.vertcat(*sol)])
    single = ca.Function("single", [u], [sol[0]])
    assert len(torn) == n
    assert chain.n_instructions() <= n * single.n_instructions() + 10 * n
    prev = 0.3
    for k, got in enumerate(np.array(chain(0.3)).ravel()):
        ref = brentq(lambda x, c=prev: x - np.cos(x) - c, -10.0, 10.0, xtol=1e-15)
        assert got == pytest.approx(ref, abs=1e-12), k
        prev = ref
