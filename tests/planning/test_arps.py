"""The ARPS interpreter and the shipped Puma 560 palletizing program (docs/THEORY.md §17)."""

import numpy as np
import pytest

from mbd.models.robots import puma560
from mbd.planning.arps import (
    ArpsError,
    ArpsRuntimeError,
    ArpsSyntaxError,
    load_program,
    parse,
    run,
    shipped_programs,
)

DEG = np.pi / 180


@pytest.fixture(scope="module")
def arm():
    return puma560(armature=False, friction=False)


@pytest.fixture(scope="module")
def plan(arm):
    return run(load_program("palletizing"), arm)


def table_to_base(p_mm):
    """The working frame of the program by hand: origin (350, -300, 300) mm, turned 20 deg."""
    c, s = np.cos(20 * DEG), np.sin(20 * DEG)
    x, y, z = p_mm
    return np.array([350 + c * x - s * y, -300 + s * x + c * y, 300 + z]) * 1e-3


def test_palletizing_is_shipped_and_runs(plan):
    assert "palletizing" in shipped_programs()
    assert len(plan.motions) == 6 * 6  # three cylinders forward, three back, 6 moves each
    actions = [a for _, a, _ in plan.gripper]
    assert actions == ["close", "open"] * 6


def test_every_target_is_reached_by_the_inverse_geometry(plan, arm):
    lo, hi = arm.qlim.T
    for m in plan.motions:
        T = arm.forward_kinematics(m.q)  # independent of the inverse geometry
        assert np.allclose(T, m.pose, atol=1e-9), f"line {m.line}: {m.statement}"
        assert np.all(m.q >= lo - 1e-9) and np.all(m.q <= hi + 1e-9)


def test_pick_and_place_positions_follow_the_shifts(plan):
    grips = [plan.motions[i] for i, a, _ in plan.gripper if a == "close"]
    drops = [plan.motions[i] for i, a, _ in plan.gripper if a == "open"]
    palorg, pickorg = np.array([280.0, 60.0, 60.0]), np.array([280.0, 260.0, 60.0])
    close = lambda a, b: np.allclose(a, b, atol=5e-5)  # noqa: E731 (points taught to 0.1 mm)
    for k in range(3):  # FORWARD: storage place k -> temporary place k
        assert close(grips[k].pose[:3, 3], table_to_base(palorg + [-61 * k, 0, 0]))
        assert close(drops[k].pose[:3, 3], table_to_base(pickorg + [-60 * k, 0, 0]))
    for k in range(3):  # BACKWARD: last placed first, into the row 40 mm over, 22 mm up
        assert close(grips[3 + k].pose[:3, 3], table_to_base(pickorg + [-60 * (2 - k), 0, 0]))
        assert close(drops[3 + k].pose[:3, 3], table_to_base(palorg + [-61 * k, -40, 22]))
    for m in grips + drops:  # gripper points down, stops exactly where it acts
        assert np.allclose(m.pose[:3, 2], [0, 0, -1]) and m.exact and m.kind == "straight"


def test_approach_points_are_70_mm_above(plan):
    # GONEAR L,70 then GOS L: the approach is 70 mm above L along the (downward) tool
    # axis; in BACKWARD a SHIFT L=0,0,-70 sits between them, so the drop is 140 mm lower
    pairs = [
        (a, b) for a, b in zip(plan.motions, plan.motions[1:]) if a.statement.startswith("GONEAR")
    ]
    assert len(pairs) == 12
    for a, b in pairs:
        assert a.kind == "joint" and b.kind == "straight" and a.location == b.location
        backward_drop = b.line - a.line > 1
        dz = 0.140 if backward_drop else 0.070
        assert np.allclose(a.pose[:3, 3] - b.pose[:3, 3], [0, 0, dz])
    assert sum(b.line - a.line > 1 for a, b in pairs) == 3


def test_first_cycle_through_the_trajectory_planner(arm):
    text = load_program("palletizing")
    prog = parse(
        "\n".join(
            [".LOCATIONS"]
            + [f"{k} = {', '.join(map(str, v))}" for k, v in text.locations.items()]
            + [".END", ".PROGRAM MAIN", "FRAME ORIGIN,XPOINT,YPOINT", "LOCATE PALLET=PALORG",
               "LOCATE PICKUP=PICKPALORG", "CALL FORWARD", ".END", ".PROGRAM FORWARD"]
            + [s.text for s in text.programs["FORWARD"]]
            + [".END"]
        )
    )  # fmt: skip
    plan = run(prog, arm)
    assert len(plan.motions) == 6
    traj, runs = plan.trajectory(Ts=0.02)
    assert [k for k, _, _ in runs] == [
        "joint",
        "straight",
        "straight",
        "joint",
        "straight",
        "straight",
    ]
    assert np.allclose(traj.q[0], plan.q_start)
    ends = [np.argmin(abs(traj.t - t1)) for _, _, t1 in runs]
    # the trajectory stops exactly at every run's last target (gripper points, the lift)
    targets = [plan.motions[k].q for k in (1, 2, 4, 5)]
    for i, q in zip([ends[1], ends[2], ends[4], ends[5]], targets):
        assert np.allclose(traj.q[i], q, atol=1e-6)
    assert np.max(np.abs(np.diff(traj.q, axis=0))) < 0.05  # continuous at 20 ms samples
    # straight runs: the tool stays on the segment between the two poses
    for kind, t0, t1 in runs:
        if kind != "straight":
            continue
        sel = (traj.t >= t0) & (traj.t <= t1)
        P = np.array([arm.forward_kinematics(q)[:3, 3] for q in traj.q[sel][::5]])
        a, b = P[0], P[-1]
        u = (b - a) / np.linalg.norm(b - a)
        off = (P - a) - np.outer((P - a) @ u, u)
        assert np.max(np.linalg.norm(off, axis=1)) < 1e-6


def test_language_semantics_on_a_small_program(arm):
    prog = parse(
        """
        .LOCATIONS
        A = 500, 0, 400, 0, 180, 0
        .END
        SET N=0
        SET K=2*(1+2)-4           ; 2
        LOCATE B=A
        5 SHIFT B=0,10,0
        GO B
        SET N=N+1
        IF N<K THEN JUMP 5
        HERE H
        LOCATE C=450,0,400,0,180,0
        GOSNEAR C,50
        LTEACH A
        HALT
        GO A
        """
    )
    plan = run(prog, arm)
    ys = [m.pose[1, 3] for m in plan.motions]
    assert np.allclose(ys, [0.010, 0.020, 0.0])  # two GO B, then GOSNEAR C; HALT stops
    assert plan.motions[-1].kind == "straight"
    assert np.allclose(plan.motions[-1].pose[:3, 3], [0.45, 0.0, 0.45])  # 50 mm above C


SYNTAX = [
    ("GONEAR PALLET\n", 1, "needs a location and a distance"),
    ("SET A=1\nFLY AWAY\n", 2, "unknown command 'FLY'"),
    ("SET A=1\n\nJUMP 99\n", 3, "label 99 does not exist"),
    ("CALL NOWHERE\n", 1, "CALL of program NOWHERE"),
    ("SHIFT P=1,2\n", 1, "SHIFT needs 3 comma-separated numbers"),
    ("SET X=__import__('os')\n", 1, "unknown function '__IMPORT__' at column 1; no functions"),
    ("SET X=1\nSET Y=X[0]\n", 2, r"subscripts and lists are not allowed at column 2"),
    ("SET X=1\nSET Y=X.REAL\n", 2, r"attribute access \('\.'\) is not allowed at column 2"),
    ("SET X=2^3\n", 1, "powers are not allowed here at column 2"),
    ("SET X=Y+1\n", 1, "unknown name 'Y' at column 1.*must be SET"),
    ("SET X=1\nIF X+ < 2 THEN 10\n10 HALT\n", 2, "the expression ends where a number"),
    ("IF A=1 JUMP 10\n10 HALT\n", 1, "IF needs"),
    (".PROGRAM P\nOPEN\n", None, "not closed"),
    ("10 OPEN\n10 CLOSE\n", 2, "label 10 used twice"),
    (".PROGRAM A\nOPEN\n.END\nCLOSE\n", 4, "statement outside .PROGRAM"),
    (".LOCATIONS\nP = 1, 2, 3\n.END\n", 2, "location P needs 6"),
    (".SUBROUTINE X\n", 1, "unknown directive"),
]


@pytest.mark.parametrize("text, line, message", SYNTAX)
def test_syntax_errors_name_the_line(text, line, message):
    with pytest.raises(ArpsSyntaxError, match=message) as info:
        parse(text, "prog.arps")
    prefix = f"prog.arps:{line}:" if line else "prog.arps:"
    assert str(info.value).startswith(prefix)


def test_runtime_errors_name_the_line(arm):
    far = parse(".LOCATIONS\nFAR = 3000, 0, 0, 0, 180, 0\n.END\nOPEN\nGO FAR\n", "far.arps")
    with pytest.raises(ArpsRuntimeError, match=r"far\.arps:5: GO FAR: .*outside the workspace"):
        run(far, arm)
    with pytest.raises(ArpsRuntimeError, match=r"x\.arps:2: location Q has no value"):
        run(parse("OPEN\nGO Q\n", "x.arps"), arm)
    with pytest.raises(ArpsRuntimeError, match=r"x\.arps:1: RETURN without CALL"):
        run(parse("RETURN\n", "x.arps"), arm)
    with pytest.raises(ArpsRuntimeError, match="endless loop"):
        run(parse("10 SET A=1\nJUMP 10\n", "x.arps"), arm, max_steps=50)
    with pytest.raises(ArpsRuntimeError, match=r"x\.arps:3: variable B is used before"):
        run(parse("JUMP 10\nSET B=1\n10 SET A=B+1\n", "x.arps"), arm)
    with pytest.raises(
        ArpsRuntimeError, match=r"x\.arps:2: expression .1/B.: division by zero at column 2"
    ):
        run(parse("SET B=0\nSET A=1/B\n", "x.arps"), arm)
    with pytest.raises(ArpsError, match="neither a file nor a shipped program"):
        load_program("no_such_program")


@pytest.mark.slow
def test_whole_palletizing_program_through_the_trajectory_planner(plan):
    traj, runs = plan.trajectory(Ts=0.05)
    # per cycle: GONEAR | GOS (stop: gripper) | GOSNEAR | GONEAR | GOS (stop) | GOSNEAR
    assert len(runs) == 36
    for k, m in enumerate(plan.motions):
        if m.exact:  # stops: the sampled trajectory passes exactly through the target
            assert np.min(np.max(np.abs(traj.q - m.q), axis=1)) < 1e-6, f"motion {k}"
    assert np.allclose(traj.qd[-1], 0) and np.allclose(traj.q[-1], plan.motions[-1].q)


def test_a_run_starts_at_the_robots_home_configuration(arm):
    """The start comes from the robot, not from its name: the Puma's home is Robotics
    Toolbox's nominal pose ``qn`` = (0, 45, -180, 0, 45, 0) degrees, another arm's the
    configuration it was built with."""
    from mbd.models.robots import RobotArm
    from mbd.models.robots.dh import InvalidLink

    halt = parse("HALT\n", "x.arps")
    assert np.allclose(run(halt, arm).q_start, np.array([0, 45, -180, 0, 45, 0]) * DEG)
    q = [0.1, -0.2, 0.3, 0.0, 0.5, -0.6]
    relabelled = RobotArm(arm.links, "another", inverse_geometry=arm.inverse_geometry, q_home=q)
    assert np.array_equal(run(halt, relabelled).q_start, q)
    assert np.array_equal(run(halt, relabelled, q_start=np.zeros(6)).q_start, np.zeros(6))
    assert np.array_equal(RobotArm(arm.links, "zeros").q_home, np.zeros(6))
    with pytest.raises(InvalidLink, match="robot 'short': q_home must be 6 finite joint values"):
        RobotArm(arm.links, "short", q_home=[0.0, 1.0])
