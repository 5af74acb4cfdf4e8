"""Model Exchange under a tight tolerance agrees with Co-Simulation, for every library plant.

The Model Exchange side is the test-side importer of ``me_importer`` (DOP853, order 8, at
``rtol`` 3e-14 with event location on the indicators), because fmpy's CVode cannot get
there: on ``backlash_drive`` (an undamped contact ringing at about 1.1e3 rad/s, 311
contacts in 2 s) it is 7e-6 of range off the closed form at 1e-13 and stops on its step
limit at 1e-14.  The importer is first checked against references no one here wrote: the
closed-form impact times and flights of the bouncing ball and the stick and slip phases of
the mass on a belt (``tests/models/test_hybrid.py`` derives both), the closed-form run of
the backlash drive (below), and fmpy's CVode (SUNDIALS) on smooth plants.  Then every
catalog plant with a Model Exchange interface, FMI 2 and 3, runs 2 s in both interfaces;
every output agrees to 1e-6 of its range (the measure of ``test_events.py`` and
``test_arm_event_fmus.py``), with Co-Simulation at its tight setting: ``cs_tolerance``
1e-14 for the Dormand-Prince plants (those with events), ``rk4_step`` 1e-4 s for the RK4
ones.

Backlash drive, undriven (d = 0): the motor (inertia ``J_m``, gear ratio ``n``) seen at the
gear output is a body of inertia ``I1 = n^2 J_m`` and speed ``w_m / n``; with the load
``I2 = J_l`` it forms a two-body system whose centre-of-mass speed ``V`` stays constant and
whose relative angle ``r`` moves freely in the gap ``|r| < b/2`` and, in contact, as a
harmonic oscillator of the reduced inertia ``I1 I2 / (I1 + I2)`` on the stiffness ``c``:
``w = sqrt(c (1/I1 + 1/I2))``, each contact lasting half a period ``pi / w`` and
reversing the relative speed (the linear-spring model of the elastic impact, W. Goldsmith,
*Impact*, 1960, ch. 1 and 3).  From ``r = 0`` at relative speed ``v0`` the motion is
periodic: half the gap in ``b / (2 v0)``, contact, the whole gap back in ``b / v0``,
contact on the other side, and so on; the speeds are ``V +- r' I2 / (I1 + I2)`` and
``V -+ r' I1 / (I1 + I2)``.  Nothing in ``_backlash_closed_form`` integrates.
"""

from __future__ import annotations

import os

import fmpy
import numpy as np
import pytest
from hybrid_references import ball_impacts, stick_slip_phases
from me_importer import simulate_me

from mbd.catalog import CATALOG, load
from mbd.models.modelica import ClassNotFound

pytestmark = pytest.mark.slow  # 26 plants compiled twice (FMI 2 and 3): minutes

STOP, INTERVAL = 2.0, 1e-2
ME_RTOL = 3e-14  # just above scipy's floor for DOP853, 100 eps = 2.2e-14
#: the arm plants with Coulomb friction: Co-Simulation only by design (their stiction
#: variants, scara_stiction and puma560_stiction, are the Model Exchange arms)
CS_ONLY = {"scara", "puma560", "stanford", "puma560_computed_torque"}
PLANTS = [n for n in CATALOG if n not in CS_ONLY]
#: start values other than the inputs' (below): stiction arms with joints set sliding, so
#: they brake to a stick inside the run (the scenario of ``test_arm_event_fmus.py``)
START = {
    "scara_stiction": {"qd1": 0.5, "mode_q1": 1.0, "qd2": -0.5, "mode_q2": -1.0},
    "puma560_stiction": {"qd1": 0.5, "mode_q1": 1.0, "qd4": -0.5, "mode_q4": -1.0},
}


def _on_grid(result, grid):
    """The rows at the grid times (after an event that falls on one)."""
    t = result["time"]
    return result[[np.flatnonzero(np.abs(t - g) < 1e-12)[-1] for g in grid]]


def _relative_gap(a, b, names):
    """Largest ``max |a - b|`` over the outputs, each over the range ``max |a|``."""
    return max(np.max(np.abs(a[n] - b[n])) / max(np.max(np.abs(a[n])), 1e-12) for n in names)


def _load(name):
    """The catalog model ``name``; the MSL ones with the MSL of ``MBD_MSL_PATH`` (as
    .ci/run sets it) on the Modelica path."""
    msl = os.environ.get("MBD_MSL_PATH")
    try:
        with pytest.MonkeyPatch.context() as env:
            if msl:
                paths = [msl, *filter(None, [os.environ.get("MODELICAPATH")])]
                env.setenv("MODELICAPATH", os.pathsep.join(paths))
            return load(name)
    except ClassNotFound as exc:  # an MSL model without the MSL on the Modelica path
        if os.environ.get("MBD_REQUIRE_MSL") == "1":
            pytest.fail(f"MBD_REQUIRE_MSL=1 but {name}: {exc}")
        pytest.skip(f"{name}: {exc}")


def _plant_fmu(exported, name, fmi):
    sys_ = _load(name)
    assert sys_.continuous is not None, name
    kw = {"part": "plant"} if sys_.discrete is not None else {}
    return exported(name, lambda: sys_, fmi, **kw)


def _inputs(md):
    """A constant, non-trivial value for every input: mid-range (55 %) if bounded, else 0.1."""
    out = {}
    for v in md.modelVariables:
        if v.causality == "input":
            if v.min is not None and v.max is not None:
                out[v.name] = float(v.min) + 0.55 * (float(v.max) - float(v.min))
            else:
                out[v.name] = 0.1
    return out


@pytest.mark.parametrize("fmi", [2, 3])
def test_importer_finds_the_bouncing_ball_impacts_and_flights_of_the_closed_form(exported, fmi):
    g, h0, e = 9.81, 1.0, 0.8
    times, speeds, _ = ball_impacts(h0, e, g, 11)
    path = exported("bouncing_ball", lambda: load("bouncing_ball"), fmi)
    stop = np.floor((times[9] + times[10]) / 2 / INTERVAL) * INTERVAL
    run = simulate_me(path, fmi, stop, INTERVAL, ["h", "v", "impacts"], rtol=1e-13)
    assert len(run.events) == 10
    np.testing.assert_allclose(run.events, times[:10], rtol=1e-12, atol=0)
    # the flights between the impacts on the grid: h0 - g t^2 / 2, then e v_k after impact k
    t = run.time
    k = np.searchsorted(times, t, side="right")  # impacts before t
    since = np.where(k == 0, t, t - times[np.maximum(k - 1, 0)])
    v_up = np.where(k == 0, 0.0, e * speeds[np.maximum(k - 1, 0)])
    h = np.where(k == 0, h0, 0.0) + v_up * since - g * since**2 / 2
    np.testing.assert_allclose(run["h"], h, rtol=0, atol=1e-11 * h0)
    np.testing.assert_allclose(run["v"], v_up - g * since, rtol=0, atol=1e-11 * g)
    assert list(run["impacts"][np.searchsorted(t, times[:10], side="right")]) == list(range(1, 11))


@pytest.mark.parametrize("fmi", [2, 3])
def test_importer_finds_the_stick_and_slip_phases_of_the_closed_form(exported, fmi):
    model = load("stick_slip")
    vals = {p.name: p.value for p in model.parameters}
    m, k, f_s, f_c, v_b = (vals[n] for n in ("m", "k", "F_s", "F_c", "v_belt"))
    stop = 5.0
    phases = stick_slip_phases(m, k, f_s, f_c, v_b, 0.0, 0.0, -1, stop)
    ends = [p[1] for p in phases if p[1] < stop]
    path = exported("stick_slip", lambda: load("stick_slip"), fmi)
    run = simulate_me(path, fmi, stop, INTERVAL, ["friction_mode", "v"], rtol=1e-13)
    np.testing.assert_allclose(run.events, ends, rtol=1e-11, atol=0)
    for t0, t1, mode, _, _ in phases:  # stuck: the mass moves with the belt
        inside = (run.time > t0) & (run.time < min(t1, stop))
        assert np.all(run["friction_mode"][inside] == mode)
        if mode == 0:
            assert np.max(np.abs(run["v"][inside] - v_b)) <= 1e-12 * v_b


def _backlash_closed_form(t, J_m, n, b, c, J_l, w0):
    """Outputs of the undriven backlash drive at the times ``t`` (see the module docstring)."""
    i1, i2 = n * n * J_m, J_l
    w = np.sqrt(c * (1 / i1 + 1 / i2))
    v0 = w0 / n
    speed_cm = i1 * v0 / (i1 + i2)
    contact, flight = np.pi / w, b / v0
    s = np.mod(t - b / (2 * v0), 2 * (contact + flight))
    ends = np.cumsum([contact, flight, contact])
    first = t < b / (2 * v0)
    side = np.where(s < ends[1], 1.0, -1.0)  # the contact last touched: +b/2 or -b/2
    in_contact = (s < ends[0]) | ((s >= ends[1]) & (s < ends[2]))
    since = np.where(s < ends[1], s, s - ends[1])  # time since that contact began
    r = np.where(
        in_contact,
        side * (b / 2 + v0 / w * np.sin(w * since)),
        side * (b / 2 - v0 * (since - contact)),
    )
    r_dot = np.where(in_contact, side * v0 * np.cos(w * since), -side * v0)
    r, r_dot = np.where(first, v0 * t, r), np.where(first, v0, r_dot)
    phi = -r  # the model's phi_rel is the load's angle minus the gear output's
    tau = np.where(phi > b / 2, c * (phi - b / 2), np.where(phi < -b / 2, c * (phi + b / 2), 0.0))
    return {
        "w_motor": n * (speed_cm + r_dot * i2 / (i1 + i2)),
        "w_load": speed_cm - r_dot * i1 / (i1 + i2),
        "backlash_phi_rel": phi,
        "backlash_tau": tau,
    }


@pytest.mark.parametrize("fmi", [2, 3])
def test_backlash_drive_in_both_interfaces_equals_its_closed_form(exported, fmi):
    """311 contacts in 2 s: the importer to 1e-8 of each output's range (measured 2e-10),
    Co-Simulation at ``cs_tolerance`` 1e-14 to 1e-7 (measured 5e-9; 6e-7 at 1e-12)."""
    model = load("backlash_drive")
    vals = {p.name: p.value for p in model.parameters}
    path = exported("backlash_drive", lambda: model, fmi)
    outputs = ["w_motor", "w_load", "backlash_phi_rel", "backlash_tau"]
    me = simulate_me(path, fmi, STOP, INTERVAL, outputs, rtol=ME_RTOL)
    assert len(me.events) == 311
    md = fmpy.read_model_description(str(path))
    w0 = next(float(v.start) for v in md.modelVariables if v.name == "motor_w")
    assert vals["backlash_d"] == 0.0 and w0 > 0
    names = ("motor_J", "gear_ratio", "backlash_b", "backlash_c", "load_J")
    exact = _backlash_closed_form(me.time, *(vals[n] for n in names), w0)
    assert _relative_gap(exact, me, outputs) <= 1e-8
    cs = fmpy.simulate_fmu(
        str(path),
        fmi_type="CoSimulation",
        stop_time=STOP,
        output_interval=INTERVAL,
        start_values={"cs_tolerance": 1e-14},
        output=outputs,
    )
    assert _relative_gap(exact, _on_grid(cs, me.time), outputs) <= 1e-7


@pytest.mark.parametrize("name", ["dc_motor", "eps", "scara_pick_place"])
def test_importer_agrees_with_cvode_on_smooth_plants(exported, name):
    """fmpy's CVode at 1e-12 is the reference; it converges to the importer as its
    tolerance shrinks (eps: 1e-6 of range at CVode 1e-10, 3e-8 at 1e-12)."""
    path = _plant_fmu(exported, name, 2)
    md = fmpy.read_model_description(str(path))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    start = _inputs(md)
    me = simulate_me(path, 2, STOP, INTERVAL, outputs, start_values=start, rtol=1e-13)
    cvode = fmpy.simulate_fmu(
        str(path),
        fmi_type="ModelExchange",
        stop_time=STOP,
        output_interval=INTERVAL,
        relative_tolerance=1e-12,
        start_values=start,
        output=outputs,
    )
    assert _relative_gap(me, _on_grid(cvode, me.time), outputs) <= 1e-7


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", PLANTS)
def test_every_library_plant_model_exchange_agrees_with_co_simulation(exported, name, fmi):
    path = _plant_fmu(exported, name, fmi)
    md = fmpy.read_model_description(str(path))
    assert md.modelExchange is not None and md.coSimulation is not None, name
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    start = {**_inputs(md), **START.get(name, {})}
    names = {v.name for v in md.modelVariables}
    tight = {"cs_tolerance": 1e-14} if "cs_tolerance" in names else {"rk4_step": 1e-4}
    me = simulate_me(path, fmi, STOP, INTERVAL, outputs, start_values=start, rtol=ME_RTOL)
    cs = fmpy.simulate_fmu(
        str(path),
        fmi_type="CoSimulation",
        stop_time=STOP,
        output_interval=INTERVAL,
        start_values={**start, **tight},
        output=outputs,
    )
    gaps = {n: _relative_gap(me, _on_grid(cs, me.time), [n]) for n in outputs}
    assert max(gaps.values()) <= 1e-6, gaps
    if name in START or name == "backlash_drive":  # the runs did go through their events
        assert len(me.events) >= 2, me.events
