"""FMI 3 ModelStructure dependencies list the tunable parameters and discrete states.

FMI 3.0 (section 2.4.8) counts tunable parameters and discrete states among the knowns an
``<Output>``, ``<ContinuousStateDerivative>`` or ``<EventIndicator>`` depends on; FMI 2
counts inputs and continuous states only.  The reference here is numeric, not the CasADi
sparsity the export uses: each unknown is evaluated by the model's own functions at
random points in every mode, a continuous known perturbed by central differences and a
mode set to each of its values, and whatever changes the unknown is a dependency.  The
dependencies fmpy reads from the modelDescription.xml must equal that set.
"""

from __future__ import annotations

import itertools

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu
from fmu_helpers import pi_controller

from mbd.catalog import load
from mbd.codegen.fmu import variable_table
from mbd.codegen.fmu.model_description import model_description

pytestmark = pytest.mark.slow  # the FMUs are compiled (seconds)

#: The values each mode of the hybrid plants takes (friction: backward, stuck, forward).
MODE_VALUES = {"friction_mode": (-1.0, 0.0, 1.0), "impacts": (0.0, 3.0)}


def _numeric_dependencies(fn, sizes, discrete, seed):
    """Per output row of ``fn(*args)``: the (argument, index) pairs it reacts to.

    ``sizes`` are the argument lengths; ``discrete`` maps (argument, index) to the values
    a mode takes (set to each, not perturbed).
    """
    rng = np.random.default_rng(seed)
    rows = [set() for _ in range(fn.size1_out(0))]

    def ev(args):
        return np.asarray(fn(*args), dtype=float).ravel()

    for _ in range(4):
        base = [rng.uniform(0.5, 1.5, n) for n in sizes]
        for combo in itertools.product(*discrete.values()):
            for (a, i), value in zip(discrete, combo):
                base[a][i] = value
            y0 = ev(base)
            for a, n in enumerate(sizes):
                for i in range(n):
                    if (a, i) in discrete:
                        changed = np.zeros_like(y0, dtype=bool)
                        for value in discrete[(a, i)]:
                            other = [b.copy() for b in base]
                            other[a][i] = value
                            changed |= ev(other) != y0
                    else:
                        up, down = [b.copy() for b in base], [b.copy() for b in base]
                        up[a][i] += 1e-6
                        down[a][i] -= 1e-6
                        changed = np.abs((ev(up) - ev(down)) / 2e-6) > 1e-9
                    for r in np.flatnonzero(changed):
                        rows[r].add((a, i))
    return rows


def _declared(path):
    md = fmpy.read_model_description(str(path))
    out = {}
    for u in (*md.outputs, *md.derivatives, *md.eventIndicators):
        out[u.variable.valueReference] = {d.valueReference for d in u.dependencies or []}
    return out, md


class _AtTime:
    """``zc(x, u, p, m)`` at a fixed time: the argument layout of ``f`` and ``g``."""

    def __init__(self, fn, t: float):
        self.fn, self.t = fn, t

    def size1_out(self, k):
        return self.fn.size1_out(k)

    def __call__(self, x, u, p, m):
        return self.fn(x, u, p, m, self.t)


@pytest.mark.parametrize(
    "name,listed",
    [("stick_slip", {"parameter", "mode"}), ("bouncing_ball", set())],  # the ball's g is fixed
)
def test_hybrid_plant_dependencies_list_tunable_parameters_and_modes(name, listed, exported):
    """Outputs, state derivatives and event indicators: their FMI 3 dependencies are the
    states, inputs, tunable parameters and modes that change them, no more and no less
    (a fixed parameter is no known)."""
    system = load(name)
    path = exported(name, lambda: load(name), 3)
    assert validate_fmu(str(path)) == []
    declared, _ = _declared(path)
    table = variable_table(system, "plant")
    cont, ev = system.continuous, system.continuous.events
    lay = table.layout
    tunable = {j for j, p in enumerate(system.parameters) if p.tunable}
    discrete = {(3, k): MODE_VALUES[m] for k, m in enumerate(ev.mode_names)}
    sizes = [len(cont.states), len(cont.inputs), len(system.parameters), len(ev.modes)]
    first_vr = {0: lay["x"], 1: lay["u"], 2: lay["p"], 3: lay["m"]}
    kinds = set()
    for fn, first in ((cont.f, lay["dx"]), (cont.g, lay["y"]), (_AtTime(ev.zc, 0.3), lay["zi"])):
        for r, deps in enumerate(_numeric_dependencies(fn, sizes, discrete, seed=first)):
            if first + r not in declared:
                continue  # an output that is a state is declared as the state itself
            want = {first_vr[a] + i for a, i in deps if a != 2 or i in tunable}
            assert declared[first + r] == want, table.variables[first + r].name
            kinds |= {a for a, i in deps if a == 3 or (a == 2 and i in tunable)}
    assert kinds == {{"parameter": 2, "mode": 3}[k] for k in listed}


def test_fmi2_dependencies_stay_inputs_and_states(exported):
    path = exported("stick_slip", lambda: load("stick_slip"), 2)
    md = fmpy.read_model_description(str(path))
    for u in (*md.outputs, *md.derivatives):
        for d in u.dependencies or []:
            assert d.causality == "input" or d.variability == "continuous", (
                u.variable.name,
                d.name,
            )


def test_controller_outputs_depend_on_its_discrete_states_in_fmi3_only():
    """A PI controller's command depends on its integral (a discrete state) and its
    tunable gains: listed in FMI 3, not in FMI 2 (whose knowns are inputs and states)."""
    table = variable_table(pi_controller())
    by_name = {v.name: v.value_reference for v in table.declared}
    cmd = next(u for u in table.outputs if u.value_reference == by_name["cmd"])
    inputs = {by_name["ref"], by_name["meas"]}
    assert set(cmd.dependencies_for(2)) == inputs
    assert set(cmd.dependencies_for(3)) == inputs | {by_name[n] for n in ("integral", "kp", "ki")}
    xml = model_description(table, 3)
    deps = sorted(inputs | {by_name[n] for n in ("integral", "kp", "ki")})
    assert (
        f'<Output valueReference="{by_name["cmd"]}" dependencies="{" ".join(map(str, deps))}"'
        in xml
    )
