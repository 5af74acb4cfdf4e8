"""``mbd demo [--out DIR] [--quick] [--case scara|bus]``: the whole toolchain, one command."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

__all__ = ["register", "run_demo"]


def run_demo(out: Path, case: str = "scara", quick: bool = False) -> tuple[bool, Path, float]:
    """Run the demo; returns (complete, report path, total seconds).

    Ctrl-C stops the pipeline; the report of what was done is still written, then the
    KeyboardInterrupt goes on to the caller (``mbd demo`` exits 130).
    """
    from mbd.demo.report import write_report
    from mbd.demo.steps import Pipeline

    if case == "scara":
        from mbd.demo.scara import ScaraCase as Case
    else:
        from mbd.demo.bus import BusCase as Case
    t0 = time.perf_counter()
    demo = Case(out, quick)
    pipeline = Pipeline(out, demo.steps())
    ok = pipeline.run()
    index = write_report(pipeline, demo.title, quick)
    if any(r.status == "interrupted" for r in pipeline.records):
        print(f"report of the steps done: {index}")
        raise KeyboardInterrupt
    return ok, index, time.perf_counter() - t0


def _cmd_demo(args: argparse.Namespace) -> int:
    from mbd.user_paths import output_dir

    ok, index, seconds = run_demo(output_dir(args.out, "--out"), args.case, args.quick)
    print(f"report: {index}")
    print(f"mbd demo {'completed' if ok else 'STOPPED EARLY'} in {seconds:.1f} s")
    return 0 if ok else 1


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="run the whole pipeline on an example and write an HTML report",
        description="Model, plan, generated C and POSIX target, FMU, SIL, HIL over the bus "
        "this machine offers, and robust Gamma-stability, ending in DIR/index.html.",
    )
    p.add_argument("--out", type=Path, default=Path("demo-out"), help="output directory")
    p.add_argument("--quick", action="store_true", help="shorter runs (for tests)")
    p.add_argument("--case", choices=["scara", "bus"], default="scara")
    p.set_defaults(func=_cmd_demo)
