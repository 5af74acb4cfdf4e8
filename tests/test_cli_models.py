"""Every command that takes a MODEL takes a library name and the System JSON of that model
alike, with the same result.

The System JSON is written the way a user writes it (``mbd info NAME --ir FILE``); the
reference that it is the same model is the hash the generated controller tree records
(``<model>_context.json`` of ``mbd codegen NAME``, built from the library's factory):
the System read back from the file hashes equal to it, and ``mbd codegen FILE`` finds
that tree up to date.  Each command then runs once on the name and once on the file, and
its output (with the output paths and wall-clock ratios taken out), its exit status and
the files it wrote must be equal.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from cli_support import run_mbd

from mbd.catalog import load_model


@pytest.fixture(scope="module")
def ir_files(tmp_path_factory) -> dict[str, Path]:
    """``mbd info NAME --ir NAME.json`` for each model the cases use."""
    root = tmp_path_factory.mktemp("ir")
    files = {}
    for name in ("dc_motor", "dc_motor_speed_pi", "bouncing_ball", "gamma_seed", "car"):
        files[name] = root / f"{name}.json"
        run = run_mbd("info", name, "--ir", str(files[name]))
        assert run.status == 0, run.err
        assert f"wrote {files[name]}" in run.out
    return files


def test_the_file_holds_the_system_the_library_builds(ir_files, tmp_path):
    """The hash of the System read from the file is the one ``mbd codegen NAME`` recorded,
    and the tree generated from the name is up to date for the file."""
    out = tmp_path / "code"
    assert run_mbd("codegen", "dc_motor_speed_pi", "-o", str(out)).status == 0
    context = json.loads((out / "dc_motor_speed_pi_context.json").read_text())
    recorded = context["model"]["hash"]
    assert load_model(str(ir_files["dc_motor_speed_pi"])).hash == recorded
    again = run_mbd("codegen", str(ir_files["dc_motor_speed_pi"]), "-o", str(out))
    assert again.status == 0, again.err
    assert "up to date (input hash matches), nothing written" in again.out
    info = run_mbd("info", str(ir_files["dc_motor_speed_pi"]))
    assert f"hash {recorded[:16]}" in info.out


#: (command, model, arguments, files compared): one run on the name, one on the file;
#: ``{out}`` is the run's own output directory.
CASES = [
    ("info", "dc_motor_speed_pi", ["--equations"], []),
    ("info", "bouncing_ball", [], []),
    ("simulate", "dc_motor_speed_pi", ["--stop", "0.05", "--set", "pi_k=0.7"], []),
    ("simulate", "dc_motor", ["--stop", "0.02", "--out", "{out}/run.csv"], ["run.csv"]),
    ("simulate", "bouncing_ball", ["--stop", "1.5", "--events"], []),
    ("gamma", "gamma_seed", ["--json"], []),
    ("gamma", "gamma_seed", ["--sigma", "0.01"], []),
    (
        "codegen",
        "dc_motor_speed_pi",
        ["-o", "{out}"],
        ["dc_motor_speed_pi.c", "dc_motor_speed_pi.h", "dc_motor_speed_pi_context.json"],
    ),
    ("fmu", "dc_motor", ["-o", "{out}/m.fmu"], ["m.fmu:modelDescription.xml"]),
    ("fmu", "car", ["--fmi", "3", "-o", "{out}/c.fmu"], ["c.fmu:modelDescription.xml"]),
    (
        "sil",
        "dc_motor_speed_pi",
        ["--duration", "0.1", "--no-plots", "--report", "{out}", "--set", "pi_k=0.7"],
        [],
    ),
    ("build", "dc_motor_speed_pi", ["-o", "{out}"], ["dc_motor_speed_pi.dbc"]),
]
SLOW = {"fmu", "sil", "build"}


def _normalised(text: str, out: Path) -> str:
    """``text`` without what differs between the two runs by design: the output
    directory and measured time ratios."""
    text = text.replace(str(out), "{out}")
    return re.sub(r"SIL/MIL time [0-9.]+", "SIL/MIL time ?", text)


def _read(out: Path, name: str) -> bytes:
    archive, _, member = name.partition(":")
    if member:
        with zipfile.ZipFile(out / archive) as z:
            return z.read(member)
    return (out / name).read_bytes()


def _without_volatile(data: bytes, name: str) -> bytes:
    """Generation time stamps (FMI's generationDateAndTime) differ between two runs."""
    if name.endswith(".xml"):
        return re.sub(rb'generationDateAndTime="[^"]*"', b"", data)
    return data


@pytest.mark.parametrize(
    ("command", "model", "args", "files"),
    [pytest.param(*case, marks=[pytest.mark.slow] if case[0] in SLOW else []) for case in CASES],
    ids=[f"{c[0]}-{c[1]}-{i}" for i, c in enumerate(CASES)],
)
def test_a_command_gives_the_same_result_on_the_name_and_on_the_file(
    ir_files, tmp_path, command, model, args, files
):
    runs = {}
    for kind, spec in (("name", model), ("file", str(ir_files[model]))):
        out = tmp_path / kind
        argv = [a.replace("{out}", str(out)) for a in args]
        run = run_mbd(command, spec, *argv)
        assert run.errors == [], run.err
        runs[kind] = (run, out)
    (by_name, out_name), (by_file, out_file) = runs.values()
    assert by_name.status == by_file.status
    assert by_name.out.strip(), "the command printed nothing to compare"
    assert _normalised(by_name.out, out_name) == _normalised(by_file.out, out_file)
    for name in files:
        assert _without_volatile(_read(out_name, name), name) == _without_volatile(
            _read(out_file, name), name
        ), name


@pytest.mark.slow
def test_hil_gives_the_same_session_on_the_name_and_on_the_file(ir_files, tmp_path):
    """``mbd hil`` in lock-step on the virtual bus (its own process, as a user runs it)."""
    summaries = []
    for kind, spec in (("name", "dc_motor_speed_pi"), ("file", ir_files["dc_motor_speed_pi"])):
        cmd = [sys.executable, "-m", "mbd.cli", "hil", str(spec), "--bus", "virtual"]
        cmd += ["--duration", "0.2", "--lockstep", "--no-plots", "--json"]
        cmd += ["--workdir", str(tmp_path / kind / "work"), "--record", str(tmp_path / kind)]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        summaries.append(json.loads(done.stdout))
    by_name, by_file = summaries
    for key in ("model_hash", "samples", "tracking", "parameters", "sil", "exit_code"):
        assert by_name[key] == by_file[key], key
    assert by_name["sil"]["passed"] and by_name["samples"] == 200
