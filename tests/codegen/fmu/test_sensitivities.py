"""Directional and adjoint derivatives of plant FMUs against finite differences."""

from __future__ import annotations

import ctypes
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmu_helpers import oscillator, pi_controller

from mbd.catalog import CATALOG, load


def _finite_differences(sys_, x, u, p):
    """d[xdot; y]/d[x; u] by central differences of the CasADi functions."""
    z = np.concatenate([x, u])
    nx = x.size

    def ev(zz):
        xx, uu = zz[:nx], zz[nx:]
        return np.concatenate(
            [np.asarray(sys_.f(xx, uu, p)).ravel(), np.asarray(sys_.g(xx, uu, p)).ravel()]
        )

    cols = []
    for j in range(z.size):
        h = 1e-6 * max(1.0, abs(z[j]))
        dz = np.zeros_like(z)
        dz[j] = h
        cols.append((ev(z + dz) - ev(z - dz)) / (2 * h))
    return np.array(cols).T


def _jacobians(o, sys_, fmi):
    cont = sys_.continuous
    unknowns = [o.vr[f"der({s.name})"] for s in cont.states] + [o.vr[s.name] for s in cont.outputs]
    knowns = [o.vr[s.name] for s in cont.states] + [o.vr[s.name] for s in cont.inputs]
    eye = np.eye(len(knowns))
    forward = np.array(
        [o.fmu.getDirectionalDerivative(unknowns, knowns, list(eye[j])) for j in range(len(knowns))]
    ).T
    adjoint = None
    if fmi == 3:
        rows = np.eye(len(unknowns))
        adjoint = np.array(
            [
                o.fmu.getAdjointDerivative(unknowns, knowns, list(rows[i]), len(knowns))
                for i in range(len(unknowns))
            ]
        )
    return forward, adjoint


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", ["oscillator", "dc_motor"])
def test_directional_and_adjoint_derivatives_match_finite_differences(exported, opener, fmi, name):
    if name != "oscillator" and name not in CATALOG:
        pytest.skip(f"library model '{name}' has not landed in the catalog")
    factory = oscillator if name == "oscillator" else (lambda: load(name))
    sys_ = factory()
    o = opener(exported(name, factory, fmi), fmi, "ME")
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, len(sys_.states))
    u = rng.uniform(-1, 1, len(sys_.inputs))
    o.initialize(**{s.name: v for s, v in zip(sys_.inputs, u)})
    o.fmu.enterContinuousTimeMode()
    o.fmu.setContinuousStates((ctypes.c_double * len(x))(*x), len(x))
    forward, adjoint = _jacobians(o, sys_, fmi)
    reference = _finite_differences(sys_, x, u, sys_.p0)
    np.testing.assert_allclose(
        forward, reference, rtol=1e-6, atol=1e-7 * max(1.0, np.max(np.abs(reference)))
    )
    if adjoint is not None:
        np.testing.assert_allclose(adjoint, forward, rtol=1e-14, atol=1e-14)


def _parameters(o, sys_):
    """The model's parameters the FMU declares (a folded one is none; the CS sub-step and
    tolerance are the runtime's, not the equations')."""
    names = set(sys_.parameter_names)
    return [v.name for v in o.md.modelVariables if v.causality == "parameter" and v.name in names]


def _unknown_names(sys_):
    cont = sys_.continuous
    return [f"der({s.name})" for s in cont.states] + list(
        dict.fromkeys(s.name for s in cont.outputs)
    )


@pytest.mark.parametrize("name", ["oscillator", "dc_motor", "stick_slip"])
def test_fmi3_derivatives_with_respect_to_parameters_match_the_fmus_own_differences(
    exported, opener, name
):
    """FMI 3 counts parameters as knowns: d[xdot; y]/dp from fmi3GetDirectionalDerivative
    and fmi3GetAdjointDerivative (called through fmpy) against central differences of the
    FMU's own state derivatives and outputs, re-initialized with p +- h."""
    factory = oscillator if name == "oscillator" else (lambda: load(name))
    sys_ = factory()
    o = opener(exported(name, factory, 3), 3, "ME")
    params = _parameters(o, sys_)
    assert params, "the FMU declares no parameters to differentiate by"
    start = {v.name: float(v.start) for v in o.md.modelVariables if v.name in params}
    rng = np.random.default_rng(5)
    point = {s.name: rng.uniform(-1, 1) for s in (*sys_.states, *sys_.inputs)}
    unknowns = _unknown_names(sys_)

    def evaluate(**changed):
        o.fmu.reset()
        o.start(**point, **{**start, **changed})
        return np.array(o.get(*unknowns))

    o.instantiate()
    reference = []
    for p in params:
        h = 1e-6 * (abs(start[p]) or 1.0)  # relative: an inductance is 1e-4 H
        reference.append((evaluate(**{p: start[p] + h}) - evaluate(**{p: start[p] - h})) / (2 * h))
    reference = np.array(reference).T
    evaluate()
    vu, vk = [o.vr[n] for n in unknowns], [o.vr[p] for p in params]
    eye = np.eye(len(vk))
    forward = np.array(
        [o.fmu.getDirectionalDerivative(vu, vk, list(eye[j])) for j in range(len(vk))]
    ).T
    rows = np.eye(len(vu))
    adjoint = np.array(
        [o.fmu.getAdjointDerivative(vu, vk, list(rows[i]), len(vk)) for i in range(len(vu))]
    )
    assert np.any(reference != 0.0), "no unknown depends on a parameter: nothing is checked"
    np.testing.assert_allclose(
        forward, reference, rtol=1e-6, atol=1e-7 * max(1.0, np.max(np.abs(reference)))
    )
    np.testing.assert_allclose(adjoint, forward, rtol=1e-14, atol=1e-14)


def test_fmi2_takes_a_parameter_as_known_in_initialization_mode_only(exported, opener):
    """FMI 2's initial unknowns depend on parameters; outside Initialization Mode its
    knowns are the states and inputs."""
    o = opener(exported("oscillator", oscillator, 2), 2, "CS")
    o.instantiate()
    o.fmu.setupExperiment(startTime=0.0)
    o.fmu.enterInitializationMode()
    pos, vel = 1.0, 0.0  # the start values
    (d_energy,) = o.fmu.getDirectionalDerivative([o.vr["energy"]], [o.vr["k"]], [1.0])
    assert d_energy == pytest.approx(0.5 * pos**2 + 0.0 * vel, rel=1e-15)
    o.fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        o.fmu.getDirectionalDerivative([o.vr["energy"]], [o.vr["k"]], [1.0])
    assert any(
        "'k'" in m and "cannot be a known" in m and "Initialization Mode" in m for m in o.messages
    )


def test_controllers_provide_no_directional_derivatives(exported, opener):
    path = exported("pi", pi_controller, 3)
    with zipfile.ZipFile(path) as zf:
        xml = zf.read("modelDescription.xml").decode()
    assert 'providesDirectionalDerivatives="false"' in xml
    with zipfile.ZipFile(exported("oscillator", oscillator, 3)) as zf:
        assert 'providesAdjointDerivatives="true"' in zf.read("modelDescription.xml").decode()
    o = opener(path, 3, "CS")
    o.initialize()
    with pytest.raises(FMICallException):
        o.fmu.getDirectionalDerivative([o.vr["cmd"]], [o.vr["ref"]], [1.0])
    assert any("providesDirectionalDerivatives" in m for m in o.messages)
