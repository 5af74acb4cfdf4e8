"""One error family (issue 16): every exception class of mbd derives from
:class:`mbd.errors.MbdError`; a bad value is also a :class:`ValueError`, a missing thing a
:class:`LookupError`, and an operation that failed on a valid input neither.  The
classification is checked by what real calls raise, and the command line prints one line
for each kind, with the option that gave the value, and the traceback only with --debug.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest
from cli_support import assert_one_line_error, run_mbd

import mbd
import mbd.cli
from mbd.errors import MbdError, ModelError


def _exception_classes() -> dict[str, type[BaseException]]:
    """Every exception class defined in a module of mbd, by qualified name (the modules
    imported, so a class made by a factory or aliased is seen as Python sees it)."""
    found: dict[str, type[BaseException]] = {}
    for info in pkgutil.walk_packages(mbd.__path__, "mbd."):
        if info.name.endswith("__main__"):  # runs the command line on import
            continue
        module = importlib.import_module(info.name)  # an import error fails the test
        for obj in vars(module).values():
            if (
                inspect.isclass(obj)
                and issubclass(obj, BaseException)
                and obj.__module__ == info.name
            ):
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return found


def test_every_exception_class_of_mbd_derives_from_the_root():
    classes = _exception_classes()
    assert len(classes) > 80, sorted(classes)  # the walk reached the whole package
    interrupts = {n for n, c in classes.items() if issubclass(c, KeyboardInterrupt)}
    # a Ctrl-C and its partial results are interrupts, never errors to print and go on
    assert "mbd.interrupts.Terminated" in interrupts
    assert not any(issubclass(classes[n], MbdError) for n in interrupts)
    outside = [n for n, c in classes.items() if n not in interrupts and not issubclass(c, MbdError)]
    assert not outside, f"exception classes outside the MbdError family: {outside}"


def test_model_errors_are_value_errors():
    assert issubclass(ModelError, MbdError) and issubclass(ModelError, ValueError)


# -- a missing thing is a LookupError --------------------------------------------------


def test_an_unknown_library_model_is_a_lookup_error():
    from mbd.catalog import load

    with pytest.raises(LookupError, match="no library model 'nope'") as err:
        load("nope")
    assert isinstance(err.value, MbdError) and not isinstance(err.value, ValueError)


def test_an_unknown_frame_map_and_partition_are_lookup_errors():
    from mbd.catalog import load
    from mbd.codegen.context import controller_partition
    from mbd.models.robots.transforms import TransformGraph, trans
    from mbd.planning.maps import standard_map

    graph = TransformGraph()
    graph.add("base", "tool", trans(0.1))
    with pytest.raises(LookupError, match="frame 'camera'"):
        graph.transform("base", "camera")
    with pytest.raises(LookupError, match="unknown map 'atlantis'"):
        standard_map("atlantis")
    with pytest.raises(LookupError, match="unknown part 'gearbox'"):
        controller_partition(load("dc_motor_speed_pi"), "gearbox")


def test_an_unknown_bus_is_a_lookup_error_and_the_cli_names_its_option():
    from mbd.hil.bus import parse_bus

    with pytest.raises(LookupError, match="unknown bus 'carrier-pigeon'"):
        parse_bus("carrier-pigeon")
    run = run_mbd("hil", "dc_motor_speed_pi", "--bus", "carrier-pigeon")
    assert_one_line_error(run, "error: --bus: unknown bus 'carrier-pigeon'")


def test_an_unknown_name_in_an_expression_is_a_lookup_error():
    from mbd.expressions import parse

    with pytest.raises(LookupError, match="unknown function 'frobnicate'"):
        parse("frobnicate(1)", names=())


def test_an_unknown_tyre_model_is_a_lookup_error_about_the_model():
    from mbd.models.vehicles.car import car

    with pytest.raises(LookupError, match="tyre 'square'") as err:
        car(tyre="square")
    assert isinstance(err.value, ModelError)  # and a bad value given for the model


def test_a_signal_a_result_does_not_hold_is_a_key_error_of_the_family():
    from mbd.catalog import load
    from mbd.simulation import simulate

    result = simulate(load("dc_motor_speed_pi"), 0.01)
    with pytest.raises(KeyError) as err:  # a mapping's missing key, as Python code expects
        result["plant_v"]
    assert isinstance(err.value, MbdError)
    message = str(err.value)  # the message itself, not KeyError's quoted repr of it
    assert message.startswith("simulation of 'dc_motor_speed_pi' has no signal 'plant_v'; it has:")
    assert "plant_w" in message


# -- a bad value is a ValueError -------------------------------------------------------


def test_a_bad_set_value_is_a_value_error():
    from mbd.arguments import parse_assignments

    with pytest.raises(ValueError, match="expected NAME=VALUE"):
        parse_assignments(["pi_k"])
    with pytest.raises(ValueError, match="pi_k"):
        parse_assignments(["pi_k=1/0"])


def test_an_impossible_parameter_value_is_a_model_error():
    from mbd.models.vehicles.car import car

    with pytest.raises(ModelError, match="speed must be > 0"):
        car(speed=-1.0)


def test_malformed_option_values_are_value_errors_that_name_no_flag():
    from mbd.hil.faults import parse_fault
    from mbd.hil.recording_formats import parse_formats
    from mbd.hil.tuning import parse_tune
    from mbd.sil.sweep import parse_sweep

    for call, text, fragment in (
        (parse_fault, "drop:2", "probability 2.0 is not in [0, 1]"),
        (parse_tune, "Kp", "expected NAME=VALUE@T"),
        (parse_formats, "asc,wav", "wav; choose from"),
        (parse_sweep, "pi_k=1:0:3", "needs N >= 1 and LO <= HI"),
    ):
        with pytest.raises(ValueError) as err:
            call(text)
        message = str(err.value)
        assert isinstance(err.value, MbdError) and fragment in message, message
        assert repr(text) in message and "--" not in message, message  # the thing, no flag


def test_a_session_configuration_that_cannot_run_is_a_value_error(tmp_path):
    from mbd.catalog import load
    from mbd.hil.bus import parse_bus
    from mbd.hil.session import HilConfig, SessionError, run_session

    cfg = HilConfig(bus=parse_bus("virtual"), duration=-1.0, workdir=tmp_path / "never")
    with pytest.raises(ValueError, match="session duration must be > 0 s") as err:
        run_session(load("dc_motor_speed_pi"), cfg)
    assert isinstance(err.value, SessionError) and not (tmp_path / "never").exists()


def test_inconsistent_metadata_is_a_value_error_about_the_model():
    from mbd.metadata import Metadata

    with pytest.raises(ModelError, match="duration"):
        Metadata({"duration": -1.0})


def test_wrong_arguments_of_the_public_analysis_and_robot_functions_are_model_errors():
    """Each message names the polynomial or the box (the user's names), and each class
    is a ValueError of the family: what generic code caught before still catches it."""
    from mbd.analysis import BoxError, ParameterBox, PolynomialError, from_expression
    from mbd.analysis.boundary import boundary_2d, stability_intervals
    from mbd.analysis.certificate import BernsteinFamily, exclude_zero
    from mbd.analysis.kharitonov import coefficient_bounds
    from mbd.analysis.regions import Hurwitz
    from mbd.models.robots.transforms import rodrigues, rotation

    two = from_expression("s^2 + k*s + c", ["k", "c"], name="P_two")
    with pytest.raises(PolynomialError, match=r"P_two: .*exactly one parameter, not 2 \(k, c\)"):
        stability_intervals(two, Hurwitz(), 0.0, 1.0)
    one_box = ParameterBox.from_ranges({"k": (1.0, 2.0)})
    with pytest.raises(BoxError, match=r"box of two parameters, not 1 \(k\)"):
        boundary_2d(from_expression("s + k", ["k"]), Hurwitz(), one_box)
    curved = from_expression("s^2 + sin(k)*s + 1", ["k"], name="P_sin")
    with pytest.raises(PolynomialError, match=r"P_sin: .*affine or multilinear .*\(k\)"):
        coefficient_bounds(curved, one_box)
    with pytest.raises(PolynomialError, match="P_sin: coefficients are not polynomial"):
        exclude_zero(BernsteinFamily(curved), Hurwitz(), [1.0], [2.0])
    with pytest.raises(ModelError, match="rotation axis 'w': use 'x', 'y' or 'z'"):
        rotation("w", 0.1)
    with pytest.raises(ModelError, match="the rotation axis is the zero vector"):
        rodrigues([0.0, 0.0, 0.0], 0.1)


# -- an operation that failed on a valid input is neither ------------------------------


def _neither(exc: BaseException) -> bool:
    return isinstance(exc, MbdError) and not isinstance(exc, (ValueError, LookupError))


def test_no_path_on_a_walled_grid_is_neither_value_nor_lookup_error():
    from mbd.planning.grid import grid_from_text
    from mbd.planning.search import NoPath, forward_search

    grid = grid_from_text("..#..\n..#..\n..#..")
    with pytest.raises(NoPath) as err:
        forward_search(grid, (0, 0), (0, 4), method="bfs")
    assert _neither(err.value)


def test_a_compiler_failure_is_neither_value_nor_lookup_error(tmp_path):
    from mbd.codegen.toolchain.compiler import compile as compile_c

    source = tmp_path / "broken.c"
    source.write_text("int main(void) { return undeclared; }\n")
    with pytest.raises(MbdError, match="undeclared") as err:
        compile_c([source], tmp_path / "broken", kind="executable", cache=False)
    assert _neither(err.value)


def test_an_unwritable_output_path_is_neither_value_nor_lookup_error(tmp_path):
    from mbd.user_paths import output_file

    (tmp_path / "file").write_text("")
    with pytest.raises(MbdError, match="is a file, not a directory") as err:
        output_file(tmp_path / "file" / "out.csv")
    assert _neither(err.value)


# -- the command line: one line per error, the option added, a traceback on --debug ----


def test_cli_prints_one_line_for_a_lookup_error():
    assert_one_line_error(run_mbd("info", "nope"), "no library model 'nope'")


def test_cli_prints_one_line_with_the_option_for_a_value_error():
    run = run_mbd("hil", "dc_motor_speed_pi", "--fault", "drop:2")
    line = assert_one_line_error(run, "--fault: fault 'drop:2'", "not in [0, 1]")
    assert line.startswith("mbd hil: error: --fault: ")


def test_cli_prints_one_line_for_an_operation_that_failed(tmp_path):
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "run.csv"
    run = run_mbd("simulate", "dc_motor_speed_pi", "--stop", "0.01", "--out", str(out))
    assert_one_line_error(run, "is a file, not a directory")


def test_debug_shows_the_error_itself():
    with pytest.raises(LookupError, match="no library model 'nope'"):
        mbd.cli.main(["--debug", "info", "nope"])


def test_the_option_is_given_only_to_the_kinds_asked_for():
    from mbd.dask_client import SchedulerError
    from mbd.errors import from_option

    with pytest.raises(MbdError) as err, from_option("--scheduler", SchedulerError):
        raise ModelError("model 'm': speed must be > 0")
    assert err.value.option is None
    with pytest.raises(SchedulerError) as err, from_option("--scheduler", SchedulerError):
        raise SchedulerError("Dask scheduler tcp://h:1: cannot reach it")
    assert err.value.option == "--scheduler"
