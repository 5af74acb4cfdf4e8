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


def _cmd_info(args: argparse.Namespace) -> int:
    from mbd.catalog import load

    sys_ = load(args.model)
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
    from mbd.catalog import load

    sys_ = load(args.model)
    params = parse_assignments(args.set)
    res = sys_.simulate(args.stop, dt=args.dt, params=params, method=args.method)
    if args.events:
        for event in res.events:
            print(event.line())
        if not res.events:
            print(f"{sys_.name}: no events up to t = {res.t[-1]:g} s")
    if args.out:
        print(f"wrote {res.to_csv(args.out)}")
    if args.plot:
        print(f"wrote {res.plot(args.plot)}")
    if not (args.out or args.plot):
        for name in sys_.output_names:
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
    p = sub.add_parser("info", help="show a model's variables, parameters and equations")
    p.add_argument("model")
    p.add_argument("--equations", action="store_true", help="print the equations")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("simulate", help="simulate a library model (MIL)")
    p.add_argument("model")
    p.add_argument("--stop", type=float, required=True, help="stop time [s]")
    p.add_argument("--dt", type=float, default=None, help="step [s] (default 1 ms or Ts)")
    p.add_argument(
        "--method",
        choices=["rk4", "cvodes", "dop853", "rk45", "radau", "bdf", "lsoda"],
        default="rk4",
        help="integrator (a model with events: a SciPy solver; rk4 means dop853 there)",
    )
    p.add_argument("--events", action="store_true", help="print the event log")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="parameter value")
    p.add_argument("--out", type=Path, help="write the result as CSV")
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
