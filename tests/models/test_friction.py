"""Friction models: the Stribeck formula, Dahl pre-sliding hysteresis, LuGre stick-slip."""

import numpy as np
import pytest

from mbd.models import Component, RealInput, flatten
from mbd.models.library.friction import (
    CoulombFriction,
    DahlFriction,
    LuGreFriction,
    RotationalStribeckFriction,
    StribeckFriction,
    ViscousFriction,
    stribeck,
)
from mbd.models.library.rotational import Fixed as RotFixed
from mbd.models.library.rotational import Inertia
from mbd.models.library.translational import ConstantSpeed, Fixed, ForceSource, Mass, Spring
from mbd.simulation import simulate

POS = {"F_C": 1.0, "F_S": 1.8, "v_S": 0.05, "delta": 1.5, "F_v": 0.3}
NEG = {"F_C_neg": 0.7, "F_S_neg": 1.1, "v_S_neg": 0.02, "delta_neg": 2.0, "F_v_neg": 0.5}


def stribeck_curve(v, F_C, F_S, v_S, delta, F_v):
    """docs/THEORY.md §8.1: per sign of v, F = F_C + (F_S - F_C) exp(-|v/v_S|^delta) + F_v v."""
    return np.sign(v) * (F_C + (F_S - F_C) * np.exp(-(np.abs(v / v_S) ** delta))) + F_v * v


class Slider(Component):
    """A mass on the ground through one friction element: the force is a function of v."""

    def __init__(self, element, **kw):
        self.element = element
        super().__init__(**kw)

    def build(self):
        self.ground = Fixed()
        self.fric = self.element
        self.body = Mass()
        self.connect(self.ground.flange, self.fric.flange_a)
        self.connect(self.fric.flange_b, self.body.flange_a)


def force_curve(sys, v):
    p = sys.p0
    return np.array([float(sys.g(vk, [], p)[0]) for vk in v])


V = np.concatenate([-np.logspace(-3, 0.5, 40), np.logspace(-3, 0.5, 40)])


def test_stribeck_helper_is_the_published_curve():
    assert np.allclose(stribeck(V, **POS), stribeck_curve(V, **POS), rtol=1e-15, atol=0)


def test_stribeck_component_equals_the_formula_pointwise_with_direction_dependence():
    elem = StribeckFriction(symmetric=False, mode="exact", **POS, **NEG)
    sys = flatten(Slider(elem), outputs=["fric.f"])
    assert [s.name for s in sys.states] == ["body_v"]
    neg = {k[:-4]: v for k, v in NEG.items()}
    ref = np.where(V > 0, stribeck_curve(V, **POS), stribeck_curve(V, **neg))
    assert np.allclose(force_curve(sys, V), ref, rtol=1e-14, atol=1e-15)


def test_smooth_regularisation_converges_to_the_curve_away_from_rest():
    elem = RotationalStribeckFriction(**POS, v_reg=1e-4)
    sys = flatten(SliderRot(elem), outputs=["fric.f"])
    f = force_curve(sys, V)
    ref = stribeck_curve(V, **POS)
    far = np.abs(V) > 10 * 1e-4
    assert np.allclose(f[far], ref[far], rtol=1e-8)
    assert np.all(np.abs(f) <= np.abs(ref) + 1e-12)  # tanh only ever shrinks the static part
    assert float(sys.g(0.0, [], sys.p0)[0]) == 0.0


class SliderRot(Slider):
    def build(self):
        self.ground = RotFixed()
        self.fric = self.element
        self.body = Inertia()
        self.connect(self.ground.flange, self.fric.flange_a)
        self.connect(self.fric.flange_b, self.body.flange_a)


def test_coulomb_and_viscous():
    coul = flatten(Slider(CoulombFriction(F_C=2.5, mode="exact")), outputs=["fric.f"])
    assert np.array_equal(force_curve(coul, V), 2.5 * np.sign(V))
    visc = flatten(Slider(ViscousFriction(F_v=0.7)), outputs=["fric.f"])
    assert np.allclose(force_curve(visc, V), 0.7 * V, rtol=1e-15)


class Belt(Component):
    """Block on a belt moving at v_belt, tied to a wall by a spring (Olsson's benchmark)."""

    def __init__(self, element, **kw):
        self.element = element
        super().__init__(**kw)

    def build(self):
        self.wall = Fixed()
        self.spring = Spring(c=2.0)
        self.block = Mass(m=1.0)
        self.belt = ConstantSpeed(v_fixed=0.1)
        self.fric = self.element
        self.connect(self.wall.flange, self.spring.flange_a)
        self.connect(self.spring.flange_b, self.block.flange_a)
        self.connect(self.block.flange_b, self.fric.flange_b)
        self.connect(self.belt.flange, self.fric.flange_a)


def test_dahl_rise_on_a_moving_belt_is_the_analytic_exponential():
    F_C, sigma0, v = 1.0, 50.0, 0.1
    sys = flatten(
        Belt(DahlFriction(F_C=F_C, sigma0=sigma0), **{"block.m": 1e9}), outputs=["fric.f"]
    )  # a huge block: the belt slides under it at v
    res = simulate(sys, 1.0, dt=1e-2, method="cvodes", rtol=1e-12, atol=1e-14)
    # on a monotone branch dF/dx = sigma0 (1 - F/F_C): F = -F_C (1 - exp(-sigma0 v t / F_C))
    ref = -F_C * (1 - np.exp(-sigma0 * v * res.t / F_C))
    assert np.allclose(res["fric_f"], ref, atol=1e-7)


class DahlBench(Component):
    """A light mass on a Dahl contact, pushed by a sinusoidal force below F_C."""

    def build(self):
        self.F = RealInput("N")
        self.src = ForceSource()
        self.body = Mass(m=0.1)
        self.ground = Fixed()
        self.fric = DahlFriction(F_C=1.0, sigma0=1e3)
        self.connect(self.F, self.src.f)
        self.connect(self.src.flange, self.body.flange_a)
        self.connect(self.body.flange_b, self.fric.flange_b)
        self.connect(self.ground.flange, self.fric.flange_a)


def test_dahl_shows_pre_sliding_hysteresis():
    sys = flatten(DahlBench(), outputs=["body.s", "fric.f"])
    res = simulate(sys, 4 * np.pi, dt=4e-3, inputs={"F": lambda t: 0.6 * np.sin(t)}, method="rk4")
    cycle = res.t >= 2 * np.pi  # one period after the first
    s, f = res["body_s"][cycle], res["fric_f"][cycle]
    assert np.max(np.abs(f)) < 1.0  # never reaches F_C: pre-sliding only
    assert np.max(np.abs(s)) < 2e-3  # displacement of order F_C / sigma0
    loop = np.trapezoid(f, s)  # energy dissipated per cycle: a linear spring gives 0
    assert loop > 0.1 * np.ptp(f) * np.ptp(s)
    # the same displacement carries different forces on the way out and back
    up = np.gradient(s) > 0
    mid = np.abs(s - np.median(s)) < 0.05 * np.ptp(s)
    assert np.mean(f[mid & up]) - np.mean(f[mid & ~up]) > 0.1 * np.ptp(f)


def test_lugre_block_on_belt_sticks_and_slips():
    F_S = 1.5
    lugre = LuGreFriction(sigma0=1e5, sigma1=316.0, F_v=0.4, F_C=1.0, F_S=F_S, v_S=1e-3)
    sys = flatten(Belt(lugre), outputs=["block.v", "block.s"])
    dt = 5e-3
    res = simulate(sys, 12.0, dt=dt, method="cvodes", rtol=1e-8, atol=1e-10)
    v, s = res["block_v"], res["block_s"]
    stuck = np.abs(v - 0.1) < 1e-3  # carried along with the belt
    longest, run = 0, 0
    for st in stuck:
        run = run + 1 if st else 0
        longest = max(longest, run)
    assert longest * dt > 5.0  # a long stick phase ...
    assert v.min() < -0.1  # ... ended by a slip back against the belt
    assert np.count_nonzero(np.diff(stuck.astype(int)) == 1) >= 2  # and it repeats
    # break-away when the spring force reaches the static friction level F_S
    assert 2.0 * s.max() == pytest.approx(F_S, rel=0.02)


@pytest.mark.parametrize("v_belt", [0.004, 0.03, 0.2])
def test_stick_slip_mode_slides_on_the_stribeck_curve(v_belt):
    """Steady sliding of the bristle model gives exactly the static curve (both directions)."""
    elem = StribeckFriction(symmetric=False, mode="stick-slip", sigma0=1e4, sigma1=100.0,
                            **POS, **NEG)  # fmt: skip
    sys = flatten(Belt(elem, **{"block.m": 1e12, "belt.v_fixed": v_belt}), outputs=["fric.f"])
    res = simulate(sys, 0.5, dt=1e-2, method="cvodes", rtol=1e-10, atol=1e-12)
    neg = {k[:-4]: v for k, v in NEG.items()}
    # the block (flange_b) stands while the belt (flange_a) runs: v = -v_belt
    assert res["fric_f"][-1] == pytest.approx(stribeck_curve(-v_belt, **neg), rel=1e-8)


def test_stick_slip_mode_sticks_and_slips_on_a_belt():
    elem = StribeckFriction(mode="stick-slip", F_C=1.0, F_S=1.5, v_S=1e-3, delta=2.0, F_v=0.4)
    sys = flatten(Belt(elem), outputs=["block.v", "block.s"])
    res = simulate(sys, 8.0, dt=5e-3, method="cvodes", rtol=1e-8, atol=1e-10)
    assert np.mean(np.abs(res["block_v"] - 0.1) < 1e-3) > 0.5 and res["block_v"].min() < -0.1
