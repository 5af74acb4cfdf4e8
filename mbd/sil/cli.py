"""``mbd sil``: back-to-back check of generated controller code against the model.

Everything the run needs is checked before code is generated: the scenario, the
tolerance, parameter values (``--set`` and the scenario's ``[parameters]``, against the
model's ranges and requirements), the report directory, the size of both runs and of a
sweep, and that ``--scheduler`` has Dask to talk to.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from mbd.system import ModelError, System

__all__ = ["register"]

#: Sizes held at once by one SIL run, in results of the simulation: the MIL and the SIL
#: run, and the comparison's temporaries.
_RESULTS_PER_RUN = 3


def _tolerance(text: str):
    """``abs=A,rel=R`` (either may be left out): finite, not negative, each key once."""
    from mbd.sil.scenario import Tolerance

    if not text.strip():
        raise ModelError("--tol '': empty; give abs=A,rel=R, e.g. --tol abs=1e-9,rel=1e-6")
    values: dict[str, float] = {}
    for part in text.split(","):
        key, sep, val = part.partition("=")
        key = key.strip()
        if not sep or key not in ("abs", "rel"):
            raise ModelError(f"--tol {text!r}: expected abs=A,rel=R, e.g. abs=1e-9,rel=1e-6")
        if key in values:
            raise ModelError(f"--tol {text!r}: '{key}' is given twice; give it once")
        try:
            value = float(val)
        except ValueError:
            raise ModelError(f"--tol {text!r}: {val.strip()!r} is not a number") from None
        if not (math.isfinite(value) and value >= 0):
            raise ModelError(
                f"--tol {text!r}: {key} = {val.strip()} must be a finite number >= 0 (an "
                "infinite tolerance passes everything, nan or a negative one fails everything)"
            )
        values[key] = value
    return Tolerance(**values)


def _check_size(system: System, scenario) -> None:
    """Refuse a run whose results would not fit in memory, before code is generated (a
    sweep holds one run per worker, and its rows are small)."""
    from mbd.budget import check_memory
    from mbd.simulation import result_size, step_size

    dt, _ = step_size(system, scenario.dt)
    size = result_size(system, scenario.duration, dt)
    what = (
        f"SIL of '{system.name}' over {scenario.duration:g} s at dt = {dt:g} s "
        f"({size.describe()} per run, MIL and SIL compared in memory)"
    )
    check_memory(
        _RESULTS_PER_RUN * size.memory_bytes,
        what,
        "check a shorter --duration (or scenario duration); a long run is better checked "
        "as several scenarios",
    )


def _check_duration(system: System, scenario) -> None:
    """A run shorter than one controller period steps the controller once, at t = 0: SIL
    would compare the initial values only, and a PASS would prove nothing about the code."""
    disc = system.discrete
    if disc is not None and scenario.duration < disc.Ts * (1 - 1e-9):
        raise ModelError(
            f"duration {scenario.duration:g} s is shorter than one controller period of "
            f"'{system.name}' (Ts = {disc.Ts:g} s): only the initial values would be compared; "
            f"give --duration {disc.Ts:g} or more"
        )


def _check_sweep_values(system: System, args, scenario, name: str, values) -> None:
    """Every sweep value through the same checks as --set (impossible: error, out of
    range: error unless --force); a System JSON whose import bound a start to the swept
    parameter is refused (a Modelica class is imported again at every value)."""
    from mbd.arguments import ParameterValueError, warn
    from mbd.catalog import is_modelica_model
    from mbd.sil.sweep import check_start_bindings

    system.parameter(name)  # unknown names raise, listing the parameters
    if not is_modelica_model(args.model):
        check_start_bindings(system, name)
    impossible, outside = [], []
    for v in values:
        bad, off = system.parameter_problems({**scenario.parameters, name: float(v)})
        impossible += bad[:1]
        outside += off[:1]
    if impossible:
        raise ParameterValueError(
            f"--sweep {args.sweep}: {len(impossible)} of {len(values)} values are impossible, e.g. "
            f"{impossible[0]}; sweep a range model '{system.name}' can have"
        )
    if outside and not args.force:
        raise ParameterValueError(
            f"--sweep {args.sweep}: {len(outside)} of {len(values)} values are outside the "
            f"declared range, e.g. {outside[0]}; give --force to sweep them anyway"
        )
    if outside:
        warn(args, f"--sweep: {len(outside)} values outside the declared range (--force)")


def _check_scheduler(args) -> None:
    from mbd.dask_client import require_distributed
    from mbd.errors import from_option

    if not args.scheduler:
        return
    if not args.sweep:
        raise ModelError("--scheduler is for --sweep: a single run does not use Dask")
    with from_option("--scheduler"):
        require_distributed(args.scheduler)


def _cmd_sil(args: argparse.Namespace) -> int:
    from mbd.arguments import parse_assignments
    from mbd.catalog import is_modelica_model, load_command_model
    from mbd.dask_client import SchedulerError
    from mbd.errors import from_option
    from mbd.sil.native import open_tree
    from mbd.sil.report import write_report
    from mbd.sil.runner import run_sil
    from mbd.sil.scenario import Scenario, load_scenario
    from mbd.sil.sweep import ModelicaVariant, SweepInterrupted, parse_sweep, run_sweep
    from mbd.user_paths import output_dir

    _check_scheduler(args)
    if args.scenario:
        scenario = load_scenario(args.scenario)
        if args.duration is not None:
            scenario.duration = args.duration
            scenario.check_recording()
    else:
        scenario = Scenario(duration=10.0 if args.duration is None else args.duration)
    if args.tol is not None:
        scenario.tolerance = _tolerance(args.tol)
        scenario.signal_tolerances.clear()
    # the scenario's values and --set together: a relation may involve both, and a
    # Modelica class takes them before it is flattened
    given = {**scenario.parameters, **parse_assignments(args.set)}
    source = f"{scenario.source} [parameters] and --set" if scenario.parameters else "--set"
    system, scenario.parameters = load_command_model(args, given, source=source)
    if args.sweep:
        with from_option("--sweep"):
            name, values = parse_sweep(args.sweep)
        _check_sweep_values(system, args, scenario, name, values)
    _check_duration(system, scenario)
    _check_size(system, scenario)
    report_dir = output_dir(args.report or f"out/sil_{system.name}", "--report")
    real = "float" if args.float32 else "double"
    if args.sweep:
        if args.code:
            gen = open_tree(args.code, system.name)
        else:
            from mbd.codegen import generate

            gen = generate(system, report_dir / "code", part="controller")
        # a class is imported again at every value, as --set imports it: the starts bound
        # to the swept parameter follow it
        rebuild = (
            ModelicaVariant(args.model, tuple(args.modelica_path), given)
            if is_modelica_model(args.model)
            else None
        )
        interrupted = None
        try:
            with from_option("--scheduler", SchedulerError):
                rows = run_sweep(
                    system,
                    scenario,
                    gen,
                    name,
                    values,
                    workdir=report_dir,
                    scheduler=args.scheduler,
                    progress=True,
                    rebuild=rebuild,
                )
        except SweepInterrupted as stop:
            rows, interrupted = stop.rows, stop
        (report_dir / "sweep.json").write_text(json.dumps(rows, indent=1) + "\n")
        for r in rows:
            mark = "pass" if r["passed"] else "FAIL " + ",".join(r["failures"])
            print(f"{name} = {r['value']:<12.6g} max rel {r['max_rel_error']:.3e}  {mark}")
        if interrupted is not None:
            print(f"sweep interrupted: {len(rows)}/{len(values)} runs kept in {report_dir}")
            raise interrupted
        ok = all(r["passed"] for r in rows)
        print(
            f"sweep: {sum(r['passed'] for r in rows)}/{len(rows)} pass; {report_dir / 'sweep.json'}"
        )
        return 0 if ok else 1
    res = run_sil(
        system,
        scenario,
        code_dir=args.code,
        workdir=report_dir,
        real=real,
        with_coverage=args.coverage,
        engine=args.engine,
    )
    index = write_report(res, report_dir, plots=not args.no_plots)
    bad = res.parameter_failures()
    for p in bad:
        print(f"FAIL  {p.name}  parameter  {p.detail}")
    print(
        f"parameters: {len(res.parameters) - len(bad)}/{len(res.parameters)} values that the "
        "code holds after init() equal the model's (only scenario overrides are set)"
    )
    width = max(len(v.name) for v in res.verdicts)
    for v in res.verdicts:
        print(
            f"{'pass' if v.passed else 'FAIL'}  {v.name:<{width}}  {v.kind:<6}  "
            f"max abs {v.max_abs:.3e}  max rel {v.max_rel:.3e}  at t = {v.worst_time:.4f} s"
        )
    bad_guard = res.guard_failures()
    for g in bad_guard:
        print(f"FAIL  {g.message}")
    if not bad_guard:
        counts = ", ".join(f"{g.name} {g.mil}" for g in res.guard)
        print(f"guard (mbd.guard): the same counts in the model and the code: {counts}")
    for f, c in res.coverage.items():
        print(f"coverage {f}: {c['pct']}% of {c['lines']} lines")
    ratio = res.sil_seconds / max(res.mil_seconds, 1e-12)
    print(
        f"SIL {'PASSED' if res.passed else 'FAILED'} for {system.name}: "
        + (f"parameter(s) {', '.join(p.name for p in bad)} differ from the model; " if bad else "")
        + (f"guard counter(s) {', '.join(g.name for g in bad_guard)} differ; " if bad_guard else "")
        + f"{len(res.verdicts) - len(res.failures())}/{len(res.verdicts)} signals within "
        f"tolerance, max rel error {res.summary()['max_rel_error']:.3e} ({real}); "
        f"SIL/MIL time {ratio:.2f}; report {index}"
    )
    return 0 if res.passed else 1


def register(sub) -> None:
    from mbd.arguments import add_force_option, add_modelica_path, positive_float

    p = sub.add_parser("sil", help="check generated controller code against the model (SIL)")
    p.add_argument("model", help="library model name, Modelica class or System JSON file")
    add_modelica_path(p)
    p.add_argument("--scenario", type=Path, help="scenario TOML file")
    p.add_argument(
        "--duration",
        type=positive_float,
        help="simulated seconds (default: the scenario's, else 10)",
    )
    p.add_argument("--code", type=Path, help="use this generated tree instead of generating")
    p.add_argument("--tol", help="tolerance for every signal, abs=A,rel=R")
    p.add_argument("--report", type=Path, help="report directory (default out/sil_MODEL)")
    p.add_argument("--float32", action="store_true", help="build the kernels with float")
    p.add_argument("--coverage", action="store_true", help="gcov line coverage")
    p.add_argument(
        "--engine",
        choices=["python", "c"],
        default="python",
        help="python: generated controller inside the model's loop (default); "
        "c: the whole loop compiled (fast, double only)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="parameter value for both runs (over the scenario's)",
    )
    add_force_option(p, " (also for --sweep values and the scenario's [parameters])")
    p.add_argument("--sweep", metavar="NAME=LO:HI:N", help="batch SIL over a parameter")
    p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler for --sweep")
    p.set_defaults(func=_cmd_sil)
