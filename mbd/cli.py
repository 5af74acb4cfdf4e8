"""The ``mbd`` command line: one sub-command per pipeline stage.

Core commands (``models``, ``info``, ``simulate``) live here; each stage contributes its
own commands through a module with ``register(subparsers)`` listed in
:data:`COMMAND_MODULES`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from mbd import __version__
from mbd.system import ModelError

__all__ = ["main", "parse_assignments"]

COMMAND_MODULES: list[str] = [
    "mbd.codegen.cli",
    "mbd.codegen.fmu.cli",
    "mbd.targets.posix.cli",
    "mbd.sil.cli",
    "mbd.demo.cli",
    "mbd.analysis.gamma_cli",
    "mbd.hil.cli",
    "mbd.planning.cli",
    "mbd.models.modelica.cli",
]


class UsageError(ModelError):
    """A command-line argument that cannot be used as given."""


def parse_assignments(items: list[str] | None, what: str = "--set") -> dict[str, float]:
    """Parse ``NAME=VALUE`` pairs into a dict of floats, naming the bad one on error.

    ``VALUE`` is a number or a constant expression (``2*pi``, ``1/3``, ``sqrt(2)``) read
    by :func:`mbd.expressions.parse_number`, never by Python.
    """
    from mbd.expressions import ExpressionError, parse_number

    out: dict[str, float] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UsageError(f"{what} {item!r}: expected NAME=VALUE")
        try:
            out[name.strip()] = parse_number(value)
        except ExpressionError as exc:
            raise UsageError(f"{what} {name.strip()}: {exc}") from None
    return out


def _cmd_models(args: argparse.Namespace) -> int:
    from mbd.catalog import CATALOG

    width = max((len(n) for n in CATALOG), default=0)
    for name in sorted(CATALOG):
        print(f"{name:<{width}}  {CATALOG[name].summary}")
    return 0


def _fmt_range(lo, hi) -> str:
    if lo is None and hi is None:
        return ""
    return f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"


def _load(args: argparse.Namespace):
    from mbd.catalog import load

    if getattr(args, "modelica_path", None):
        return load(args.model, modelica_path=args.modelica_path)
    return load(args.model)


def _cmd_info(args: argparse.Namespace) -> int:
    sys_ = _load(args)
    print(f"{sys_.name}: {sys_.description}")
    print(f"hash {sys_.hash[:16]}")

    def table(title, rows):
        print(f"\n{title} ({len(rows)})")
        for r in rows:
            print("  " + "  ".join(r))

    def sig_rows(sigs, start=True):
        return [
            [f"{s.name:<14}", f"[{s.unit}]".ljust(10)]
            + ([f"start={s.start:g}"] if start else [])
            + [_fmt_range(s.min, s.max), s.description]
            for s in sigs
        ]

    table("states", sig_rows(sys_.states))
    if sys_.discrete:
        d = sys_.discrete
        table(f"discrete states (Ts = {d.Ts:g} s)", sig_rows(d.states))
    table("inputs", sig_rows(sys_.inputs, start=False))
    table("outputs", sig_rows(sys_.outputs, start=False))
    table(
        "parameters",
        [
            [
                f"{p.name:<14}",
                f"{p.value:<12g}",
                f"[{p.unit}]".ljust(10),
                _fmt_range(p.min, p.max) + (" uncertain" if p.uncertain else ""),
                "" if p.tunable else "constant",
                p.description,
            ]
            for p in sys_.parameters
        ],
    )
    eqs = sys_.metadata.equations
    counts = sys_.metadata.equation_counts
    if counts:
        print("\nequations: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    if args.equations:
        for section, lines in eqs.items():
            print(f"\n{section}:")
            for line in lines:
                print(f"  {line}")
        if not eqs:
            print("\n(this model carries no printable equations)")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from mbd.simulation import simulate

    sys_ = _load(args)
    params = parse_assignments(args.set)
    stop, options = args.stop, {"dt": args.dt, "method": args.method or "rk4"}
    if "modelica" in sys_.metadata:  # the class's experiment annotation gives the defaults
        from mbd.models.modelica.importer import experiment_settings

        stop, options = experiment_settings(sys_, args.stop, args.dt, args.method)
    if stop is None:
        raise UsageError(f"model '{args.model}' has no default stop time; give --stop")
    res = simulate(sys_, stop, params=params, **options)
    if args.events:
        for event in res.events:
            print(event.line())
        if not res.events:
            print(f"{sys_.name}: no events up to t = {res.t[-1]:g} s")
    outputs = list(sys_.output_names)
    if "modelica" in sys_.metadata:  # every variable under its Modelica name
        from mbd.models.modelica.importer import modelica_result

        res = modelica_result(sys_, res, args.variables)
        paths = sys_.metadata.get("paths", {})
        outputs = [paths.get(n, n) for n in outputs if paths.get(n, n) in res.signals]
        outputs = outputs or list(res.signals)[:8]
    elif args.variables:
        raise UsageError("--variables chooses the variables of a Modelica class only")
    if args.out and args.out.suffix.lower() == ".mf4":
        from mbd.mdf_export import write_mf4

        print(f"wrote {write_mf4(res, args.out)}")
    elif args.out:
        print(f"wrote {res.to_csv(args.out)}")
    if args.plot:
        print(f"wrote {res.plot(args.plot)}")
    if not (args.out or args.plot):
        for name in outputs:
            print(f"{name} = {res[name][-1]:.6g} at t = {res.t[-1]:g} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mbd",
        description="Model-based design for robot and vehicle control: models, generated "
        "C99, FMUs, SIL, CAN HIL and robust Gamma-stability sweeps.",
    )
    parser.add_argument("--version", action="version", version=f"mbd {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("models", help="list the library models")
    p.set_defaults(func=_cmd_models)
    from mbd.models.modelica.cli import add_modelica_path

    p = sub.add_parser("info", help="show a model's variables, parameters and equations")
    p.add_argument("model", help="library model, or Modelica class (Package.Class, File.mo:Class)")
    p.add_argument("--equations", action="store_true", help="print the equations")
    add_modelica_path(p)
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("simulate", help="simulate a library model or a Modelica class (MIL)")
    p.add_argument("model", help="library model, or Modelica class (Package.Class, File.mo:Class)")
    p.add_argument(
        "--stop", type=float, help="stop time [s] (a Modelica class: its experiment StopTime)"
    )
    p.add_argument(
        "--dt", type=float, default=None, help="step [s] (default 1 ms, Ts, or the Interval)"
    )
    p.add_argument(
        "--method",
        choices=["rk4", "cvodes", "dop853", "rk45", "radau", "bdf", "lsoda"],
        default=None,
        help="integrator (default rk4; a model with events: a SciPy solver, rk4 means dop853 "
        "there; a Modelica class: cvodes at its Tolerance)",
    )
    p.add_argument("--events", action="store_true", help="print the event log")
    p.add_argument(
        "--variables",
        action="append",
        metavar="PATTERN",
        help="Modelica class: write only the variables matching PATTERN (repeatable)",
    )
    add_modelica_path(p)
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="parameter value")
    p.add_argument("--out", type=Path, help="write the result as CSV, or MF4 when it ends in .mf4")
    p.add_argument("--plot", type=Path, help="write a PNG plot")
    p.set_defaults(func=_cmd_simulate)
    for module in COMMAND_MODULES:
        importlib.import_module(module).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except ModelError as exc:
        print(f"mbd {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"mbd {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
