"""A System JSON given as MODEL is hostile input for every command that takes a MODEL: a
file that is not an IR, is cut short, is too large, nests without end, holds non-finite
numbers or fields of the wrong type ends in one line that names the file and says what to
do, before any work is done (no output directory, no generated code)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
from cli_support import assert_one_line_error, run_mbd

from mbd.catalog import load

pytestmark = pytest.mark.hostile

#: Each command that takes a MODEL, with the arguments it needs; ``{out}`` is a fresh path.
COMMANDS = {
    "info": [],
    "simulate": ["--stop", "0.01", "--out", "{out}/run.csv"],
    "codegen": ["-o", "{out}"],
    "build": ["-o", "{out}"],
    "fmu": ["-o", "{out}/m.fmu"],
    "sil": ["--duration", "0.01", "--report", "{out}"],
    "hil": ["--bus", "virtual", "--duration", "0.01", "--workdir", "{out}"],
    "gamma": [],
}


def _edited(doc: dict, edit) -> str:
    doc = copy.deepcopy(doc)
    edit(doc)
    return json.dumps(doc)


def _set(path: str, value):
    """An edit that puts ``value`` at ``path`` (keys and list indices, dot-separated)."""

    def edit(doc):
        *parents, last = path.split(".")
        for key in parents:
            doc = doc[int(key)] if isinstance(doc, list) else doc[key]
        doc[int(last) if isinstance(doc, list) else last] = value

    return edit


def _cases(text: str, with_events: str) -> dict[str, tuple[str, tuple[str, ...]]]:
    """(file text, fragments of the error line) by file name, from one good IR ``text``
    and one of a model with events."""
    doc, events = json.loads(text), json.loads(with_events)
    marked = _edited(doc, _set("parameters.0.value", 0.123456789))  # a number to replace
    return {
        "truncated.json": (text[: len(text) // 2], ("is not valid JSON",)),
        "empty.json": ("", ("is not valid JSON",)),
        "not_an_ir.json": ('{"states": [1, 2]}', ("is not a System JSON", "System.to_json()")),
        "version.json": (
            _edited(doc, _set("ir_version", 99)),
            ("IR version 99 is not supported", "System.to_json()"),
        ),
        "parameter_type.json": (
            _edited(doc, _set("parameters.0.value", "1.0")),
            ('parameters[0].value is "1.0", not a float',),
        ),
        "signal_type.json": (
            _edited(doc, _set("discrete.states.0.start", [0])),
            ("discrete.states[0].start is [0], not a float",),
        ),
        "period_type.json": (
            _edited(doc, _set("discrete.Ts", "1ms")),
            ('discrete.Ts is "1ms", not a number',),
        ),
        "metadata_type.json": (
            _edited(doc, _set("metadata", [])),
            ("metadata is [], not an object",),
        ),
        "function.json": (
            _edited(doc, _set("discrete.F", "not a CasADi function")),
            ("RuntimeError", "System.to_json()"),
        ),
        "overflow.json": (
            marked.replace("0.123456789", "1e999"),
            ("holds 1e999, which is not a finite number",),
        ),
        "nan.json": (
            marked.replace("0.123456789", "NaN"),
            ("holds NaN, which is not a finite number",),
        ),
        "nested.json": ("[" * 100_000, ("nests its JSON too deeply",)),
        "mode_type.json": (
            _edited(events, _set("continuous.events.modes.0.start", "0")),
            ('continuous.events.modes[0].start is "0", not a float',),
        ),
        "absent.json": (None, ("no such file",)),
    }


@pytest.fixture(scope="module")
def model_files(tmp_path_factory) -> dict[str, tuple[Path, tuple[str, ...]]]:
    root = tmp_path_factory.mktemp("models")
    out = {}
    cases = _cases(load("dc_motor_speed_pi").to_json(), load("bouncing_ball").to_json())
    for name, (text, fragments) in cases.items():
        if text is not None:
            (root / name).write_text(text)
        out[name] = (root / name, fragments)
    return out


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_hostile_model_file_is_one_line_naming_it(model_files, command, tmp_path):
    for name, (path, fragments) in model_files.items():
        out = tmp_path / name
        args = [a.replace("{out}", str(out)) for a in COMMANDS[command]]
        run = run_mbd(command, str(path), *args)
        assert_one_line_error(run, f"'{path}'", *fragments)
        assert not out.exists(), f"{command} {name}: started work before refusing the model"


def test_a_model_file_beyond_the_memory_budget_is_refused_before_it_is_read(monkeypatch, tmp_path):
    """The size estimate (mbd.budget) comes before reading: a sparse file of 64 GiB is
    refused at once, and so is a real one once the budget is smaller than its estimate."""
    huge = tmp_path / "huge.json"
    with huge.open("wb") as fh:
        fh.truncate(64 << 30)  # sparse: no disk used, nothing read
    run = run_mbd("info", str(huge))
    assert_one_line_error(run, f"reading model file '{huge}'", "needs about", "right file")
    small = tmp_path / "small.json"
    small.write_text(load("dc_motor").to_json())
    assert run_mbd("info", str(small)).status == 0
    monkeypatch.setattr("mbd.budget.memory_budget", lambda: small.stat().st_size)
    for command in ("info", "simulate", "gamma"):
        run = run_mbd(command, str(small))
        assert_one_line_error(run, f"reading model file '{small}'", "needs about")
