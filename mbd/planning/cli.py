"""``mbd arps`` runs an ARPS robot program; ``mbd plan`` plans on a standard map.

::

    mbd arps PROGRAM [--robot puma560|stanford] [--json] [--plot FILE] [--ts SECONDS]
             [--stimuli FILE]
    mbd plan MAP [--planner NAME] [--seed N] [--json] [--plot FILE]

PROGRAM is a path or the name of a shipped program (``palletizing``).  The run lists
every motion (source line, statement, GO/GOS kind, target in mm, joint solution) and
gripper event; the plan then goes through the trajectory planner (joint runs and
straight-line runs sampled every ``--ts`` seconds), whose duration is printed.
``--stimuli`` writes the joint references as ``{"q1_ref": {"t": [...], "value": [...]}}``
JSON for a closed-loop model; ``--plot`` draws the targets and the tool path.

``mbd plan`` runs one planner (:data:`PLANNERS`) on a map of
:data:`mbd.planning.maps.MAPS` and prints the path; ``astar`` searches a 100 x 100
8-connected grid of the map.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

__all__ = ["PLANNERS", "ROBOTS", "register"]

#: Robots an ARPS program can run on (library factories in mbd.models.robots).
ROBOTS = ("puma560", "stanford")

#: Planners of ``mbd plan``.
PLANNERS = (
    "rrt_bidirectional",
    "rdt",
    "prm",
    "visibility",
    "potential_field",
    "ariadnes_clew",
    "expansive_space",
    "random_walk",
    "astar",
)


def register(subparsers: Any) -> None:
    """Add the ``arps`` and ``plan`` sub-commands."""
    from mbd.arguments import non_negative_int, positive_float

    p = subparsers.add_parser(
        "arps",
        help="run an ARPS robot program (e.g. the Puma 560 palletizing) into a motion plan",
        description=__doc__.split("::")[0].strip(),
    )
    p.add_argument("program", help="program file or shipped program name (palletizing)")
    p.add_argument("--robot", choices=ROBOTS, default="puma560")
    p.add_argument("--json", action="store_true", help="print the motion plan as JSON")
    p.add_argument("--plot", metavar="FILE", help="write a 3-D plot of targets and tool path")
    p.add_argument("--ts", type=positive_float, default=0.05, help="trajectory sample period [s]")
    p.add_argument("--stimuli", metavar="FILE", help="write the joint references as JSON")
    p.set_defaults(func=_cmd_arps)
    p = subparsers.add_parser("plan", help="plan a collision-free path on a standard map")
    p.add_argument("map", help="standard map (empty, box, clutter, maze, bugtrap, narrow_passage)")
    p.add_argument("--planner", choices=PLANNERS, default="rrt_bidirectional")
    p.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed of the planner's samples (>= 0)"
    )
    p.add_argument("--json", action="store_true", help="print the path as JSON")
    p.add_argument("--plot", metavar="FILE", help="write a plot of the map, tree and path")
    p.set_defaults(func=_cmd_plan)


def _plan(m: Any, planner: str, seed: int) -> Any:
    from mbd.planning import potential_field as pf
    from mbd.planning.grid import grid_from_checker
    from mbd.planning.plan import Plan, path_length
    from mbd.planning.roadmap import prm, visibility_roadmap
    from mbd.planning.rrt import rdt, rrt_bidirectional
    from mbd.planning.search import forward_search

    sp, a, b = m.space, m.start, m.goal
    if planner == "astar":
        grid = grid_from_checker(sp.is_free, tuple(sp.lower), tuple(sp.upper), (100, 100))
        s, g = grid.check(grid.cell_of(a), "start"), grid.check(grid.cell_of(b), "goal")
        res = forward_search(grid, s, g, "astar", grid.euclidean(g))
        path = np.vstack([a] + [grid.center(c) for c in res.path[1:-1]] + [b])
        nodes = np.array([grid.center(c) for c in res.expanded])
        return Plan(path, nodes, [], res.n_expanded, "astar", {"grid_cost": path_length(path)})
    if planner == "prm":
        return prm(sp, 400, seed=seed).query(a, b)
    if planner == "visibility":
        return visibility_roadmap(sp, 150, seed=seed).query(a, b)
    fn = {
        "rrt_bidirectional": rrt_bidirectional,
        "rdt": rdt,
        "potential_field": pf.randomized_potential_field,
        "ariadnes_clew": pf.ariadnes_clew,
        "expansive_space": pf.expansive_space,
        "random_walk": pf.random_walk,
    }[planner]
    return fn(sp, a, b, seed=seed)


def _cmd_plan(args: argparse.Namespace) -> int:
    from mbd.planning.maps import standard_map
    from mbd.user_paths import PLOT_SUFFIXES, output_file

    m = standard_map(args.map)
    if args.plot:
        output_file(args.plot, "--plot", suffixes=PLOT_SUFFIXES)
    plan = _plan(m, args.planner, args.seed)
    if args.json:
        out = {
            "map": args.map,
            "planner": args.planner,
            "seed": args.seed,
            "length": plan.length,
            "iterations": plan.iterations,
            "nodes": len(plan.nodes),
            "path": plan.path.tolist(),
        }
        print(json.dumps(out, indent=1))
    else:
        print(
            f"{args.planner} on {args.map} (seed {args.seed}): path of {len(plan.path)} "
            f"vertices, length {plan.length:.3f} m; {plan.iterations} iterations, "
            f"{len(plan.nodes)} nodes"
        )
        for q in plan.path:
            print(f"  {q[0]:8.3f} {q[1]:8.3f}")
    if args.plot:
        from mbd.planning.plots import plot_plan, save

        path = save(plot_plan(plan, m.world), args.plot)
        if not args.json:
            print(f"wrote {path}")
    return 0


def _cmd_arps(args: argparse.Namespace) -> int:
    from mbd.models.robots import library
    from mbd.planning.arps import load_program, run
    from mbd.user_paths import PLOT_SUFFIXES, output_file

    program = load_program(args.program)
    if args.stimuli:
        output_file(args.stimuli, "--stimuli", suffixes=(".json",))
    if args.plot:
        output_file(args.plot, "--plot", suffixes=PLOT_SUFFIXES)
    arm = getattr(library, args.robot)(armature=False, friction=False)
    plan = run(program, arm)
    traj, runs = plan.trajectory(Ts=args.ts)
    if args.json:
        out = plan.to_json()
        out["trajectory"] = {
            "Ts": args.ts,
            "duration": float(traj.t[-1]),
            "runs": [{"kind": k, "t0": t0, "t1": t1} for k, t0, t1 in runs],
        }
        print(json.dumps(out, indent=1))
    else:
        print(
            f"{args.program} on {arm.name}: {len(plan.motions)} motions, "
            f"{len(plan.gripper)} gripper events, {plan.steps} statements run"
        )
        events = {i: a for i, a, _ in plan.gripper}
        for k, m in enumerate(plan.motions):
            xyz = " ".join(f"{v * 1e3:8.1f}" for v in m.pose[:3, 3])
            q = " ".join(f"{v:7.3f}" for v in m.q)
            grip = f"  -> {events[k].upper()}" if k in events else ""
            print(
                f"  line {m.line:3d}  {m.statement.split(';')[0].strip():<22} "
                f"{m.kind:<8} [{xyz}] mm  q = [{q}]{grip}"
            )
        print(
            f"trajectory: {traj.t[-1]:.2f} s in {len(runs)} runs, {traj.t.size} samples "
            f"(Ts = {args.ts:g} s), peak |qd| = {np.max(np.abs(traj.qd)):.3f} rad/s"
        )
    if args.stimuli:
        with open(args.stimuli, "w") as f:
            json.dump(traj.stimuli(), f)
        if not args.json:
            print(f"wrote {args.stimuli}")
    if args.plot:
        from mbd.planning.plots import plot_arps_plan, save

        path = save(plot_arps_plan(plan, traj), args.plot)
        if not args.json:
            print(f"wrote {path}")
    return 0
