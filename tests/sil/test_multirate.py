"""Multi-rate controllers in generated C: the schedule by hand, and SIL equal to MIL bit for
bit for ``scara_cascade_multirate`` (10 kHz current, 1 kHz speed, 500 Hz position)."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest
from multirate_systems import TS, check_schedule, counting_controller

from mbd.catalog import load
from mbd.codegen import CompiledController, build_shared, generate
from mbd.models.robots.scara_multirate import RATES
from mbd.sil.runner import run_sil
from mbd.sil.scenario import Scenario
from mbd.simulation import simulate


def test_generated_step_runs_each_group_at_its_ticks(tmp_path):
    system = counting_controller()
    gen = generate(system, tmp_path / "counting")
    ctrl = CompiledController(gen, build_shared(gen))
    assert ctrl.instance_size == gen.memory["instance_bytes"]
    check_schedule(simulate(system, 12 * TS, inputs={"u": 0.5}, controller=ctrl))


def test_generated_code_declares_its_rate_groups(tmp_path):
    gen = generate(counting_controller(), tmp_path / "counting")
    header = gen.files["header"].read_text()
    assert "#define COUNTING_N_GROUPS 3" in header
    assert "#define COUNTING_HYPERPERIOD 10ul" in header
    source = gen.files["source"].read_text()
    table = re.findall(r'\{ "(\w+)", (\d+)ul, (\d+)ul, ([0-9.e-]+) \}', source)
    assert table == [("fast", "1", "0", "0.001"), ("a", "2", "1", "0.002"),
                     ("b", "5", "2", "0.005")]  # fmt: skip
    assert [g["kernel"] for g in gen.context["rates"]] == [
        "counting_GF_fast", "counting_GF_a", "counting_GF_b"
    ]  # fmt: skip


def test_generated_multirate_code_compiles_warning_free(tmp_path):
    gen = generate(counting_controller(), tmp_path / "counting")
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c"]
    subprocess.run(
        ["cc", *flags, str(gen.files["source"]), "-o", str(tmp_path / "c.o")], check=True
    )


@pytest.fixture(scope="module")
def cascade():
    return load("scara_cascade_multirate")


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["python", "c"])
def test_scara_cascade_sil_equals_mil_bit_for_bit(cascade, engine, tmp_path):
    """40 ms: 400 current, 40 speed and 20 position ticks, every value compared exactly."""
    res = run_sil(cascade, Scenario(duration=0.04), workdir=tmp_path, engine=engine)
    assert res.passed
    disc = cascade.discrete
    for s in (*disc.outputs, *disc.states):
        np.testing.assert_array_equal(res.sil[s.name], res.mil[s.name], err_msg=s.name)
    assert np.ptp(res.mil["u3"]) > 1.0  # the loop works: the voltages move


@pytest.mark.slow
def test_scara_cascade_groups_change_their_states_only_at_their_ticks(cascade):
    """Each group's states change between the recorded instants k and k + 1 only when the
    group ran at tick k, by hand from the periods and offsets: speed at 0, 10, 20, ...,
    position at 5, 25, 45, ..."""
    res = simulate(cascade, 0.02)
    ticks = np.arange(res.t.size - 1)
    by_hand = {
        "current": ticks,
        "speed": ticks[ticks % 10 == 0],
        "position": np.array([t for t in ticks if t in range(5, 200, 20)]),
    }
    assert [(g, e, o) for g, e, o in RATES] == [("current", 1, 0), ("speed", 10, 0),
                                                ("position", 20, 5)]  # fmt: skip
    for group in cascade.discrete.groups:
        changed = set()
        for name in group.states:
            changed |= set(np.flatnonzero(np.diff(res[name]) != 0))
        assert changed <= set(by_hand[group.name]), group.name
        assert len(changed) >= 0.8 * len(by_hand[group.name]), group.name


def test_info_lists_the_rate_groups(capsys):
    from mbd.cli import main

    assert main(["info", "scara_cascade_multirate"]) == 0
    text = capsys.readouterr().out
    assert "rate groups (rate-monotonic) (3)" in text
    assert re.search(r"position +every 20 Ts = 0\.002 s +from tick 5 +8 states, 0 outputs", text)


def test_the_guard_judges_each_group_alone_in_mil_and_in_c(tmp_path):
    """u = 0: group a's update 1/u and output 1/u are not finite at its ticks 0, 2, 4, 6;
    its state is held and its output safe there, while the fast group counts on."""
    import casadi as ca

    from mbd.guard import GuardCounts
    from mbd.simulation import ModelController
    from mbd.system import Discrete, RateGroup, Signal, System

    n, za, u = ca.SX.sym("n"), ca.SX.sym("za"), ca.SX.sym("u")
    disc = Discrete.from_sx(
        Ts=TS, states=["n", "za"], inputs=[Signal("u", start=1.0)],
        outputs=[Signal("y_fast"), Signal("y_a", safe=9.0)], z=[n, za], u=u, p=[],
        z_next=[n + 1, za + 1 / u], y=[n, 1 / u],
        rates=[RateGroup("fast", 1, 0, ["n"], ["y_fast"]), RateGroup("a", 2, 0, ["za"], ["y_a"])],
    )  # fmt: skip
    system = System("guarded", discrete=disc)
    gen = generate(system, tmp_path / "guarded")
    code = CompiledController(gen, build_shared(gen))
    model = ModelController(disc)
    want = GuardCounts(states_held=4, outputs_replaced=4)
    for ctrl in (model, code):
        res = simulate(system, 6 * TS, inputs={"u": 0.0}, controller=ctrl)
        np.testing.assert_array_equal(res["n"], np.arange(7.0))
        np.testing.assert_array_equal(res["za"], np.zeros(7))
        np.testing.assert_array_equal(res["y_a"], np.full(7, 9.0))
        counts = ctrl.guard.counts if ctrl is model else ctrl.guard
        assert counts == want, type(ctrl).__name__
