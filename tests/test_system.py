"""The System IR: JSON round trip, content hash, linearisation and consistency checks."""

import json
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from mbd.catalog import load
from mbd.models import Component, RealInput, RealOutput, flatten
from mbd.models.library.blocks import DiscretePID, FirstOrder
from mbd.simulation import simulate
from mbd.system import Continuous, Discrete, InconsistentSystem, Parameter, Signal, System


class SampledLoop(Component):
    def build(self):
        self.r = RealInput()
        self.y = RealOutput()
        self.pid = DiscretePID(0.01, k=2.0, Ti=0.3, u_min=-2.0, u_max=2.0)
        self.plant = FirstOrder(k=1.2, T=0.2)
        self.connect(self.r, self.pid.r)
        self.connect(self.plant.y, self.pid.y_m)
        self.connect(self.pid.u, self.plant.u)
        self.connect(self.plant.y, self.y)


@pytest.fixture(scope="module")
def systems():
    return [load("dc_motor"), flatten(SampledLoop(), "sampled_loop")]


def evaluate(model, rng):
    out = []
    p = model.p0 * (1 + 0.1 * rng.random(len(model.parameters)))
    for part, names in ((model.continuous, ("f", "g")), (model.discrete, ("F", "G"))):
        if part is None:
            continue
        for _ in range(5):
            x = rng.normal(size=len(part.states))
            u = rng.normal(size=len(part.inputs))
            out += [np.array(getattr(part, n)(x, u, p)).ravel() for n in names]
    return out


def test_json_round_trip_evaluates_identically(systems):
    for model in systems:
        text = model.to_json()
        back = System.from_json(text)
        assert back.to_json() == text and back.hash == model.hash
        assert back.metadata == json.loads(text)["metadata"]
        a = evaluate(model, np.random.default_rng(7))
        b = evaluate(back, np.random.default_rng(7))
        assert all(np.array_equal(x, y) for x, y in zip(a, b))
        ra = simulate(model, 0.2, dt=1e-3)
        rb = simulate(back, 0.2, dt=1e-3)
        assert all(np.array_equal(ra[k], rb[k]) for k in ra.signals)


def test_hash_is_stable_across_processes_and_follows_parameters():
    code = "from mbd.catalog import load; print(load('dc_motor').hash)"
    runs = [
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        for _ in range(2)
    ]
    h1, h2 = (r.stdout.strip() for r in runs)
    assert h1 == h2 == load("dc_motor").hash and len(h1) == 64
    base = load("dc_motor")
    assert base.with_parameters(motor_R=1.1).hash != h1
    assert load("dc_motor", **{"motor.R": 1.1}).hash != h1
    assert base.with_parameters(motor_R=base.parameter("motor_R").value).hash == h1


def test_linearize_matches_finite_differences():
    model = load("dc_motor", **{"friction.F_C": 0.0, "friction.F_S": 0.0})
    x0 = np.array([0.5, 0.1, 3.0])
    lin = model.linearize(x0, [6.0])
    f = lambda x: np.array(model.f(x, [6.0], model.p0)).ravel()  # noqa: E731
    h = 1e-6
    A = np.column_stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(3)])
    assert np.allclose(lin.A, A, rtol=1e-6, atol=1e-6)
    assert lin.input_labels == ["u"] and lin.output_labels == ["phi", "w", "i"]


def test_inconsistent_systems_are_refused():
    x, u, k = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("k")
    part = Continuous.from_sx(states=["x"], inputs=["u"], outputs=["y"], x=x, u=u, p=k,
                              xdot=-k * x + u, y=x)  # fmt: skip
    with pytest.raises(InconsistentSystem, match="expected"):
        System("lag", parameters=[], continuous=part)
    with pytest.raises(InconsistentSystem, match="C identifier"):
        System("a-b", parameters=[Parameter("k", 1.0)], continuous=part)
    with pytest.raises(InconsistentSystem, match="no parameter 'q'"):
        System("lag", parameters=[Parameter("k", 1.0)], continuous=part).parameter("q")
    with pytest.raises(InconsistentSystem, match="inverted"):
        Parameter("k", 1.0, min=2.0, max=1.0)
    z = ca.SX.sym("z")
    disc = Discrete.from_sx(Ts=0.1, states=[Signal("z")], inputs=["y"], outputs=["y"],
                            z=z, u=ca.SX.sym("w"), p=k, z_next=z, y=z)  # fmt: skip
    with pytest.raises(InconsistentSystem, match="produced twice"):
        System("both", parameters=[Parameter("k", 1.0)], continuous=part, discrete=disc)
    d = load("dc_motor").to_dict()
    d["ir_version"] = 99
    with pytest.raises(InconsistentSystem, match="version"):
        System.from_dict(d)


def test_linear_matrices_of_an_input_free_system_and_the_clear_linearize_error():
    import casadi as ca

    from mbd.system import Continuous, InconsistentSystem, Parameter, System

    x, k = ca.SX.sym("x", 2), ca.SX.sym("k")
    free = Continuous.from_sx(
        states=["p", "v"],
        inputs=[],
        outputs=["p_out"],
        x=x,
        u=[],
        p=k,
        xdot=ca.vertcat(x[1], -k * x[0]),
        y=x[0],
    )
    osc = System("osc", parameters=[Parameter("k", 4.0)], continuous=free)
    A, B, C, D = osc.linear_matrices(params={"k": 9.0})
    assert A.tolist() == [[0.0, 1.0], [-9.0, 0.0]] and B.shape == (2, 0)
    assert C.tolist() == [[1.0, 0.0]] and D.shape == (1, 0)
    with pytest.raises(InconsistentSystem, match="no inputs.*linear_matrices"):
        osc.linearize()


def test_with_tunable_declares_parameters_by_name_or_pattern():
    model = load("dc_motor")
    names = model.parameter_names
    changed = model.with_tunable(constant=["*"]).with_tunable(tunable=[names[0]])
    assert [p.tunable for p in changed.parameters] == [True] + [False] * (len(names) - 1)
    assert changed.hash != model.hash
    np.testing.assert_array_equal(changed.p0, model.p0)
    with pytest.raises(InconsistentSystem, match="no parameter matches 'nothing_\\*'"):
        model.with_tunable(["nothing_*"])
    with pytest.raises(InconsistentSystem, match=f"'{names[0]}' is asked to be both"):
        model.with_tunable([names[0]], ["*"])
