"""``mbd gamma``: robust Gamma-stability of a polynomial family or a model.

::

    mbd gamma --poly EXPR --param NAME=LO:HI [...] [--hurwitz | --sigma S --zeta Z
              --radius R | --hyperbola SIGMA,ZETA] [--method auto|grid|boundary|kharitonov]
              [--grid N] [--budget CELLS] [--max-degree N] [--json]
              [--plot FILE [--plane A,B] [--slice NAME=VALUE]] [--scheduler ADDR]
    mbd gamma MODEL [--uncertain NAME[=LO:HI] ...] [--set NAME=VALUE ...]
              [--modelica-path DIR] [region and method options]

Region options combine (their intersection); without one, a library model uses its
``metadata.gamma_region`` and an expression the Hurwitz region.  ``--uncertain NAME``
without a range takes the Parameter's min/max; without ``--uncertain`` every parameter
that has both is uncertain.  ``--set`` gives the nominal value of a parameter (a Modelica
class takes it before it is flattened, as every command does).  The box scaling margin is
printed as a bracket ``k_lo <= k* <= k_hi``: ``k_lo`` proved (the certificate is named),
``k_hi`` witnessed by a parameter point whose polynomial has a root outside the region.
Exit status: 0 Gamma-stable on the box (proved), 3 not Gamma-stable (a witness in the box),
4 unknown (no proof and no witness within the budget), 1 an error in the input.
"""

from __future__ import annotations

import argparse
import decimal
import json
import sys
from collections.abc import Mapping
from typing import Any

from mbd.errors import MbdError

__all__ = ["register"]

NOT_STABLE = 3
UNKNOWN = 4


class GammaUsageError(MbdError, ValueError):
    """Options of ``mbd gamma`` that do not fit together."""


def register(subparsers: Any) -> None:
    """Add the ``gamma`` sub-command."""
    from mbd.arguments import add_force_option, add_modelica_path, finite_float

    p = subparsers.add_parser(
        "gamma",
        help="robust Gamma-stability of a polynomial family or a library model",
        description=__doc__.split("::")[0].strip(),
        epilog="The margin is printed as a bracket k_lo <= k* <= k_hi: k_lo proved, k_hi "
        "witnessed by a parameter point with a root outside the region.  Exit status: 0 "
        "proved Gamma-stable on the box, 3 a witness inside the box, 4 unknown, 1 an error "
        "in the input.",
    )
    p.add_argument(
        "model", nargs="?", help="library model (closed loop; see `mbd models`) or System JSON file"
    )
    src = p.add_argument_group("polynomial")
    src.add_argument("--poly", metavar="EXPR", help="characteristic polynomial in s")
    src.add_argument("--tf", metavar="EXPR", help="transfer function in s (its denominator)")
    src.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help="uncertain parameter of --poly/--tf",
    )
    src.add_argument(
        "--uncertain",
        action="append",
        default=[],
        metavar="NAME[=LO:HI]",
        help="uncertain parameter of MODEL (default range: its min/max)",
    )
    src.add_argument(
        "--set", action="append", metavar="NAME=VALUE", help="nominal parameter value of MODEL"
    )
    add_force_option(src)
    add_modelica_path(src)
    src.add_argument(
        "--discrete",
        action="store_true",
        help="the polynomial is in z (region: unit disc, --radius < 1 to shrink)",
    )
    reg = p.add_argument_group("Gamma region (options intersect)")
    reg.add_argument("--hurwitz", action="store_true", help="Re s < 0 (the default)")
    reg.add_argument("--sigma", type=finite_float, help="minimum decay: Re s < -S")
    reg.add_argument("--zeta", type=finite_float, help="minimum damping Z (sector)")
    reg.add_argument("--radius", type=finite_float, help="maximum bandwidth: |s| < R")
    reg.add_argument(
        "--hyperbola",
        metavar="SIGMA,ZETA",
        help="left of the hyperbola with vertex -SIGMA and asymptote damping ZETA",
    )
    run = p.add_argument_group("method and output")
    run.add_argument("--method", default="auto", choices=["auto", "grid", "boundary", "kharitonov"])
    run.add_argument("--grid", type=int, metavar="N", help="grid points per parameter")
    run.add_argument(
        "--budget",
        type=int,
        default=200_000,
        metavar="CELLS",
        help="branch-and-bound cells for the certified margin (default 200000)",
    )
    run.add_argument(
        "--max-degree",
        type=int,
        metavar="N",
        help="accept polynomials of degree above the default limit (40) up to N",
    )
    run.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address for the grid")
    run.add_argument("--json", action="store_true", help="print the result as JSON")
    run.add_argument("--plot", metavar="FILE", help="write a report figure (.png or .svg)")
    run.add_argument(
        "--plane",
        metavar="A,B",
        help="with more than two parameters: the two plotted (default: the first)",
    )
    run.add_argument(
        "--slice",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="value of a parameter off the plotted plane (default: box centre)",
    )
    p.set_defaults(func=run_gamma)


def _region(args: argparse.Namespace, default: Mapping[str, Any] | None):
    from mbd.analysis.regions import gamma_region

    hyper = None
    if args.hyperbola is not None:
        from mbd.arguments import finite_float

        try:
            sigma, zeta = (finite_float(x) for x in args.hyperbola.split(","))
        except (ValueError, argparse.ArgumentTypeError):
            raise GammaUsageError(
                f"--hyperbola {args.hyperbola!r}: expected two finite numbers SIGMA,ZETA, "
                "e.g. 0.5,0.7"
            ) from None
        hyper = (sigma, zeta)
    given = (
        args.hurwitz
        or hyper is not None
        or any(getattr(args, k) is not None for k in ("sigma", "zeta", "radius"))
    )
    if not given and default:
        return gamma_region(discrete=args.discrete, **default)
    return gamma_region(
        hurwitz=args.hurwitz,
        sigma=args.sigma,
        zeta=args.zeta,
        radius=args.radius,
        hyperbola=hyper,
        discrete=args.discrete,
    )


def _problem(args: argparse.Namespace):
    from mbd.analysis.box import ParameterBox
    from mbd.analysis.polynomial import from_expression, from_system, from_transfer_function

    sources = [x for x in (args.model, args.poly, args.tf) if x is not None]
    if len(sources) != 1:
        raise GammaUsageError("give exactly one of MODEL, --poly EXPR or --tf EXPR")
    if args.model is None:
        if args.uncertain or args.set:
            what = "--uncertain" if args.uncertain else "--set"
            raise GammaUsageError(f"{what} is for MODEL; use --param NAME=LO:HI")
        box = ParameterBox.parse(args.param, "--param")
        if args.poly is not None:
            poly = from_expression(args.poly, list(box.names), discrete=args.discrete)
        else:
            poly = from_transfer_function(args.tf, list(box.names), discrete=args.discrete)
        return poly, box, None
    from mbd.catalog import load_command_model

    if args.param:
        raise GammaUsageError("--param is for --poly/--tf; use --uncertain NAME[=LO:HI]")
    system, params = load_command_model(args)
    system = system.with_parameters(**params)
    overrides: dict[str, tuple[float, float]] = {}
    plain: list[str] = []
    for item in args.uncertain:
        if "=" in item:
            one = ParameterBox.parse([item], "--uncertain")
            overrides[one.names[0]] = (float(one.lo[0]), float(one.hi[0]))
        else:
            plain.append(item.strip())
    if args.uncertain:
        ranges = {}
        for name in plain:
            par = system.parameter(name)
            if par.min is None or par.max is None or par.min == par.max:
                raise GammaUsageError(
                    f"--uncertain {name}: parameter '{name}' of model '{system.name}' has no "
                    "min/max range; give one as NAME=LO:HI"
                )
            ranges[name] = (par.min, par.max)
        for name in overrides:
            system.parameter(name)
        ranges.update(overrides)
        box = ParameterBox.from_ranges(ranges)
    else:
        box = ParameterBox.from_system(system)
    poly = from_system(system, list(box.names))
    return poly, box, system.metadata.gamma_region


def run_gamma(args: argparse.Namespace) -> int:
    """Run ``mbd gamma``; see the module docstring."""
    from mbd.analysis.gamma import MAX_DEGREE, DegreeTooHigh, analyse
    from mbd.dask_client import SchedulerError
    from mbd.errors import from_option

    if args.grid is not None and args.grid < 2:
        raise GammaUsageError(f"--grid {args.grid}: need at least 2 points per parameter")
    if args.budget < 1:
        raise GammaUsageError(f"--budget {args.budget}: give a positive number of cells")
    if args.max_degree is not None and args.max_degree < 1:
        raise GammaUsageError(f"--max-degree {args.max_degree}: give a positive degree")
    if args.plot:
        from mbd.user_paths import output_file

        output_file(args.plot, "--plot", suffixes=(".png", ".svg"))
    poly, box, default_region = _problem(args)
    region = _region(args, default_region)
    plane, fixed = _plane_and_slice(args, box)
    with from_option("--scheduler", SchedulerError), from_option("--max-degree", DegreeTooHigh):
        result = analyse(
            poly,
            region,
            box,
            method=args.method,
            grid=args.grid,
            scheduler=args.scheduler,
            progress=sys.stderr.isatty() and not args.json,
            budget=args.budget,
            max_degree=args.max_degree or MAX_DEGREE,
        )
    out = result.to_json()
    if args.plot:
        out["plot"] = str(_plot(result, poly, region, box, args.plot, plane, fixed))
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        _print(result, out)
    if result.stable is True:
        return 0
    return NOT_STABLE if result.stable is False else UNKNOWN


def _plane_and_slice(args: argparse.Namespace, box) -> tuple[tuple[str, ...], dict[str, float]]:
    """``--plane`` and ``--slice``, checked against the uncertain parameters."""
    from mbd.arguments import parse_assignments

    names = tuple(box.names[:2])
    known = ", ".join(box.names)
    if args.plane:
        names = tuple(n.strip() for n in args.plane.split(","))
        bad = [n for n in names if n not in box.names]
        if len(names) != 2 or bad or names[0] == names[1]:
            raise GammaUsageError(
                f"--plane {args.plane!r}: give two different uncertain parameters of {known}"
            )
    fixed = parse_assignments(args.slice, "--slice")
    for n, v in fixed.items():
        if n not in box.names:
            raise GammaUsageError(
                f"--slice {n}: no uncertain parameter of that name (the parameters: {known})"
            )
        if n in names:
            raise GammaUsageError(
                f"--slice {n}: {n} is on the plotted plane {','.join(names)}; slice another one"
            )
        i = box.names.index(n)
        if not (box.lo[i] <= v <= box.hi[i]):
            raise GammaUsageError(
                f"--slice {n}={v:g}: outside its range {box.lo[i]:g}:{box.hi[i]:g}"
            )
    return names, fixed


def _plot(result, poly, region, box, path, names, fixed):
    from mbd.analysis.boundary import boundary_slices
    from mbd.analysis.gamma_plots import plot_report
    from mbd.analysis.zero_exclusion import value_sets

    plane = result.boundary
    if box.dim > 2 or (plane is None and box.dim == 2):
        plane = boundary_slices(poly, region, box, names, fixed)
    elif plane is None:
        from mbd.analysis.boundary import boundary_1d

        plane = boundary_1d(poly, region, box)
    return plot_report(result, value_sets(poly, region, box), path, boundary=plane)


def _rounded(x: float, rounding: str) -> str:
    """``x`` to 10 significant digits, rounded towards the safe side (down for a proved
    lower bound, up for a witnessed upper bound), so the printed bracket still holds."""
    d = decimal.Context(prec=10, rounding=rounding).create_decimal(x)
    return f"{float(d):.10g}"


def _fmt(point: dict[str, float] | None) -> str:
    return ", ".join(f"{k} = {v:.6g}" for k, v in (point or {}).items()) or "-"


_VERDICTS = {
    True: "robustly Gamma-stable on the box (proved)",
    False: "NOT Gamma-stable on the box (witness inside)",
}
_UNKNOWN = "UNKNOWN: neither proved nor refuted on the box"


def _print(result, out: dict) -> None:
    print(f"P(s) = {result.polynomial}")
    print(f"region: {result.region}")
    print(f"verdict: {_VERDICTS.get(result.stable, _UNKNOWN)} (witness search: {result.method})")
    hi = "inf" if out["margin_upper"] is None else _rounded(result.margin_upper, "ROUND_CEILING")
    lo = _rounded(result.margin, "ROUND_FLOOR")
    extra = " (search limit proved; larger)" if result.capped else ""
    print(f"box scaling margin: {lo} <= k* <= {hi}{extra}")
    print(f"  lower bound proved by: {result.certificate}")
    if result.witness is not None and result.witness_root is None:
        print(
            f"  upper bound witnessed by: {_fmt(result.witness)} (the leading coefficient "
            "vanishes there: the degree drops, a root at infinity)"
        )
    elif result.witness is not None:
        r = result.witness_root
        print(
            f"  upper bound witnessed by: {_fmt(result.witness)} "
            f"(certified root {r.real:.6g}{r.imag:+.6g}j, {result.witness_outside:.3g} "
            "outside the region)"
        )
    if result.critical:
        w = out["critical_frequency"]
        print(
            f"critical point: {_fmt(result.critical)} ({result.critical_kind}-root boundary"
            + (f", frequency {w:.6g} rad/s)" if w is not None else ")")
        )
    print(f"worst grid point: {_fmt(result.worst)} (Gamma margin {result.worst_margin:.4g})")
    for note in result.notes:
        print(f"note: {note}")
    if "plot" in out:
        print(f"wrote {out['plot']}")
