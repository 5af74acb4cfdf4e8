"""``mbd sil``: back-to-back check of generated controller code against the model."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from mbd.system import ModelError

__all__ = ["register"]


def _tolerance(text: str):
    from mbd.sil.scenario import Tolerance

    values = {}
    for part in text.split(","):
        key, sep, val = part.partition("=")
        if not sep or key.strip() not in ("abs", "rel"):
            raise ModelError(f"--tol {text!r}: expected abs=A,rel=R")
        try:
            values[key.strip()] = float(val)
        except ValueError:
            raise ModelError(f"--tol {text!r}: {val!r} is not a number") from None
    return Tolerance(**values)


def _cmd_sil(args: argparse.Namespace) -> int:
    from mbd.catalog import load
    from mbd.sil.native import open_tree
    from mbd.sil.report import write_report
    from mbd.sil.runner import run_sil
    from mbd.sil.scenario import Scenario, load_scenario
    from mbd.sil.sweep import parse_sweep, run_sweep

    system = load(args.model)
    scenario = load_scenario(args.scenario) if args.scenario else Scenario(duration=args.duration)
    if args.tol:
        scenario.tolerance = _tolerance(args.tol)
        scenario.signal_tolerances.clear()
    report_dir = Path(args.report or f"out/sil_{system.name}")
    real = "float" if args.float32 else "double"
    if args.sweep:
        name, values = parse_sweep(args.sweep)
        if args.code:
            gen = open_tree(args.code, system.name)
        else:
            from mbd.codegen import generate

            gen = generate(system, report_dir / "code", part="controller")
        rows = run_sweep(
            system, scenario, gen, name, values, workdir=report_dir, scheduler=args.scheduler
        )
        report_dir.mkdir(parents=True, exist_ok=True)
        (report_dir / "sweep.json").write_text(json.dumps(rows, indent=1) + "\n")
        for r in rows:
            mark = "pass" if r["passed"] else "FAIL " + ",".join(r["failures"])
            print(f"{name} = {r['value']:<12.6g} max rel {r['max_rel_error']:.3e}  {mark}")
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
    p = sub.add_parser("sil", help="check generated controller code against the model (SIL)")
    p.add_argument("model")
    p.add_argument("--scenario", type=Path, help="scenario TOML file")
    p.add_argument(
        "--duration",
        type=float,
        default=10.0,
        help="simulated seconds without a scenario (default 10)",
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
    p.add_argument("--sweep", metavar="NAME=LO:HI:N", help="batch SIL over a parameter")
    p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler for --sweep")
    p.set_defaults(func=_cmd_sil)
