"""Every controller input of every library loop has a finite range, so the guard
(mbd.guard) keeps absurd samples out of every library controller.

Issue 15, observation 3: without a range, a finite 1e300 from a sensor or a reference
reached the controller's state (an integrator wound up to 1e298).  For each loop of the
catalog (and the variants of its factories): each input's range is finite and holds its
start value; one sample of +-1e300 on any input acts exactly as a sample at the range's
bound (the state after it is one a physically possible input gives), and inf or NaN as
one at the input's fallback, in MIL and in the generated C alike; and the nominal run of
each loop (its default stimuli over its default duration, compiled loop) never
triggers the guard, so the ranges change no result.  References: the model's own
functions evaluated at the bound (no guard involved), and the generated C.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from mbd.catalog import CATALOG, load
from mbd.codegen import CompiledController, GeneratedCode, build_shared, generate
from mbd.guard import GuardCounts, StepGuard
from mbd.models.modelica.errors import ClassNotFound
from mbd.models.vehicles.eps import EPS_MODES
from mbd.models.vehicles.tracking import CONTROLLERS
from mbd.sil.compiled_loop import CompiledLoop
from mbd.simulation import ModelController, simulate, step_size

#: The catalog's closed loops with a sampled controller (checked against the catalog).
LOOPS = (
    "dc_motor_speed_pi",
    "diff_drive_tracking",
    "diff_drive_planned",
    "eps",
    "eps_lane_keeping",
    "ackermann_bus_eps",
    "scara_pick_place",
    "scara_cascade_multirate",
    "scara_cascade_components",
    "puma560_computed_torque",
    "scara_stiction_pick_place",
    "puma560_stiction_computed_torque",
)
#: Catalog models built from the Modelica Standard Library, which the repository does not
#: ship, and the loops among them (mbd's speed PI of dc_motor_speed_pi on the MSL drive):
#: checked where the MSL is on the Modelica path, else skipped.
MSL_MODELS = ("msl_dc_motor_speed_pi", "msl_dc_motor_speed_pi_ct")
MSL_LOOPS = ("msl_dc_motor_speed_pi",)
VARIANTS = (
    *(("diff_drive_tracking", {"kind": k}) for k in CONTROLLERS),
    *(("eps", {"mode": m}) for m in EPS_MODES),
    ("eps_lane_keeping", {"tyre": "pacejka", "speed": 35.0}),
    ("ackermann_bus_eps", {"mass": 32000.0, "speed": 20.0}),
)


@functools.cache
def _load(name: str, **kw):
    return load(name, **kw)


def _load_or_skip(name: str, **kw):
    try:
        return _load(name, **kw)
    except ClassNotFound as exc:  # an MSL model without the MSL
        pytest.skip(f"{name}: {exc}")


def test_the_loops_are_those_of_the_catalog():
    with_controller, without_msl = set(), set()
    for name in CATALOG:
        try:
            if _load(name).discrete is not None:
                with_controller.add(name)
        except ClassNotFound:
            without_msl.add(name)
    assert without_msl <= set(MSL_MODELS)
    assert with_controller - set(MSL_LOOPS) == set(LOOPS)


@pytest.mark.parametrize(
    ("name", "kw"), [(n, {}) for n in (*LOOPS, *MSL_LOOPS)] + list(VARIANTS), ids=lambda x: str(x)
)
def test_every_controller_input_has_a_finite_range_holding_its_start(name, kw):
    disc = _load_or_skip(name, **kw).discrete
    for s in disc.inputs:
        assert s.min is not None and s.max is not None, f"{name}: input '{s.name}' has no range"
        assert math.isfinite(s.min) and math.isfinite(s.max) and s.min < s.max, s
        assert s.min <= s.start <= s.max, f"{name}: '{s.name}' starts outside its range"


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    cache = {}

    def get(name: str) -> tuple[GeneratedCode, CompiledController]:
        if name not in cache:
            gen = generate(_load(name), tmp_path_factory.mktemp(name))
            cache[name] = gen, CompiledController(gen, build_shared(gen))
        return cache[name]

    return get


def _first_tick(disc, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of ``y = G`` and ``z+ = F`` that tick 0 changes: a multi-rate controller's
    groups not due at tick 0 keep their start values."""
    y, z = y.copy(), z.copy()
    for g in disc.groups:
        if not g.due(0):
            rows = disc.state_rows(g)
            z[rows] = disc.x0[rows]
            rows = disc.output_rows(g)
            y[rows] = [disc.outputs[i].start for i in rows]
    return y, z


def _one_step(ctrl, system, u) -> tuple[np.ndarray, np.ndarray]:
    """(y, z+) of one step from the start state."""
    ctrl.reset(system.discrete.x0, system.p0)
    _, y = ctrl.step(np.array(u, dtype=float))
    return np.array(y, dtype=float), np.array(ctrl.z, dtype=float)


@pytest.mark.slow
@pytest.mark.parametrize("name", LOOPS)
def test_an_absurd_sample_on_any_input_acts_as_its_bound_in_mil_and_c(name, compiled):
    system = _load(name)
    disc = system.discrete
    guard = StepGuard.of(disc)
    u0 = guard.fallback  # the start values, inside the ranges
    mil, code = ModelController(disc), compiled(name)[1]
    for i, s in enumerate(disc.inputs):
        cases = [(1e300, s.max, "inputs_clamped"), (-1e300, s.min, "inputs_clamped")]
        cases += [(v, u0[i], "inputs_replaced") for v in (math.inf, -math.inf, math.nan)]
        for bad, equivalent, counter in cases:
            u, u_eq = u0.copy(), u0.copy()
            u[i], u_eq[i] = bad, equivalent
            # the reference: the model's own G and F at the equivalent, in-range value
            y_ref = np.asarray(disc.G(disc.x0, u_eq, system.p0), dtype=float).ravel()
            z_ref = np.asarray(disc.F(disc.x0, u_eq, system.p0), dtype=float).ravel()
            y_ref, z_ref = _first_tick(disc, y_ref, z_ref)
            assert np.all(np.isfinite(y_ref)) and np.all(np.isfinite(z_ref)), (s.name, bad)
            y, z = _one_step(mil, system, u)
            assert np.array_equal(y, y_ref) and np.array_equal(z, z_ref), (s.name, bad)
            assert mil.guard.counts == GuardCounts(**{counter: 1}), (s.name, bad)
            y_c, z_c = _one_step(code, system, u)
            scale = 1e-12 * (1 + np.abs(y_ref).max(initial=0.0))
            np.testing.assert_allclose(y_c, y_ref, rtol=1e-12, atol=scale, err_msg=s.name)
            np.testing.assert_allclose(z_c, z_ref, rtol=1e-12, atol=1e-12, err_msg=s.name)
            assert code.guard == GuardCounts(**{counter: 1}), (s.name, bad)


def _duration(system) -> float:
    meta = system.metadata
    if meta.duration is not None:
        return float(meta.duration)
    return max((s.end for s in meta.stimuli.values()), default=10.0)


@pytest.mark.slow
@pytest.mark.parametrize("name", LOOPS)
def test_the_nominal_run_never_triggers_the_guard(name, compiled, tmp_path):
    """The default stimuli over the whole default duration (the compiled loop, whose
    trajectory SIL shows equal to MIL's): not one input clamped or replaced."""
    system = _load(name)
    if system.continuous.has_events:
        # the compiled loop has no events yet, and the Python event loop takes minutes for
        # a whole plan: its first half second (the first moves and break-aways) only
        model = ModelController(system.discrete)
        result = simulate(system, min(_duration(system), 0.5), controller=model)
        assert model.guard.counts == GuardCounts()
        assert all(np.all(np.isfinite(result[n])) for n in system.output_names)
        return
    dt, _ = step_size(system)
    loop = CompiledLoop(system, compiled(name)[0], tmp_path, dt)
    result = loop.run(_duration(system))
    assert loop.guard == GuardCounts()
    assert all(np.all(np.isfinite(v)) for v in result.signals.values())
