"""``mbd codegen MODEL [--part controller] -o DIR``: write a buildable C99 controller tree.

``MODEL`` is a library model name (``mbd models``) or a System JSON file
(:meth:`mbd.system.System.to_json`), loaded by :func:`mbd.catalog.load_model`;
``--tunable PATTERN`` and ``--constant PATTERN`` choose per parameter whether the code keeps
it by name or folds it (:meth:`~mbd.system.System.with_tunable`).  The command prints the
files, whether the tree was already current, and the controller's static and work memory
in bytes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register"]


def _cmd_codegen(args: argparse.Namespace) -> int:
    from mbd.catalog import load_command_model
    from mbd.codegen import generate
    from mbd.user_paths import output_dir

    system, params = load_command_model(args)  # a Modelica class: before flattening
    system = system.with_parameters(**params)
    if args.tunable or args.constant:
        system = system.with_tunable(args.tunable or (), args.constant or ())
    output_dir(args.out, "-o")
    gen = generate(system, args.out, args.part, real=args.real, force=args.force)
    state = "up to date (input hash matches), nothing written" if gen.skipped else "wrote"
    print(f"{gen.name}: {state} {gen.outdir}/")
    for path in gen.files.values():
        print(f"  {path.name}")
    mem, n = gen.memory, gen.context["n"]
    print(
        f"memory ({mem['target']}): static {mem['instance_bytes']} B per instance "
        f"(parameters {mem['params_bytes']} B, states {mem['states_bytes']} B, "
        f"guard {mem['guard_bytes']} B, work {mem['work_bytes']} B)"
    )
    print(
        f"controller: Ts = {gen.context['Ts']:g} s, {n['inputs']} inputs, {n['outputs']} "
        f"outputs, {n['states']} states, {n['params']} tunable parameters"
    )
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``mbd codegen`` to the ``mbd`` command."""
    from mbd.arguments import add_modelica_path
    from mbd.codegen.context import PARTS

    p = subparsers.add_parser("codegen", help="generate a model's controller as C99")
    p.add_argument("model", help="library model name, Modelica class or a System .json file")
    add_modelica_path(p)
    p.add_argument("--part", choices=PARTS, default="controller", help="what to generate")
    p.add_argument("-o", "--out", type=Path, required=True, help="output directory")
    p.add_argument(
        "--real",
        choices=["double", "float"],
        default="double",
        help="kernel scalar type (default double)",
    )
    p.add_argument(
        "--set", action="append", metavar="NAME=VALUE", help="nominal parameter value (repeatable)"
    )
    for flag, what in (("tunable", "tunable (kept by name)"), ("constant", "constant (folded)")):
        p.add_argument(
            f"--{flag}",
            action="append",
            metavar="PATTERN",
            help=f"declare the parameters matching PATTERN (a name or glob) {what}; repeatable",
        )
    p.add_argument(
        "--force",
        action="store_true",
        help="rewrite even if up to date, and accept --set values outside a parameter's "
        "declared range (with a warning)",
    )
    p.set_defaults(func=_cmd_codegen)
