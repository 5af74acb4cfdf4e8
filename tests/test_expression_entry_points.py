"""No user-facing expression reaches Python (issue 15, observation 1).

Every entry point that reads an expression or a number from a user refuses code, through
its public function and through the ``mbd`` command, with the column of the problem and
no file written; and no module of ``mbd`` calls ``eval``, ``exec``, ``compile``,
``sympify``, ``parse_expr`` (or their kin) except the internal uses listed below.
"""

from __future__ import annotations

import ast
import contextlib
import json
import math
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mbd.analysis.polynomial import PolynomialError, from_expression, from_transfer_function
from mbd.arguments import UsageError, parse_assignments
from mbd.cli import main
from mbd.hil.tuning import LiveTuningError, Tune, parse_tune
from mbd.planning import arps
from mbd.sil.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[1]

# what a hostile user types, and what the refusal must say (case-insensitive: ARPS is
# upper case, where LAMBDA is an unknown name rather than a keyword)
PAYLOADS = {
    "__import__": ("__import__('os').system('touch pwned')", "unknown function '__import__'"),
    "attribute access": ("(1).__class__", r"attribute access \('\.'\) is not allowed"),
    "unknown function": ("open('pwned', 'w')", "unknown function 'open'"),
    "lambda": ("(lambda: 1)()", "'lambda' is a Python keyword|unknown name 'lambda'"),
    "subscript": ("(1)[0]", "subscripts and lists are not allowed"),
    "string": ("'1'", "strings are not allowed"),
}
MODEL = "dc_motor_speed_pi"


def _scenario(tmp: Path, payload: str, where: str) -> Path:
    text = {
        "parameter": f"duration = 0.01\n[parameters]\nplant_motor_R = {json.dumps(payload)}\n",
        "stimulus": (
            'duration = 0.01\n[[stimulus]]\nsignal = "w_ref"\ntype = "step"\n'
            f"at = 0.001\nvalue = {json.dumps(payload)}\n"
        ),
    }[where]
    path = tmp / f"{where}.toml"
    path.write_text(text)
    return path


def _arps(tmp: Path, payload: str, where: str) -> Path:
    text = {
        "SET": f"SET X={payload}\n",
        "IF": f"SET X=1\nIF X < {payload} THEN 10\n10 HALT\n",
    }[where]
    path = tmp / f"{where.lower()}.arps"
    path.write_text(text)
    return path


# entry point -> (public call, its error type, command line), each given the payload
ENTRY_POINTS = {
    "gamma --poly": (
        lambda p, tmp: from_expression(f"s^2 + q*s + {p}", ["q"]),
        PolynomialError,
        lambda p, tmp: ["gamma", "--poly", f"s^2 + q*s + {p}", "--param", "q=0:1"],
    ),
    "gamma --tf": (
        lambda p, tmp: from_transfer_function(f"1/(s^2 + q*s + {p})", ["q"]),
        PolynomialError,
        lambda p, tmp: ["gamma", "--tf", f"1/(s^2 + q*s + {p})", "--param", "q=0:1"],
    ),
    "simulate --set": (
        lambda p, tmp: parse_assignments([f"plant_motor_R={p}"]),
        UsageError,
        lambda p, tmp: ["simulate", MODEL, "--stop", "0.01", "--set", f"plant_motor_R={p}"],
    ),
    "codegen --set": (
        lambda p, tmp: parse_assignments([f"pi_k={p}"]),
        UsageError,
        lambda p, tmp: ["codegen", MODEL, "-o", str(tmp / "c"), "--set", f"pi_k={p}"],
    ),
    "build --set": (
        lambda p, tmp: parse_assignments([f"pi_k={p}"]),
        UsageError,
        lambda p, tmp: ["build", MODEL, "-o", str(tmp / "b"), "--set", f"pi_k={p}"],
    ),
    "hil --tune value": (
        lambda p, tmp: parse_tune(f"pi_k={p}@0.1"),
        LiveTuningError,
        lambda p, tmp: ["hil", MODEL, "--tune", f"pi_k={p}@0.1"],
    ),
    "hil --tune time": (
        lambda p, tmp: parse_tune(f"pi_k=1.5@{p}"),
        LiveTuningError,
        lambda p, tmp: ["hil", MODEL, "--tune", f"pi_k=1.5@{p}"],
    ),
    "sil scenario parameter": (
        lambda p, tmp: load_scenario(_scenario(tmp, p, "parameter")),
        ScenarioError,
        lambda p, tmp: ["sil", MODEL, "--scenario", str(_scenario(tmp, p, "parameter"))],
    ),
    "sil scenario stimulus": (
        lambda p, tmp: load_scenario(_scenario(tmp, p, "stimulus")),
        ScenarioError,
        lambda p, tmp: ["sil", MODEL, "--scenario", str(_scenario(tmp, p, "stimulus"))],
    ),
    "arps SET": (
        lambda p, tmp: arps.load_program(_arps(tmp, p, "SET")),
        arps.ArpsSyntaxError,
        lambda p, tmp: ["arps", str(_arps(tmp, p, "SET"))],
    ),
    "arps IF": (
        lambda p, tmp: arps.load_program(_arps(tmp, p, "IF")),
        arps.ArpsSyntaxError,
        lambda p, tmp: ["arps", str(_arps(tmp, p, "IF"))],
    ),
}
CASES = [(e, p) for e in ENTRY_POINTS for p in PAYLOADS]


@pytest.mark.parametrize(("entry", "payload"), CASES)
def test_public_functions_refuse_code_with_the_column(entry, payload, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    call, error, _ = ENTRY_POINTS[entry]
    text, message = PAYLOADS[payload]
    with pytest.raises(error) as info:
        call(text, tmp_path)
    assert re.search(message, str(info.value), re.IGNORECASE), str(info.value)
    assert "at column" in str(info.value)
    assert not (tmp_path / "pwned").exists()


@pytest.mark.parametrize(("entry", "payload"), CASES)
def test_the_command_line_refuses_code_with_the_column(
    entry, payload, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    _, _, argv = ENTRY_POINTS[entry]
    text, message = PAYLOADS[payload]
    assert main(argv(text, tmp_path)) == 1
    out, err = capsys.readouterr()
    command = entry.split()[0]
    assert err.startswith(f"mbd {command}: error: ") and "Traceback" not in err
    first = err.splitlines()[0]
    assert re.search(message, first, re.IGNORECASE) and "at column" in first, err
    assert not (tmp_path / "pwned").exists()


def test_the_issues_command_creates_no_file(tmp_path):
    # the exact reproduction of issue 15: before, the file appeared and a verdict followed
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mbd.cli",
            "gamma",
            "--poly",
            "s^2 + q*s + __import__('os').system('touch pwned')",
            "--param",
            "q=0:1",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1 and proc.stdout == ""
    assert not (tmp_path / "pwned").exists()
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "unknown function '__import__' at column 13" in lines[0]


def test_the_entry_points_accept_arithmetic(tmp_path):
    assert parse_assignments(["pi_k=2*pi", "pi_Ti=5e-2"]) == {"pi_k": 2 * math.pi, "pi_Ti": 0.05}
    assert parse_tune("pi_k = 1/2 @ 2*0.05") == Tune("pi_k", 0.5, 0.1)
    path = tmp_path / "s.toml"
    path.write_text(
        'duration = 0.01\n[parameters]\nplant_motor_R = "1.2 - 0.1"\n'
        '[[stimulus]]\nsignal = "w_ref"\ntype = "sine"\namplitude = 1\nfrequency = "1/(2*pi)"\n'
    )
    sc = load_scenario(path)
    assert sc.parameters == {"plant_motor_R": 1.2 - 0.1}
    assert sc.stimuli["w_ref"].frequency == 1 / (2 * math.pi)
    program = arps.parse("SET A=2\nSET B=(A + 1)*-2/4\n")
    assert program.programs["MAIN"][1].args[1].evaluate({"A": 2.0}) == -1.5
    for text in ("s^2 + 2*0.7*s + 1", "s**2 + sqrt(2)*s + 1", "(s + 1)*(s + pi)"):
        assert from_expression(text, []).degree == 2


TEXTS = st.one_of(
    st.text(max_size=80),
    st.text(alphabet="0123456789.eE+-*/^() sq_,'\"[]:=<>@\x00", max_size=60),
    st.binary(max_size=80).map(lambda b: b.decode("utf-8", "surrogateescape")),
)


@settings(max_examples=200, deadline=None)
@given(text=TEXTS)
def test_random_text_gives_only_the_entry_points_own_error(text):
    for call, error in (
        (lambda: from_expression(text, ["q"]), PolynomialError),
        (lambda: from_transfer_function(text, ["q"]), PolynomialError),
        (lambda: parse_assignments([f"pi_k={text}"]), UsageError),
        (lambda: parse_tune(f"pi_k={text}@{text}"), LiveTuningError),
        (lambda: arps.parse(f"SET X={text}\n"), arps.ArpsError),
    ):
        with contextlib.suppress(error):  # anything else fails the test
            call()


# --- no module of mbd runs code from text ----------------------------------------------

#: Calls that run, compile or import code from a string, or read text as Python.
FORBIDDEN = {
    "eval",
    "exec",
    "compile",
    "__import__",
    "sympify",
    "parse_expr",
    "S",  # sympy.S(...) is sympify
    "lambdify",
    "import_module",
    "literal_eval",
}
#: The internal uses, each proven not to see a user's text: (module, call) -> count.
ALLOWED = {
    # lambdify compiles SymPy's printout of CharPoly coefficients; those are built from the
    # parse tree of mbd.expressions (declared identifiers, whitelisted functions) or from a
    # System's CasADi functions, never from text
    ("mbd/analysis/polynomial.py", "lambdify"): 1,
    # the same for the absolute-value polynomials of those coefficients (rounding bounds)
    ("mbd/analysis/certificate.py", "lambdify"): 1,
    # imports the fixed COMMAND_MODULES list of the CLI
    ("mbd/cli.py", "import_module"): 1,
    # imports the module of a CATALOG entry: a user's model name is looked up in the
    # table (UnknownModel otherwise), never imported by name
    ("mbd/catalog.py", "import_module"): 1,
    # imports the module that a package's fixed export table names for an exported name;
    # any other name raises AttributeError
    ("mbd/_lazy.py", "import_module"): 1,
}


def forbidden_calls(source: str) -> list[str]:
    """Names of forbidden calls and imports in a module's source."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call):
            f = node.func
            name = (
                f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            )
            if isinstance(f, ast.Attribute) and name == "compile":
                continue  # re.compile: a pattern, not code
            if name in FORBIDDEN:
                found.append(name)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("sympy"):
            found += [a.name for a in node.names if a.name in FORBIDDEN]
            if (node.module or "").startswith("sympy.parsing"):
                found.append(node.module)
        elif isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.startswith("sympy.parsing")]
    return found


def test_the_checker_finds_what_it_looks_for():
    src = (
        "import sympy as sp\nfrom sympy.parsing.sympy_parser import parse_expr\n"
        "from sympy import sympify\nimport re\n"
        "sp.sympify(x); sympify(x); sp.S(x); eval(x); exec(x); compile(x, 'f', 'exec')\n"
        "parse_expr(x); __import__(x); re.compile(x); sp.S.Zero\n"
    )
    assert Counter(forbidden_calls(src)) == Counter(
        {
            "sympy.parsing.sympy_parser": 1,
            "parse_expr": 2,
            "sympify": 3,
            "S": 1,
            "eval": 1,
            "exec": 1,
            "compile": 1,
            "__import__": 1,
        }
    )


def test_no_module_of_mbd_runs_code_from_text():
    found: Counter = Counter()
    for path in sorted((ROOT / "mbd").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        for name in forbidden_calls(path.read_text()):
            found[(rel, name)] += 1
    assert dict(found) == ALLOWED
