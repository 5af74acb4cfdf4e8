"""Bad input to every ``mbd`` command ends in one line that names what, where and what to
do, and a non-zero exit status; never a traceback, never work started on a bad path.

Each case below printed a traceback (or was silently accepted) before the CLI's error
mechanism, the output-path checks and the input readers; the commands run in this
process through :func:`mbd.cli.main`, a few through the real console script where the
process itself matters (signals, pipes, argv bytes).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from cli_support import assert_one_line_error, run_mbd

from mbd.cli import INTERNAL_ERROR

pytestmark = pytest.mark.hostile

SCRIPT = Path(sys.executable).with_name("mbd")


def mbd_process(*args: str, **kwargs) -> subprocess.Popen:
    cmd = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "mbd.cli"]
    return subprocess.Popen(
        cmd + list(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kwargs
    )


@pytest.fixture
def unwritable(tmp_path) -> Path:
    """A directory nobody may create files in: /sys (refuses even root), else chmod 0500."""
    for candidate in (Path("/sys/kernel"), Path("/sys")):
        try:
            with tempfile.TemporaryFile(dir=candidate):
                pass
        except OSError:
            return candidate
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        with tempfile.TemporaryFile(dir=d):
            pytest.skip("cannot make an unwritable directory here")
    except OSError:
        return d


@pytest.fixture
def files(tmp_path) -> dict[str, Path]:
    d = tmp_path / "a_dir"
    d.mkdir()
    f = tmp_path / "a_file"
    f.write_text("x\n")
    latin1 = tmp_path / "latin1.txt"
    latin1.write_bytes("duration = 1 # Geschwindigkeit ü\n".encode("latin-1"))
    return {"dir": d, "file": f, "latin1": latin1, "tmp": tmp_path}


# ------------------------------------------------------------------ output paths
#: (argv before the path, option, kind): every option that writes. ``file`` options take
#: a file name, ``dir`` options a directory.
WRITERS = [
    (["simulate", "dc_motor", "--stop", "0.01"], "--out", "file"),
    (["simulate", "dc_motor", "--stop", "0.01"], "--plot", "plot"),
    (["codegen", "dc_motor_speed_pi"], "-o", "dir"),
    (["build", "dc_motor_speed_pi"], "-o", "dir"),
    (["demo", "--quick"], "--out", "dir"),
    (["fmu", "dc_motor"], "-o", "fmu"),
    (["sil", "dc_motor_speed_pi", "--duration", "0.01"], "--report", "dir"),
    (["hil", "dc_motor_speed_pi", "--bus", "virtual"], "--record", "dir"),
    (["hil", "dc_motor_speed_pi", "--bus", "virtual"], "--workdir", "dir"),
    (["arps", "palletizing"], "--stimuli", "json"),
    (["info", "dc_motor"], "--ir", "json"),
    (["arps", "palletizing"], "--plot", "plot"),
    (["plan", "box"], "--plot", "plot"),
    (["gamma", "--poly", "s + 1 + q", "--param", "q=0:1"], "--plot", "plot"),
]
SUFFIX = {"file": ".csv", "plot": ".png", "fmu": ".fmu", "json": ".json", "dir": ""}


@pytest.mark.parametrize("argv, option, kind", WRITERS, ids=lambda v: str(v))
def test_every_output_option_refuses_unusable_paths_in_one_line(argv, option, kind, files):
    suffix = SUFFIX[kind]
    wrong_kind = files["file"] if kind == "dir" else files["dir"]
    expect = "is a file, a directory is expected" if kind == "dir" else "is a directory"
    run = run_mbd(*argv, option, str(wrong_kind))
    assert_one_line_error(run, option, str(wrong_kind), expect)
    under_a_file = files["file"] / f"x{suffix}"  # a file where a parent directory must be
    run = run_mbd(*argv, option, str(under_a_file))
    assert_one_line_error(run, option, "is a file, not a directory")


@pytest.mark.parametrize("argv, option, kind", WRITERS, ids=lambda v: str(v))
def test_every_output_option_refuses_an_unwritable_place(argv, option, kind, unwritable):
    target = unwritable / "mbd-test" / f"x{SUFFIX[kind]}"
    run = run_mbd(*argv, option, str(target))
    assert_one_line_error(run, option, "cannot write in directory", "choose a writable")


def test_missing_parent_directories_are_created(files):
    out = files["tmp"] / "new" / "deeper" / "run.csv"
    run = run_mbd("simulate", "dc_motor", "--stop", "0.005", "--out", str(out))
    assert run.status == 0, run.err
    assert out.read_text().startswith("time,")


@pytest.mark.parametrize(
    "argv, option",
    [
        (["simulate", "dc_motor", "--stop", "0.01", "--plot"], "--plot"),
        (["plan", "box", "--plot"], "--plot"),
        (["arps", "palletizing", "--plot"], "--plot"),
        (["gamma", "--poly", "s + 1 + q", "--param", "q=0:1", "--plot"], "--plot"),
    ],
)
def test_a_plot_suffix_matplotlib_cannot_write_is_refused(argv, option, files):
    run = run_mbd(*argv, str(files["tmp"] / "x.txt"))
    assert_one_line_error(run, option, "suffix '.txt'", "use one of")


def test_an_fmu_needs_the_fmu_suffix(files):
    run = run_mbd("fmu", "dc_motor", "-o", str(files["tmp"] / "motor.zip"))
    assert_one_line_error(run, "-o", "suffix '.zip'", ".fmu")


# ------------------------------------------------------------------ input files
def test_model_files_that_are_not_a_system_json(files):
    tmp = files["tmp"]
    (tmp / "list.json").write_text("[1, 2]\n")
    (tmp / "broken.json").write_text('{"ir_version": 1, "name": "x"')
    (tmp / "partial.json").write_text('{"ir_version": 1, "name": "x"}')
    (tmp / "latin1.json").write_bytes(b'{"name": "Motor\xfc"}')
    cases = {
        "list.json": "is not a System JSON",
        "broken.json": "is not valid JSON",
        "partial.json": "is not a valid System JSON (KeyError",
        "latin1.json": "not UTF-8 text (byte 0xfc on line 1)",
        "absent.json": "no such file",
    }
    for name, text in cases.items():
        run = run_mbd("codegen", str(tmp / name), "-o", str(tmp / "out"))
        assert_one_line_error(run, name, text)
    assert not (tmp / "out").exists()


def test_an_output_directory_is_not_created_for_a_run_refused_later(files):
    out = files["tmp"] / "code" / "deeper"
    run = run_mbd("codegen", "dc_motor", "-o", str(out))  # a plant: nothing to generate
    assert_one_line_error(run, "has no discrete partition")
    assert not (files["tmp"] / "code").exists()


def test_non_utf8_scenario_and_arps_program(files):
    run = run_mbd("sil", "dc_motor_speed_pi", "--scenario", str(files["latin1"]))
    assert_one_line_error(run, "latin1.txt", "not UTF-8 text (byte 0xfc on line 1)")
    run = run_mbd("arps", str(files["latin1"]))
    assert_one_line_error(run, "ARPS program", "latin1.txt", "not UTF-8")


def test_a_device_that_never_ends_is_not_read_whole(monkeypatch, files):
    import mbd.user_paths as up

    monkeypatch.setattr(up, "TEXT_LIMIT", 1 << 16)
    run = run_mbd("sil", "dc_motor_speed_pi", "--scenario", "/dev/zero")
    assert_one_line_error(run, "/dev/zero", "longer than the 65536 bytes")


@pytest.mark.parametrize(
    "toml, key",
    [
        ('duration = 1\nrecording = "inputs.csv"\n', "'recording'"),
        ("duration = 1\n[tolerance]\nsignals = 5\n", "'signals'"),
        ("duration = 1\nstimulus = [1, 2]\n", "'stimulus'"),
        ("duration = 1\n[[stimulus]]\nsignal = 'w_ref'\ntype = [1]\n", "'type'"),
        ("duration = 1\nparameters = 3\n", "'parameters'"),
    ],
)
def test_wrong_toml_value_types_name_file_line_and_key(files, toml, key):
    scenario = files["tmp"] / "s.toml"
    scenario.write_text(toml)
    run = run_mbd("sil", "dc_motor_speed_pi", "--scenario", str(scenario))
    assert_one_line_error(run, f"{scenario}:", key)


def test_ragged_and_non_finite_csv_recordings(files):
    tmp = files["tmp"]
    scenario = tmp / "s.toml"
    for csv_text, what in [
        ("time,w_ref\n0,1\n0.5\n", "line 3 has 1 fields, the header has 2"),
        ("time,w_ref\n0,1\n0.5,nan\n", "line 3 holds a non-finite value"),
        ("time,w_ref\n0,1\n0.5,2,3\n", "line 3 has 3 fields"),
        ("time,w_ref\n1,1\n0.5,2\n", "time (first column) decreases"),
    ]:
        (tmp / "rec.csv").write_text(csv_text)
        scenario.write_text(
            "duration = 0.5\n[[stimulus]]\nsignal = 'w_ref'\ntype = 'csv'\nfile = 'rec.csv'\n"
        )
        run = run_mbd("sil", "dc_motor_speed_pi", "--scenario", str(scenario))
        assert_one_line_error(run, "rec.csv", what, "'file'")


def test_hil_names_a_missing_plant_fmu(files):
    run = run_mbd("hil", "dc_motor_speed_pi", "--bus", "virtual", "--fmu", "nosuch.fmu")
    assert_one_line_error(run, "--fmu 'nosuch.fmu'", "no such file")


def test_build_names_a_missing_or_wrong_dbc(files):
    out = files["tmp"] / "build"
    for dbc, text in [("nosuch.dbc", "no such file"), (str(files["dir"]), "is a directory")]:
        run = run_mbd("build", "dc_motor_speed_pi", "-o", str(out), "--dbc", dbc)
        assert_one_line_error(run, "--dbc", text)


@pytest.mark.parametrize(
    "argv, option",
    [
        (["plan", "box", "--seed", "-1"], "--seed"),
        (["hil", "dc_motor_speed_pi", "--seed", "-1"], "--seed"),
        (["simulate", "dc_motor", "--stop", "nan"], "--stop"),
        (["simulate", "dc_motor", "--stop", "1", "--dt", "-1"], "--dt"),
        (["arps", "palletizing", "--ts", "0"], "--ts"),
        (["sil", "dc_motor_speed_pi", "--duration", "inf"], "--duration"),
        (["fmu", "dc_motor", "--step", "nan"], "--step"),
        (["gamma", "--poly", "s+q", "--param", "q=1:2", "--radius", "inf"], "--radius"),
        (["gamma", "--poly", "s+q", "--param", "q=1:2", "--sigma", "nan"], "--sigma"),
        (["hil", "dc_motor_speed_pi", "--priority", "500"], "--priority"),
        (["hil", "dc_motor_speed_pi", "--cpu", "-1"], "--cpu"),
    ],
)
def test_numbers_out_of_their_domain_are_usage_errors(argv, option):
    assert_one_line_error(run_mbd(*argv), option, f"see `mbd {argv[0]} --help`", status=2)


@pytest.mark.parametrize(
    "argv, text",
    [
        (["--period", "inf"], "--period 'inf': must be between 1e-06 s and 3600 s"),
        (["--period", "nan"], "--period 'nan': must be between"),
        (["--period", "1e-10"], "--period '1e-10': must be between"),  # 0 ns: issue 15, 2
        (["--sensor-noise", "*=nan"], "--sensor-noise *: 'nan' is not a finite number"),
        (["--sensor-quantum", "w=-1"], "--sensor-quantum w: '-1' must be >= 0"),
        (["--actuator-limit", "u=-inf:1"], "--actuator-limit u: '-inf' is not a finite number"),
        (["--actuator-limit", "u=1:-1"], "--actuator-limit u=1:-1: needs LO < HI"),
    ],
)
def test_hil_numbers_are_finite_and_in_range(argv, text, tmp_path):
    run = run_mbd("hil", "dc_motor_speed_pi", "--bus", "virtual", "--workdir", str(tmp_path), *argv)
    assert_one_line_error(run, text)
    assert not any(tmp_path.iterdir())  # refused before the session was built


def test_gamma_hyperbola_and_sweep_bounds_are_finite():
    run = run_mbd("gamma", "--poly", "s+q", "--param", "q=1:2", "--hyperbola", "nan,0.5")
    assert_one_line_error(run, "--hyperbola 'nan,0.5': expected two finite numbers")
    # both ends finite, their difference not: linspace would sweep nan
    run = run_mbd("sil", "dc_motor_speed_pi", "--sweep", "pi_k=-1e308:1e308:3")
    assert_one_line_error(run, "--sweep: sweep 'pi_k=-1e308:1e308:3'", "HI - LO must be finite")


def test_scheduler_without_dask_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed
    run = run_mbd(
        "sil", "dc_motor_speed_pi", "--sweep", "pi_k=0.5:1:3", "--scheduler", "tcp://h:8786"
    )
    assert_one_line_error(
        run, "--scheduler: Dask scheduler tcp://h:8786", "not installed", "pip install"
    )
    run = run_mbd("sil", "dc_motor_speed_pi", "--scheduler", "tcp://h:8786")
    assert_one_line_error(run, "--scheduler is for --sweep")


# ------------------------------------------------------------------ the mechanism itself
def test_an_unexpected_exception_is_an_internal_error_and_debug_shows_it(monkeypatch):
    import mbd.cli as cli

    def broken(args):
        raise TypeError("an operand of the wrong type")

    monkeypatch.setattr(cli, "_cmd_models", broken)
    run = run_mbd("models")
    line = assert_one_line_error(run, "internal error (TypeError", status=INTERNAL_ERROR)
    assert "this is a bug in mbd" in line and "--debug" in line
    with pytest.raises(TypeError, match="wrong type"):
        run_mbd("--debug", "models")
    with pytest.raises(TypeError, match="wrong type"):
        run_mbd("models", "--debug")


def test_usage_errors_are_one_line_with_the_way_to_help():
    run = run_mbd("codegen")
    assert_one_line_error(run, "required: model, -o/--out", "see `mbd codegen --help`", status=2)
    assert "usage:" not in run.err
    run = run_mbd("simulate", "dc_motor", "--stop", "1", "--method", "euler")
    assert_one_line_error(run, "invalid choice: 'euler'", status=2)


def test_debug_prints_the_traceback_of_an_input_error_through_the_script():
    proc = mbd_process("--debug", "simulate", "dc_motor", "--stop", "1", "--set", "nope=1")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and b"Traceback" in err and b"no parameter 'nope'" in err


def test_a_closed_pipe_stops_the_listing_quietly():
    proc = mbd_process("models")
    proc.stdout.close()  # the reader went away before the first line (`| head -0`)
    err = proc.stderr.read()
    proc.wait(timeout=120)
    assert b"Traceback" not in err and b"BrokenPipe" not in err, err
    assert proc.returncode in (0, 141)


@pytest.mark.parametrize("buffered", [True, False], ids=["buffered", "unbuffered"])
def test_a_reader_gone_before_the_output_is_status_141_and_no_message(buffered):
    """`mbd gamma ... | head -0`: block-buffered stdout (a pipe, no PYTHONUNBUFFERED) meets
    the closed pipe only at exit, where Python reports an ignored exception and 120."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    if not buffered:
        env["PYTHONUNBUFFERED"] = "1"
    read_end, write_end = os.pipe()
    os.close(read_end)  # no reader at all: every write fails with EPIPE
    cmd = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "mbd.cli"]
    argv = ["gamma", "--poly", "s^2 + q*s + 1", "--param", "q=1:2"]
    proc = subprocess.run(
        cmd + argv, stdout=write_end, stderr=subprocess.PIPE, env=env, timeout=120
    )
    os.close(write_end)
    assert proc.returncode == 141 and proc.stderr == b"", proc.stderr


def test_the_command_line_loads_no_numerics_before_main():
    """A Ctrl-C in the second CasADi and NumPy take to load reaches main() as an
    interrupt (one line, 130), not a traceback from the import of the script."""
    code = "import sys, mbd.cli; print(sorted({'casadi', 'numpy', 'sympy'} & set(sys.modules)))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert proc.stdout.strip() == b"[]", proc.stdout


def test_file_names_that_are_not_utf8_are_printed_not_crashed_on(tmp_path):
    name = os.fsencode(tmp_path) + b"/run\xff.csv"  # argv bytes a shell passes through
    cmd = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "mbd.cli"]
    proc = subprocess.run(
        [*map(os.fsencode, cmd), b"simulate", b"dc_motor", b"--stop", b"0.005", b"--out", name],
        capture_output=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert os.path.exists(name) and b"run\\udcff.csv" in proc.stdout  # backslashreplace


# ------------------------------------------------------------------ Ctrl-C
@pytest.mark.slow
@pytest.mark.parametrize(
    "sig, status, word",
    [(signal.SIGINT, 130, b"interrupted"), (signal.SIGTERM, 143, b"terminated")],
)
def test_ctrl_c_or_kill_stops_a_long_simulation_and_keeps_the_rows(tmp_path, sig, status, word):
    out = tmp_path / "long.csv"
    proc = mbd_process("simulate", "dc_motor", "--stop", "1e5", "--out", str(out))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not out.exists() or out.stat().st_size < 200_000):
        time.sleep(0.2)  # until blocks of rows have reached the file
    proc.send_signal(sig)
    stdout, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    assert b"Traceback" not in err and err.strip().endswith(b"mbd simulate: " + word)
    assert b"keeps the rows computed until then" in stdout
    rows = out.read_text().splitlines()
    assert rows[0].startswith("time,") and rows[1].startswith("s,")
    times = [float(r.split(",")[0]) for r in rows[2:]]
    assert len(times) > 1000 and times == [k * 0.001 for k in range(len(times))]


def _loaded(pid: int, library: str) -> bool:
    """Whether process ``pid`` has mapped a shared object whose path holds ``library``."""
    try:
        return library in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize(
    "sig, status, word",
    [(signal.SIGINT, 130, b"interrupted"), (signal.SIGTERM, 143, b"terminated")],
)
def test_ctrl_c_or_kill_stops_gamma_in_one_line(sig, status, word):
    """A certified margin of four parameters takes seconds of branch and bound; the signal
    comes once the command is past Python's own start-up (CasADi mapped), wherever it then
    is: loading the analysis or working."""
    proc = mbd_process(
        "gamma",
        "--poly",
        "s^4 + a*s^3 + b*s^2 + c*s + d",
        *("--param", "a=1:2", "--param", "b=1:2", "--param", "c=0.1:1", "--param", "d=0.01:0.5"),
        *("--budget", "10000000"),
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not _loaded(proc.pid, "casadi"):
        time.sleep(0.05)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == status, (out, err)
    assert b"Traceback" not in err and err.count(b"\n") == 1, err
    assert err.startswith(b"mbd") and err.strip().endswith(word), err


def test_a_ctrl_c_that_lands_in_a_weakref_callback_is_not_lost(monkeypatch):
    """Python drops a KeyboardInterrupt raised inside a garbage-collector callback ("Exception
    ignored"); the command still stops, without that traceback."""
    import weakref

    import mbd.cli as cli

    class Thing:
        pass

    def pressed_during_cleanup(ref):
        raise KeyboardInterrupt

    def work(args):
        thing = Thing()
        ref = weakref.ref(thing, pressed_during_cleanup)  # noqa: F841 - kept for its callback
        del thing  # the callback runs now, and its KeyboardInterrupt is "ignored"
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            time.sleep(0.01)
        return 0

    monkeypatch.setattr(cli, "_cmd_models", work)
    run = run_mbd("models")
    assert run.status == 130 and "Exception ignored" not in run.err, run.err
    assert run.err.strip() == "mbd models: interrupted"


@pytest.mark.slow
def test_a_malformed_scheduler_address_is_named(tmp_path):
    run = run_mbd(
        "sil", "dc_motor_speed_pi", "--sweep", "pi_k=0.5:1:2", "--duration", "0.01",
        "--scheduler", "not-an-address", "--report", str(tmp_path / "r"),
    )  # fmt: skip
    assert_one_line_error(run, "--scheduler: Dask scheduler not-an-address: cannot reach it")


def test_gamma_names_a_malformed_scheduler_address():
    run = run_mbd(
        "gamma", "--poly", "s + 1 + q", "--param", "q=0:1", "--method", "grid",
        "--scheduler", "not-an-address",
    )  # fmt: skip
    assert_one_line_error(run, "--scheduler: Dask scheduler not-an-address: cannot reach it")


def test_a_ctrl_c_turned_into_an_extensions_system_error_is_an_interrupt(monkeypatch):
    """A KeyboardInterrupt raised in a Python callback of a C extension (CasADi's
    ``DM.__array__``) comes back as a SystemError caused by it: still Ctrl-C, not a bug."""
    import mbd.cli as cli

    def work(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("<function DM.__array__> returned a result with an error") from exc

    monkeypatch.setattr(cli, "_cmd_models", work)
    run = run_mbd("models")
    assert run.status == 130 and run.err.strip() == "mbd models: interrupted", run.err
