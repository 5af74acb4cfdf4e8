"""The FMI call-sequence fuzzer: random legal and illegal call orders and values.

Hypothesis draws sequences of FMI calls (a legal start, or none, then any call of the
FMI version in any order, including the other interface type's, with values among NaN,
infinities, 1e300, 1e16, denormals and ordinary numbers, value references that do not
exist, FMU states that were freed or forged, calls after FreeInstance) and runs each in
a worker process (:mod:`fmi_calls`) on the plant, the controller and the closed loop, FMI
2 and 3, Model Exchange and Co-Simulation.  Every call is checked against the standard
(:mod:`fmi_states`):

- the worker neither crashes nor hangs, and every status is OK, Discard or Error;
- a call the standard's state table does not allow returns Error, with a message;
- every Discard or Error of a live instance comes with a logged message, and after
  FreeInstance every call returns Error (and nothing is logged: no logger is left);
- setting a variable returns OK exactly when the state allows its kind and the value is
  finite (the causality/variability rules of the tables);
- no call returns OK with a non-finite output, and no non-finite argument is accepted.

``MBD_FUZZ_EXAMPLES`` scales the number of examples (default 100 per target, derandomized,
so that CI sees the same sequences every run).
"""

from __future__ import annotations

import math
import os
import re

import pytest
from fmi_calls import CALLS, Crash, function_name
from fmi_states import UNSUPPORTED, Oracle, settable_kinds, variable_kind
from fmu_helpers import oscillator, pi_controller, servo_loop
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mbd.catalog import load

pytestmark = pytest.mark.hostile

OK, DISCARD, FAIL = 0, 2, 3
EXAMPLES = int(os.environ.get("MBD_FUZZ_EXAMPLES", "100"))

TARGETS = {
    ("oscillator", 2, "ME"),
    ("oscillator", 2, "CS"),
    ("oscillator", 3, "ME"),
    ("oscillator", 3, "CS"),
    ("pi", 2, "CS"),
    ("pi", 3, "CS"),
    ("servo_loop", 2, "CS"),
    ("servo_loop", 3, "CS"),
    ("stick_slip", 2, "ME"),
    ("stick_slip", 3, "CS"),
}
PARTS = {
    "oscillator": (oscillator, {}),
    "pi": (pi_controller, {}),
    "servo_loop": (servo_loop, {"part": "loop"}),
    "stick_slip": (lambda: load("stick_slip"), {}),  # event indicators, Dormand-Prince CS
}

HOSTILE = [
    math.nan,
    math.inf,
    -math.inf,
    1e300,
    -1e300,
    1e16,
    5e-324,
    0.0,
    -0.0,
    -1.0,
]
ORDINARY = [1.0, 0.5, -2.0, 0.01, 3.0]
values = st.one_of(
    st.sampled_from(ORDINARY),
    st.sampled_from(HOSTILE),
    st.floats(allow_nan=True, allow_infinity=True),
)
# communication steps: mostly whole sample periods, some far beyond the step budget
steps = st.one_of(
    st.sampled_from([0.01, 0.02, 0.01, 0.03]),
    st.sampled_from([0.005, 1e7, 1e16, 0.0, -0.01, math.nan, math.inf, 1e-300, 0.015]),
)
times = st.one_of(st.just("now"), st.sampled_from([0.0, 0.5, math.nan, -1.0, 1e300]))
slots = st.integers(0, 2)


def _calls(fmi: int, vrs: list[int]):
    """A strategy for one call of FMI version ``fmi`` (any interface type)."""
    vr = st.one_of(st.sampled_from(vrs), st.sampled_from([9999, 2**32 - 1]))
    vr_list = st.lists(vr, min_size=0, max_size=3)
    args = {
        "setup": st.tuples(values, st.one_of(st.none(), values)),
        "enterInit": st.tuples(values, st.one_of(st.none(), values)),
        "debug": st.tuples(st.sampled_from([[], ["logStatusError"], ["nonsense"]])),
        "get": st.tuples(vr_list),
        "set": vr_list.flatmap(
            lambda v: st.tuples(st.just(v), st.lists(values, min_size=len(v), max_size=len(v)))
        ),
        "getInt": st.tuples(st.integers(0, 1)),
        "setBool": st.tuples(st.integers(0, 1)),
        "saveState": st.tuples(slots),
        "restoreState": st.tuples(slots),
        "freeState": st.tuples(slots),
        "serialize": st.tuples(slots),
        "deserialize": st.tuples(slots, st.one_of(st.none(), st.integers(0, 4000))),
        "derivative": st.tuples(vr_list, vr_list, st.lists(values, min_size=0, max_size=3)),
        "adjoint": st.tuples(vr_list, vr_list, st.lists(values, min_size=0, max_size=3)),
        "setTime": st.tuples(st.one_of(values, st.sampled_from([0.0, 0.1]))),
        "setStates": st.tuples(st.lists(values, min_size=1, max_size=3)),
        "getDerivatives": st.tuples(st.integers(0, 3)),
        "getStates": st.tuples(st.integers(0, 3)),
        "getIndicators": st.tuples(st.integers(0, 1)),
        "getNominals": st.tuples(st.integers(0, 3)),
        "doStep": st.tuples(times, steps),
    }
    names = [n for n in CALLS if function_name(n, fmi) is not None]
    return st.sampled_from(names).flatmap(
        lambda n: args.get(n, st.just(())).map(lambda a, n=n: [n, *a])
    )


def _ordinary_calls(fmi: int, kind: str, md):
    """A strategy for calls a master makes in a normal run, with ordinary values, so that
    sequences get deep into the state machine before a hostile call comes."""
    ordinary = st.sampled_from(ORDINARY)
    readable = [v.valueReference for v in md.modelVariables]
    # inputs and (outside continuous-time mode) tunable parameters: settable in a run
    writable = [
        v.valueReference
        for v in md.modelVariables
        if v.causality == "input" or (v.variability == "tunable" and kind == "CS")
    ]
    nx = len(md.derivatives)
    calls = [
        st.tuples(st.just("get"), st.lists(st.sampled_from(readable), min_size=1, max_size=3)),
    ]
    if writable:  # a plant without inputs has nothing to set in continuous-time mode
        calls.append(
            st.tuples(st.just("set"), st.sampled_from(writable), ordinary).map(
                lambda t: (t[0], [t[1]], [t[2]])
            )
        )
    calls.append(st.tuples(st.just("saveState"), slots))
    if kind == "CS":
        calls.append(st.tuples(st.just("doStep"), st.just("now"), st.sampled_from([0.01, 0.02])))
    else:
        calls += [
            st.tuples(st.just("setTime"), st.sampled_from([0.0, 0.01, 0.1, 1.0])),
            st.tuples(st.just("setStates"), st.lists(ordinary, min_size=nx, max_size=nx)),
            st.tuples(st.just("getDerivatives"), st.just(nx)),
            st.tuples(st.just("getStates"), st.just(nx)),
            st.tuples(st.just("completed")),
        ]
    return st.one_of(calls).map(list)


def _vr(md, name: str):
    return next((v.valueReference for v in md.modelVariables if v.name == name), None)


def _legal_start(fmi: int, kind: str) -> list:
    calls = [["setup", 0.0, None]] if fmi == 2 else []
    calls += [["enterInit", 0.0, None], ["exitInit"]]
    if kind == "ME":
        calls += [["newDiscrete"], ["enterCont"]]
    return calls


def _sequences(fmi: int, kind: str, md):
    """(calls, early_return): mostly a legal start, then six ordinary calls to one of any
    kind, order and value."""
    vrs = sorted({v.valueReference for v in md.modelVariables} | {12})  # 12: folded or absent
    ordinary = _ordinary_calls(fmi, kind, md)
    call = st.one_of(*[ordinary] * 6, _calls(fmi, vrs))
    start = st.sampled_from([[], *[_legal_start(fmi, kind)] * 3])
    return st.tuples(start, st.lists(call, min_size=1, max_size=30), st.booleans()).map(
        lambda t: (t[0] + t[1], t[2])
    )


def _finite(out) -> bool:
    if out is None:
        return True
    return all(math.isfinite(v) for v in out if isinstance(v, float))


class _Checker:
    """Walks one sequence's results with the standard's state machine."""

    def __init__(self, fmi, kind, md):
        self.fmi, self.kind = fmi, kind
        self.oracle = Oracle(fmi, kind, nx=len(md.derivatives))
        self.kinds = {v.valueReference: variable_kind(v) for v in md.modelVariables}
        self.saved: dict[int, str] = {}  # slot -> state of the state machine it holds
        self.blobs: dict[int, str] = {}
        self.step_vr = next(
            (v.valueReference for v in md.modelVariables if v.name == "rk4_step"), None
        )

    def check(self, calls, results) -> None:
        alive = True
        for i, (call, r) in enumerate(zip(calls, results)):
            where = f"call {i} {call} -> {r} (state {self.oracle.state})"
            name, args, status = call[0], call[1:], r["status"]
            fn = function_name(name, self.fmi)
            assert status != -1, "instantiation failed"
            if name == "free":
                alive = False
                continue
            if not alive:
                assert status == FAIL and not r["log"], where
                continue
            assert status in (OK, DISCARD, FAIL), where
            if status != OK:
                assert r["log"], f"no message: {where}"
            if not self.oracle.allowed(fn):
                assert status == FAIL, f"allowed against the standard: {where}"
            elif fn in UNSUPPORTED:
                assert status == FAIL, where
            if status == OK:
                assert _finite(r["out"]), f"OK with a non-finite output: {where}"
            self._values(name, args, status, r, where)
            self._states(name, args, status, r, where)
            self.oracle.after(fn, status)

    def _values(self, name, args, status, r, where) -> None:
        allowed = self.oracle.allowed(function_name(name, self.fmi))
        if name == "set":
            vrs, vals = args
            settable = settable_kinds(self.fmi, self.oracle.state)
            fine = all(self.kinds.get(v) in settable for v in vrs) and all(
                math.isfinite(x) for x in vals
            )
            fine = fine and not any(v == self.step_vr and x <= 0 for v, x in zip(vrs, vals))
            assert (status == OK) == (allowed and fine), f"set rules: {where}"
        elif status == OK and (name == "setup" or (name == "enterInit" and self.fmi == 3)):
            start, stop = args  # FMI 2 takes the times in fmi2SetupExperiment
            assert math.isfinite(start), where
            assert stop is None or (math.isfinite(stop) and stop >= start), where
        elif name == "setTime" and status == OK:
            assert math.isfinite(args[0]), where
        elif name == "setStates" and status == OK:
            assert all(math.isfinite(x) for x in args[0]), where
        elif name in ("derivative", "adjoint") and status == OK:
            assert all(math.isfinite(x) for x in args[2]), where
        elif name == "doStep":
            t, h = args
            if status != FAIL:
                assert t == "now" or math.isfinite(t), where
                assert math.isfinite(h) and h > 0, where
            if status == DISCARD:  # too long for one call: the FMU names a shorter step
                most = re.search(r"take steps of at most (\S+) s", r["log"][0])
                assert most and float(most.group(1)) < h, where

    def _states(self, name, args, status, r, where) -> None:
        """FMU states: which state of the state machine each slot holds."""
        if status != OK:
            return
        if name == "saveState":
            self.saved[args[0]] = self.oracle.state
        elif name == "serialize":
            owner = r["info"]["owner"]
            assert owner is not None, f"serialized a freed or empty FMU state: {where}"
            self.blobs[args[0]] = self.saved[owner]
        elif name == "deserialize":
            assert args[0] in self.blobs, f"deserialized bytes that are no FMU state: {where}"
            self.saved[r["info"]["slot"]] = self.blobs[args[0]]
        elif name == "restoreState":
            owner = r["info"]["owner"]
            assert owner is not None, f"restored a freed or empty FMU state: {where}"
            self.oracle.state = self.saved[owner]
        elif name == "freeState":
            owner = r["info"]["owner"]
            self.saved.pop(owner, None)


@pytest.fixture(scope="module")
def model_descriptions(exported):
    import fmpy

    def get(name, fmi):
        factory, kw = PARTS[name]
        return fmpy.read_model_description(str(exported(name, factory, fmi, **kw)))

    return get


@pytest.mark.slow
@pytest.mark.parametrize(("name", "fmi", "kind"), sorted(TARGETS))
def test_random_call_sequences_follow_the_standard(
    call_worker, model_descriptions, name, fmi, kind
):
    factory, kw = PARTS[name]
    worker = call_worker(name, factory, fmi, kind, **kw)
    md = model_descriptions(name, fmi)

    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(_sequences(fmi, kind, md))
    def run(sequence):
        calls, early_return = sequence
        results = worker.run(calls, early_return)
        if isinstance(results, Crash):
            raise AssertionError(f"{calls}\n{results}")
        _Checker(fmi, kind, md).check(calls, results)

    run()
