"""``mbd build MODEL -o DIR [--dbc FILE]``: the POSIX real-time executable of a controller.

``MODEL`` is a library model name (``mbd models``) or a System JSON file.  The command
writes the tree of :mod:`mbd.targets.posix.build`, prints the executable, the DBC and its
frames, and the controller's static and work memory in bytes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register"]


def _cmd_build(args: argparse.Namespace) -> int:
    from mbd.catalog import load_command_model
    from mbd.targets.posix.build import build
    from mbd.user_paths import input_file, output_dir

    system, params = load_command_model(args)  # a Modelica class: before flattening
    system = system.with_parameters(**params)
    if args.dbc:
        input_file(args.dbc, "--dbc")
    output_dir(args.out, "-o")
    result = build(system, args.out, dbc=args.dbc, cc=args.cc, sanitize=args.sanitize)
    lay = result.layout
    print(f"{result.name}: built {result.executable}")
    print(
        f"bus: {result.dbc} ({'given' if args.dbc else 'generated'}), "
        f"{len(lay.rx)} sensor frames, {len(lay.tx)} command frames"
        + (", CAN FD" if lay.fd else "")
    )
    for f in (*lay.rx, *lay.tx):
        names = ", ".join(s.name for s in f.signals)
        print(f"  0x{f.frame_id:03x} {f.name} ({f.length} B): {names}")
    mem = result.memory
    print(
        f"memory: controller static {result.model_bytes} B per instance (parameters "
        f"{mem.get('params_bytes', '?')} B, states {mem.get('states_bytes', '?')} B, "
        f"guard {mem.get('guard_bytes', '?')} B, work {mem.get('work_bytes', '?')} B); "
        "runtime static "
        f"{result.info['runtime_static_bytes']} B"
    )
    if result.a2l:
        print(f"a2l: {result.a2l} (ASAM MCD-2 MC, addresses from the executable)")
    print(f"run: {result.executable} --help")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``mbd build`` to the command line."""
    from mbd.arguments import add_force_option, add_modelica_path

    p = subparsers.add_parser(
        "build",
        help="build the POSIX real-time executable DIR/<model>_rt of a model's controller",
        description="Generate the controller, its DBC (or check yours), the cantools frame "
        "packing and the runtime glue, and compile DIR/<model>_rt.",
    )
    p.add_argument("model", help="library model name, Modelica class or System JSON file")
    add_modelica_path(p)
    p.add_argument("-o", "--out", type=Path, required=True, help="output directory")
    p.add_argument("--dbc", type=Path, help="use this DBC instead of generating one")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="parameter value")
    add_force_option(p)
    p.add_argument("--cc", help="C compiler (default $CC, else cc)")
    p.add_argument("--sanitize", action="store_true", help="build with AddressSanitizer and UBSan")
    p.set_defaults(func=_cmd_build)
