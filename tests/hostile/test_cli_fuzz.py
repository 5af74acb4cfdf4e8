"""Property-based fuzzing of every ``mbd`` command's arguments (hypothesis).

For each sub-command the arguments are read from the real parser (so an option added
later is fuzzed without editing this file) and filled with hostile values: numbers that
are not finite, negative, huge or tiny; paths that are directories where a file is
expected and the other way round, unwritable, not UTF-8, devices; assignments to unknown
or impossible parameters; expressions that are not arithmetic.  The property, for every
example: exit status 0 or a known failure status with one ``mbd COMMAND: error:`` line,
never a traceback, never an internal error (an exception no check expected), and never a
hang: work still running after :data:`CTRL_C_AFTER` seconds gets a Ctrl-C
(KeyboardInterrupt) and must stop within :data:`GRACE` seconds with status 130.

Commands run in this process through :func:`mbd.cli.main` (fast, a per-example timer);
the examples are derandomized (the same in every CI run) and bounded per command, so the
suite's time is bounded.  ``MBD_FUZZ_EXAMPLES=N`` runs N random examples per command
instead (a longer, non-repeatable fuzzing session).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import tempfile
import time
from pathlib import Path

import pytest
from cli_support import Run, assert_well_behaved, run_mbd
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from mbd.cli import build_parser

pytestmark = pytest.mark.hostile

#: Seconds an example may work before it gets a Ctrl-C.
CTRL_C_AFTER = 2.0
#: Seconds a command may take to stop after the Ctrl-C (compilers are killed, pool
#: workers finish the one run they are in).
GRACE = 60.0

_RANDOM = os.environ.get("MBD_FUZZ_EXAMPLES")
#: Examples per command in CI: the cheap commands more, those whose valid runs are
#: whole pipelines fewer (their valid examples spend CTRL_C_AFTER each).
EXAMPLES = {"demo": 3, "hil": 8, "build": 8, "fmu": 8, "sil": 10, "arps": 8}
DEFAULT_EXAMPLES = 12

COMMANDS: dict[str, argparse.ArgumentParser] = next(
    a.choices for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)
)


class Hang(BaseException):
    """The command ignored the Ctrl-C for GRACE seconds (main() does not catch this)."""


@contextlib.contextmanager
def ctrl_c_after(seconds: float, grace: float, again: float = 1.0):
    """A Ctrl-C (KeyboardInterrupt) after ``seconds`` of work, again every ``again``
    seconds, and :class:`Hang` ``grace`` seconds after the first.

    A KeyboardInterrupt raised while Python runs a garbage-collector callback or a
    ``__del__`` is swallowed (printed as "Exception ignored"), as a real Ctrl-C would be;
    pressing it again is what a user does then, so the timer does it too.
    """
    state = {"running": True, "deadline": None}

    def alarm(signum, frame):
        if not state["running"]:
            return
        now = time.monotonic()
        if state["deadline"] is None:
            state["deadline"] = now + grace
        elif now >= state["deadline"]:
            raise Hang(f"still running {grace} s after Ctrl-C")
        signal.setitimer(signal.ITIMER_REAL, min(again, max(state["deadline"] - now, 0.01)))
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield state
    finally:
        state["running"] = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# ----------------------------------------------------------------------------- a workspace
def _import_everything() -> None:
    """Import mbd and the libraries it loads lazily, before any example: a Ctrl-C that
    lands inside an import leaves a half-initialised module behind in this process (a
    real ``mbd`` process exits instead), which would fail the examples after it."""
    import importlib
    import pkgutil

    import matplotlib

    import mbd

    matplotlib.use("Agg")
    for name in ("matplotlib.pyplot", "fmpy", "cantools", "can", "control", "jinja2"):
        importlib.import_module(name)
    for info in pkgutil.walk_packages(mbd.__path__, "mbd."):
        importlib.import_module(info.name)


@pytest.fixture(scope="module")
def ws():
    """Files and directories the paths point at, in a directory that is also the cwd."""
    import mbd.user_paths as up
    from mbd.catalog import load

    _import_everything()

    root = Path(tempfile.mkdtemp(prefix="mbd-fuzz-"))
    (root / "dir").mkdir()
    (root / "file.txt").write_text("not a model\n")
    (root / "empty").write_bytes(b"")
    (root / "latin1.toml").write_bytes("duration = 1 # ü\n".encode("latin-1"))
    (root / "list.json").write_text("[1, 2]\n")
    (root / "model.json").write_text(load("gamma_seed").to_json())
    (root / "servo.json").write_text(load("dc_motor_speed_pi").to_json())
    (root / "cut.json").write_text(load("gamma_seed").to_json()[:2000])
    typed = load("gamma_seed").to_dict()
    typed["parameters"][0]["value"] = "1"  # a number as text
    (root / "typed.json").write_text(json.dumps(typed))
    (root / "rec.csv").write_text("time,w_ref\n0,1\n0.01,2\n")
    (root / "ragged.csv").write_text("time,w_ref\n0,1\n0.01\n")
    (root / "scenario.toml").write_text("duration = 0.01\n[parameters]\npi_k = 0.7\n")
    (root / "open.toml").write_text(
        'duration = 1\nmode = "open-loop"\n[recording]\nfile = "rec.csv"\n'
    )
    (root / "types.toml").write_text('duration = 1\nrecording = "inputs.csv"\nstimulus = [1]\n')
    (root / "prog.arps").write_text("GO A\n.LOCATIONS\nA = 400, 100, 300, 0, 180, 0\n.END\n")
    (root / "bad.arps").write_text("GO\nJUMP 99\n")
    (root / "x.dbc").write_text('VERSION ""\n')
    old_cwd, old_limit = Path.cwd(), up.TEXT_LIMIT
    os.chdir(root)
    up.TEXT_LIMIT = 1 << 20  # /dev/zero as a scenario: refused after 1 MiB, not 256
    try:
        yield root
    finally:
        up.TEXT_LIMIT = old_limit
        os.chdir(old_cwd)


# ----------------------------------------------------------------------------- values
#: Chance that one argument takes a hostile value: examples mix a few hostile values into
#: otherwise usable command lines, so they get past the parser into the commands.
HOSTILE = 0.3

HOSTILE_TEXT = st.sampled_from(
    ["", " ", "-", "--", "=", "==", "\t", "ü", "\udcff", "x" * 300, "$(touch pwned)", "%s%n"]
) | st.text(
    alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
    max_size=12,
)
NUMBERS = (
    st.sampled_from(
        [
            "nan",
            "inf",
            "-inf",
            "-1",
            "0",
            "-0",
            "1e-300",
            "5e-324",
            "1e300",
            "1e9",
            "1e-9",
            "abc",
            "",
            "1e",
            "0x10",
            "1_0",
            "\u0661",
            "-1e-3",
            "1e-7",
        ]  # fmt: skip
    )
    | st.floats().map(repr)
    | st.integers(-(10**20), 10**20).map(str)
)
SMALL_NUMBERS = st.sampled_from(["0.001", "0.01", "0.05", "0.1", "0.5", "1", "2"])
INTEGERS = st.sampled_from(["-1", "2**70", "1e3", "", "x", str(2**70), "-0"]) | (
    st.integers(-5, 10**6).map(str)
)
SMALL_INTEGERS = st.sampled_from(["0", "1", "2", "3", "5"])
PATHS = st.sampled_from(
    [
        "dir",
        "file.txt",
        "file.txt/child",
        "dir/out",
        "nosuch/deeper/x",
        "empty",
        "latin1.toml",
        "/sys/kernel/mbd-fuzz/x",
        "/dev/null",
        "/dev/zero",
        "",
        ".",
        "..",
        "x.txt",
        "x",
        "dir/x.png",
        "\udcffname",
        "a" * 300,
        "rec.csv",
        "ragged.csv",
    ]  # fmt: skip
)
PARAMETERS = st.sampled_from(
    [
        "plant_motor_R",
        "plant_motor_L",
        "pi_u_min",
        "pi_u_max",
        "pi_k",
        "pi_Ti",
        "motor_R",
        "gear_ratio",
        "q1",
        "Kp",
        "nope",
        "",
        "a.b",
        "pi_u_min ",
    ]  # fmt: skip
)
ASSIGNMENTS = st.builds(lambda n, v: f"{n}={v}", PARAMETERS, NUMBERS) | st.sampled_from(
    ["=", "x", "==1", "a=1=2", "pi_k", "=1", "pi_u_min=100", "plant_motor_R=-1"]
)
GOOD_ASSIGNMENTS = st.sampled_from(
    ["pi_k=0.7", "plant_motor_R=1.1", "pi_u_max=20", "gear_ratio=12", "pi_Ti=0.04"]
)
POLYNOMIALS = st.sampled_from(
    [
        "__import__('os').system('true')",
        "s**100 + q",
        "(",
        "q/0",
        "1e400*s + q",
        "s^1e9 + q",
        "lambda: 1",
        "s[0]",
        "'s'",
        "open('x')",
        "s.real",
        "",
        "1/(s+q)",
    ]  # fmt: skip
)
GOOD_POLYNOMIALS = st.sampled_from(
    ["s + 1 + q", "(39+2*q1)*s^3 + 54*s^2 + (14.5+q1)*s + 1", "s**2 + q*s + 1"]
)
RANGES = st.builds(
    lambda n, a, b: f"{n}={a}:{b}", st.sampled_from(["q", "q1", "nope", ""]), NUMBERS, NUMBERS
) | st.sampled_from(["q", "q=0", "q=1:0", "q=0:1:2", "=0:1"])
SWEEPS = st.builds(
    lambda n, a, b, k: f"{n}={a}:{b}:{k}", PARAMETERS, NUMBERS, NUMBERS, INTEGERS
) | st.sampled_from(["pi_k=0.5:1:100000000", "pi_k=1:0:3", "pi_k", "=::"])
TOLERANCES = st.sampled_from(
    ["abs=inf,rel=inf", "abs=nan", "abs=-1", "", "abs=1,abs=2", "abs", "x=1", ",", "abs=1,"]
) | st.builds(lambda a, b: f"abs={a},rel={b}", NUMBERS, NUMBERS)
FAULTS = st.sampled_from(["drop:2", "bus-off:nan", "lose:1", "x", "delay:-1ms"]) | st.builds(
    lambda k, v: f"{k}:{v}", st.sampled_from(["drop", "delay", "corrupt", "stop-plant"]), NUMBERS
)
MODELS = st.sampled_from(
    ["nosuch", "", "-", "list.json", "model.json", "dir", "file.txt", "absent.json", "ü"]
    + ["servo.json", "cut.json", "typed.json"]
)
#: Usable models per command: cheap to build, and each with what the command needs.
GOOD_MODELS = {
    "codegen": ["dc_motor_speed_pi", "diff_drive_tracking"],
    "build": ["dc_motor_speed_pi", "diff_drive_tracking"],
    "sil": ["dc_motor_speed_pi", "diff_drive_tracking"],
    "hil": ["dc_motor_speed_pi", "diff_drive_tracking"],
    "fmu": ["dc_motor", "gamma_seed", "dc_motor_speed_pi"],
    "gamma": ["gamma_seed", "joint_servo_pid"],
}
DEFAULT_MODELS = ["dc_motor", "dc_motor_speed_pi", "gamma_seed", "car", "diff_drive_tracking"]
#: Usable output paths by the option's dest (fresh names under the workspace).
GOOD_OUTPUTS = {
    "out": ["out/run.csv", "out/d1", "fresh.csv"],
    "plot": ["out/p.png", "out/p.svg"],
    "stimuli": ["out/s.json"],
    "ir": ["out/model.json"],
    "output": ["out/m.fmu"],
    "report": ["out/report"],
    "record": ["out/rec"],
    "workdir": ["out/work"],
}

#: (usable, hostile) values by the option's dest; the rest by type (see values_for).
BY_DEST = {
    "set": (GOOD_ASSIGNMENTS, ASSIGNMENTS),
    "slice": (st.sampled_from(["q1=0.5", "q=0.5"]), ASSIGNMENTS),
    "sensor_noise": (st.sampled_from(["*=0.001", "w=0"]), ASSIGNMENTS),
    "sensor_quantum": (st.sampled_from(["*=0.01"]), ASSIGNMENTS),
    "actuator_limit": (
        st.sampled_from(["u=-10:10"]),
        st.builds(lambda a, b: f"{a}:{b}", ASSIGNMENTS, NUMBERS),
    ),
    "tune": (
        st.sampled_from(["pi_k=0.7@0.01"]),
        st.builds(lambda a, t: f"{a}@{t}", ASSIGNMENTS, NUMBERS),
    ),
    "tol": (st.sampled_from(["abs=1e-9,rel=1e-6", "rel=1e-9", "abs=0"]), TOLERANCES),
    "sweep": (st.sampled_from(["pi_k=0.5:1:2", "pi_Ti=0.04:0.06:2"]), SWEEPS),
    "fault": (st.sampled_from(["drop:0.1", "delay:1ms@0-0.01", "stop-plant:0.02"]), FAULTS),
    "period": (
        st.sampled_from(["1ms", "0.002"]),
        st.sampled_from(["0", "-1ms", "1e-10", "abc", "1e9s", "nan", "inf"]),
    ),
    "bus": (st.just("virtual"), st.sampled_from(["socketcan:nope0", "bogus", "", "virtual:x"])),
    "poly": (GOOD_POLYNOMIALS, POLYNOMIALS),
    "tf": (st.sampled_from(["1/(s + 1 + q)", "(s+1)/(s**2 + q*s + 1)"]), POLYNOMIALS),
    "param": (st.sampled_from(["q=0:1", "q1=0:1"]), RANGES),
    "uncertain": (st.sampled_from(["q1", "q1=0:0.5"]), RANGES | PARAMETERS),
    "plane": (st.sampled_from(["q,q1"]), st.sampled_from(["q", "q,q", "a,b", ""])),
    "hyperbola": (st.sampled_from(["0.5,0.7"]), st.sampled_from(["nan,1", "1", "-1,2", ""])),
    "program": (st.sampled_from(["palletizing", "prog.arps"]), PATHS | st.just("bad.arps")),
    "map": (st.sampled_from(["box", "empty", "maze"]), st.sampled_from(["nosuch", "", "."])),
    "cc": (st.just("cc"), st.sampled_from(["nosuchcc", "/bin/false", "true", ""])),
    # a Dask address that fails at once; connecting to a cluster is tested on its own
    "scheduler": (st.just("not-an-address"), st.sampled_from(["", "tcp://", "x:y:z"])),
    "scenario": (
        st.just("scenario.toml"),
        PATHS | st.sampled_from(["open.toml", "types.toml", "latin1.toml"]),
    ),
    "code": (st.just("dir"), PATHS),
    "dbc": (st.just("x.dbc"), PATHS),
    "fmu": (st.just("nosuch.fmu"), PATHS),
    "duration": (st.sampled_from(["0.01", "0.05"]), NUMBERS),
    "stop": (st.sampled_from(["0.01", "0.1"]), NUMBERS),
}


def values_for(command: str, action: argparse.Action) -> tuple[st.SearchStrategy, ...]:
    """(usable, hostile) value strategies for one argument of ``command``."""
    dest = action.dest
    if dest == "model":
        return st.sampled_from(GOOD_MODELS.get(command, DEFAULT_MODELS)), MODELS
    if dest in BY_DEST:
        return BY_DEST[dest]
    if dest in GOOD_OUTPUTS:
        return st.sampled_from(GOOD_OUTPUTS[dest]), PATHS
    if action.choices:
        return st.sampled_from([str(c) for c in action.choices]), HOSTILE_TEXT
    name = getattr(action.type, "__name__", "")
    if name in ("int", "non_negative_int"):
        return SMALL_INTEGERS, INTEGERS
    if name in ("float", "finite_float", "positive_float"):
        return SMALL_NUMBERS, NUMBERS
    return HOSTILE_TEXT, HOSTILE_TEXT


@st.composite
def command_lines(draw, command: str) -> list[str]:
    """``[command, positionals..., options...]``, each value hostile with chance HOSTILE."""
    parser = COMMANDS[command]

    def value(action: argparse.Action) -> str:
        good, bad = values_for(command, action)
        return draw(bad if draw(st.floats(0, 1)) < HOSTILE else good)

    argv = [command]
    for a in parser._actions:
        if a.option_strings or a.dest == "help":
            continue
        if a.nargs == "?" and draw(st.booleans()):
            continue
        argv.append(value(a))
    options = []
    for a in parser._actions:
        if not a.option_strings or a.dest in ("help", "debug"):
            continue
        # hil without --bus re-executes itself in a network namespace: its own tests
        needed = a.required or (command == "hil" and a.dest == "bus")
        if not needed and draw(st.floats(0, 1)) < 0.6:
            continue
        flag = draw(st.sampled_from(a.option_strings))
        if a.nargs == 0:
            options.append([flag])
            continue
        repeat = draw(st.integers(1, 2)) if isinstance(a, argparse._AppendAction) else 1
        for _ in range(repeat):
            options.append([flag, value(a)])
    options = draw(st.permutations(options)) if options else []
    if draw(st.integers(0, 19)) == 0:
        options.append([draw(st.sampled_from(["--bogus", "-z", "--stop=1", "---"]))])
    return argv + [x for opt in options for x in opt]


def run_with_ctrl_c(argv: list[str]) -> Run:
    with ctrl_c_after(CTRL_C_AFTER, GRACE):
        return run_mbd(*argv)


def _settings(command: str) -> settings:
    examples = int(_RANDOM) if _RANDOM else EXAMPLES.get(command, DEFAULT_EXAMPLES)
    return settings(
        max_examples=examples,
        derandomize=not _RANDOM,
        database=None,
        deadline=None,
        phases=[Phase.explicit, Phase.generate, Phase.shrink],
        suppress_health_check=[
            HealthCheck.too_slow,
            HealthCheck.data_too_large,
            HealthCheck.function_scoped_fixture,
        ],
    )


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_answers_hostile_arguments_in_one_line(command, ws):
    @_settings(command)
    @given(argv=command_lines(command))
    def fuzz(argv):
        assert_well_behaved(run_with_ctrl_c(argv))

    fuzz()


def test_the_harness_interrupts_work_and_detects_a_hang(ws, monkeypatch):
    """The timer's Ctrl-C reaches a running command, and a command that swallows it is
    reported as a hang (the fuzzer's property can fail)."""
    import mbd.cli as cli

    started = []

    def forever(args):
        started.append("forever")
        while True:
            time.sleep(0.01)

    monkeypatch.setattr(cli, "_cmd_models", forever)
    with ctrl_c_after(3.0, 5.0):  # after the parser is built, even on a loaded machine
        run = run_mbd("models")
    assert started and run.status == 130 and "mbd models: interrupted" in run.err

    def deaf(args):
        started.append("deaf")
        t0 = time.monotonic()
        while time.monotonic() - t0 < 30:
            with contextlib.suppress(KeyboardInterrupt):
                time.sleep(0.01)

    monkeypatch.setattr(cli, "_cmd_models", deaf)
    with pytest.raises(Hang), ctrl_c_after(3.0, 0.5, again=0.1):
        run_mbd("models")
    assert started[-1] == "deaf"
