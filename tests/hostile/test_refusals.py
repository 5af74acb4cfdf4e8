"""Observations 9, 11, 12 and 13 of the hostile-input issue, through the ``mbd`` command.

9: sizes are estimated before allocation and refused with the number and a way out;
long work can be stopped.  11: ``--tol`` takes only finite, non-negative, single keys.
12: an open-loop recording shorter than the scenario is an error.  13: parameter values
are checked against the model's requirements (impossible: an error) and declared ranges
(outside: an error unless ``--force``, then a warning) in every command that takes them.
Each test here failed before these checks existed (a crash, a run without end, or a
silent wrong answer); the refusals happen before any code is generated or compiled.
"""

from __future__ import annotations

import csv
import re

import pytest
from cli_support import assert_one_line_error, run_mbd

from mbd.budget import memory_budget
from mbd.catalog import load
from mbd.simulation import simulate

pytestmark = pytest.mark.hostile


# ------------------------------------------------------------------ 9: sizes
def test_simulate_refuses_a_result_larger_than_memory_with_the_size_and_a_way_out(tmp_path):
    run = run_mbd("simulate", "dc_motor", "--stop", "1e9")
    line = assert_one_line_error(run, "1e+12 samples x 8 columns", "TiB", "--output-step")
    # the suggested output step fits the budget: 1e12 steps / every <= rows that fit
    step = float(re.search(r"--output-step ([0-9.e+-]+) fits", line).group(1))
    assert (1e9 / step + 1) * 8 * 8 <= memory_budget()
    run = run_mbd("simulate", "dc_motor", "--stop", "1e9", "--out", str(tmp_path / "x.csv"))
    assert_one_line_error(run, "writes about", "free on its file system")
    assert not (tmp_path / "x.csv").exists()


def test_a_model_with_events_is_sized_and_written_whole(tmp_path):
    """The size of an event model's run is checked with a way out; the Python event loop
    has no output step (the compiled engine has), and --out writes the complete result
    (first impact of the ball dropped from 1 m: t = sqrt(2 h / g), free fall)."""
    run = run_mbd("simulate", "bouncing_ball", "--stop", "1e9")
    line = assert_one_line_error(run, "'bouncing_ball' for 1e+09 s", "1e+12 samples")
    assert "shorter time" in line
    run = run_mbd("simulate", "bouncing_ball", "--stop", "1", "--output-step", "0.01",
                  "--engine", "python")  # fmt: skip
    assert_one_line_error(run, "has events", "output step is not supported")
    out = tmp_path / "every_10ms.csv"
    run = run_mbd("simulate", "bouncing_ball", "--stop", "1", "--output-step", "0.01",
                  "--out", str(out))  # fmt: skip
    assert run.status == 0, run.err
    assert len(out.read_text().splitlines()) - 2 == 101
    out = tmp_path / "ball.csv"
    run = run_mbd("simulate", "bouncing_ball", "--stop", "1", "--events", "--out", str(out))
    assert run.status == 0, run.err
    first = float(re.search(r"t = ([0-9.]+) s", run.out).group(1))
    assert first == pytest.approx((2 * 1.0 / 9.81) ** 0.5, rel=1e-6)
    rows = out.read_text().splitlines()
    assert rows[0].startswith("time,h,") and len(rows) - 2 == 1001  # 0..1 s at dt = 1 ms
    assert f"wrote {out} (1001 rows)" in run.out


def test_sil_refuses_a_duration_beyond_memory_before_generating_code(tmp_path):
    report = tmp_path / "sil"
    run = run_mbd("sil", "dc_motor_speed_pi", "--duration", "1e9", "--report", str(report))
    assert_one_line_error(run, "SIL of 'dc_motor_speed_pi' over 1e+09 s", "shorter --duration")
    assert not report.exists()


def test_sil_refuses_a_sweep_of_a_hundred_million_runs_before_allocating_it(tmp_path):
    run = run_mbd("sil", "dc_motor_speed_pi", "--sweep", "pi_k=0.5:1:100000000")
    assert_one_line_error(run, "100000000 values", "more than the 10000", "smaller N")
    run = run_mbd("sil", "dc_motor_speed_pi", "--sweep", "pi_k=0.5:1:10000000000000000000")
    assert_one_line_error(run, "--sweep", "smaller N")


def test_arps_refuses_a_sample_period_whose_trajectory_does_not_fit():
    run = run_mbd("arps", "palletizing", "--ts", "1e-9")
    line = assert_one_line_error(
        run, "Ts = 1e-09 s", "samples of 6 joints", "sample it more coarsely (Ts = "
    )
    # the trajectory lasts 58.1 s (see the shipped program's report): ~5.8e10 samples
    samples = float(re.search(r"\(([0-9.e+]+) samples", line).group(1))
    assert 4e10 < samples < 7e10


def test_a_sweep_interrupted_keeps_the_runs_finished():
    """The sweep's collector gives back the finished rows on Ctrl-C, in value order."""
    from concurrent.futures import Future

    from mbd.sil.sweep import SweepInterrupted, _gather

    futures = [Future() for _ in range(4)]
    for k in (2, 0):
        futures[k].set_result({"value": float(k)})

    def completed(fs):
        yield fs[2]
        yield fs[0]
        raise KeyboardInterrupt  # while waiting for the third

    with pytest.raises(SweepInterrupted) as stop:
        _gather(futures, completed, None, lambda: None)
    assert stop.value.rows == [{"value": 0.0}, {"value": 2.0}]


# ------------------------------------------------------------------ 11: --tol
@pytest.mark.parametrize(
    "tol, text",
    [
        ("abs=inf,rel=inf", "abs = inf must be a finite number >= 0"),
        ("abs=nan", "abs = nan must be a finite number >= 0"),
        ("rel=-1e-9", "rel = -1e-9 must be a finite number >= 0"),
        ("", "empty"),
        ("abs=1e-9,abs=1e-6", "'abs' is given twice"),
        ("abs=1e-9,", "expected abs=A,rel=R"),
        ("abs=one", "'one' is not a number"),
    ],
)
def test_sil_tolerance_that_cannot_fail_or_cannot_pass_is_refused(tol, text, tmp_path):
    run = run_mbd("sil", "dc_motor_speed_pi", f"--tol={tol}", "--report", str(tmp_path / "r"))
    assert_one_line_error(run, "--tol", text)
    assert not (tmp_path / "r").exists()


def test_scenario_tolerances_are_finite_and_not_negative(tmp_path):
    from mbd.sil.scenario import ScenarioError, Tolerance, load_scenario

    for text, key in [("abs = -1e-9", "abs"), ("rel = nan", "rel"), ("abs = inf", "abs")]:
        p = tmp_path / "s.toml"
        p.write_text(f"duration = 1\n[tolerance]\n{text}\n")
        with pytest.raises(ScenarioError, match=f"{p}:3: key '{key}'"):
            load_scenario(p)
    with pytest.raises(ScenarioError, match="finite number >= 0"):
        Tolerance(abs=float("nan"))


# ------------------------------------------------------------------ 12: recordings
def _recording(tmp_path, stop: float, duration: float):
    with (tmp_path / "rec.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", "w_ref", "plant_w"])
        for k in range(int(round(stop / 1e-3)) + 1):
            w.writerow([k * 1e-3, 20.0, 0.0])
    p = tmp_path / "open.toml"
    p.write_text(f'duration = {duration}\nmode = "open-loop"\n[recording]\nfile = "rec.csv"\n')
    return p


def test_a_sil_run_shorter_than_one_controller_period_gives_no_verdict(tmp_path):
    """1e-300 s steps the controller once, at t = 0: it was a PASS on the initial values."""
    run = run_mbd("sil", "dc_motor_speed_pi", "--duration", "1e-300", "--report", str(tmp_path))
    assert_one_line_error(run, "shorter than one controller period", "Ts = 0.001 s")
    assert "PASS" not in run.out and not any(tmp_path.iterdir())


def test_an_open_loop_recording_shorter_than_the_scenario_is_an_error(tmp_path):
    p = _recording(tmp_path, 0.5, 5)
    run = run_mbd("sil", "dc_motor_speed_pi", "--scenario", str(p))
    assert_one_line_error(
        run, f"{p}:4: key 'file'", "covers t = 0 to 0.5 s", "duration = 5 s", "duration = 0.5"
    )


def test_a_longer_duration_given_on_the_command_line_meets_the_same_check(tmp_path):
    p = _recording(tmp_path, 0.5, 0.5)
    run = run_mbd("sil", "dc_motor_speed_pi", "--scenario", str(p), "--duration", "2")
    assert_one_line_error(run, "covers t = 0 to 0.5 s", "duration = 2 s")


@pytest.mark.slow
def test_an_open_loop_recording_that_covers_the_run_is_checked(tmp_path):
    p = _recording(tmp_path, 0.05, 0.05)
    run = run_mbd("sil", "dc_motor_speed_pi", "--scenario", str(p), "--report", str(tmp_path))
    assert run.status == 0, run.err
    assert "SIL PASSED" in run.out


# ------------------------------------------------------------------ 13: parameter values
IMPOSSIBLE = "plant_motor_R >= 0 does not hold with plant_motor_R = -1"
OUTSIDE = "plant_motor_R = 2 is outside its declared range [0.8, 1.3] Ohm"
RELATION = "pi_u_min <= pi_u_max does not hold with pi_u_min = 100, pi_u_max = 24"


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "dc_motor_speed_pi", "--stop", "0.01"],
        ["codegen", "dc_motor_speed_pi", "-o", "{tmp}/code"],
        ["build", "dc_motor_speed_pi", "-o", "{tmp}/build"],
        ["fmu", "dc_motor_speed_pi", "-o", "{tmp}/m.fmu"],
        ["sil", "dc_motor_speed_pi", "--duration", "0.01", "--report", "{tmp}/sil"],
        ["hil", "dc_motor_speed_pi", "--bus", "virtual", "--workdir", "{tmp}/hil"],
    ],
    ids=lambda argv: argv[0],
)
def test_every_command_refuses_impossible_and_out_of_range_values(argv, tmp_path):
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert_one_line_error(run_mbd(*argv, "--set", "plant_motor_R=-1"), "--set", IMPOSSIBLE)
    # impossible also with --force: no physical motor has it
    run = run_mbd(*argv, "--set", "plant_motor_R=-1", "--force")
    assert_one_line_error(run, IMPOSSIBLE)
    assert_one_line_error(run_mbd(*argv, "--set", "pi_u_min=100"), RELATION)
    assert_one_line_error(run_mbd(*argv, "--set", "plant_motor_R=2"), OUTSIDE, "--force")
    assert_one_line_error(run_mbd(*argv, "--set", "pi_k=nan"), "--set pi_k")  # not a number
    assert not any(tmp_path.iterdir())  # refused before anything was written


def test_force_runs_an_out_of_range_value_with_a_warning():
    run = run_mbd(
        "simulate", "dc_motor_speed_pi", "--stop", "0.05", "--set", "plant_motor_R=2", "--force"
    )
    assert run.status == 0, run.err
    assert f"mbd simulate: warning: --set: {OUTSIDE} (accepted with --force)" in run.err
    w = float(next(x for x in run.out.splitlines() if x.startswith("w =")).split()[2])
    ref = simulate(load("dc_motor_speed_pi").with_parameters(plant_motor_R=2.0), 0.05)
    assert w == pytest.approx(ref["w"][-1], rel=1e-5)  # printed with 6 digits


def test_scenario_parameters_and_sweeps_meet_the_same_checks(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("duration = 0.01\n[parameters]\npi_u_max = -30\n")
    run = run_mbd("sil", "dc_motor_speed_pi", "--scenario", str(p))
    assert_one_line_error(run, f"{p} [parameters]", "pi_u_min <= pi_u_max does not hold")
    run = run_mbd("sil", "dc_motor_speed_pi", "--sweep", "plant_motor_R=-1:1:5")
    assert_one_line_error(run, "2 of 5 values are impossible", "plant_motor_R = -1")
    run = run_mbd("sil", "dc_motor_speed_pi", "--sweep", "plant_motor_R=0.5:1:3")
    assert_one_line_error(run, "2 of 3 values are outside the declared range", "--force")


def test_hil_live_tuning_meets_the_same_checks(tmp_path):
    hil = ["hil", "dc_motor_speed_pi", "--bus", "virtual", "--workdir", str(tmp_path)]
    run = run_mbd(*hil, "--tune", "pi_u_min=100@0.5")
    assert_one_line_error(run, "--tune pi_u_min", RELATION)
    # in time order, with the changes before: the upper limit raised first admits the lower
    # one; a bad --sensor-noise after the tuning check stops the run before the session
    later = ("--sensor-noise", "*=nan")
    run = run_mbd(*hil, "--tune", "pi_u_min=28@0.5", "--tune", "pi_u_max=30@0.2", *later)
    assert_one_line_error(run, "--sensor-noise")
    run = run_mbd(*hil, "--tune", "pi_u_min=28@0.2", "--tune", "pi_u_max=30@0.5", *later)
    assert_one_line_error(run, "--tune pi_u_min", "pi_u_min = 28, pi_u_max = 24")
    run = run_mbd(*hil, "--duration", "1", "--tune", "pi_k=0.5@2")
    assert_one_line_error(run, "--tune pi_k=0.5@2", "after the session ends (--duration 1)")
    assert not any(tmp_path.iterdir())


def test_hil_refuses_a_session_larger_than_memory(tmp_path):
    hil = ["hil", "dc_motor_speed_pi", "--bus", "virtual", "--workdir", str(tmp_path)]
    run = run_mbd(*hil, "--duration", "1e9")
    # 1e9 s at the plant's 1 ms step: 1e12 rows, three copies with the SIL comparison
    line = assert_one_line_error(run, "HIL of 'dc_motor_speed_pi' over 1e+09 s", "1e+12 samples")
    assert "shorter --duration" in line
    assert not any(tmp_path.iterdir())
