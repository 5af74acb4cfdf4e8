"""Interpreter of the ARPS/VAL-style robot language of the Puma 560 (docs/THEORY.md §17).

A program file holds one or more programs, ``.PROGRAM NAME`` ... ``.END`` (the first
is the main program; a file without ``.PROGRAM`` is one program called ``MAIN``), and an
optional ``.LOCATIONS`` ... ``.END`` block with the locations taught on the teach
pendant (``LTEACH``/``HERE`` on the real controller)::

    NAME = x, y, z, phi, theta, psi      ; mm, z-y-z Euler angles in degrees

Statements (one per line, an optional integer label first; ``C`` or ``C*...`` lines and
text after ``;`` are comments):

* ``LOCATE A=B`` copies location ``B`` (or a literal ``x,y,z,phi,theta,psi``) into ``A``;
  ``SHIFT A=dx,dy,dz`` translates ``A`` [mm] along the working frame's axes;
* ``SET V=expr`` assigns a number (``+ - * /``, parentheses, numbers and variables that
  some ``SET`` of the file assigns; read by :mod:`mbd.expressions`, never by Python);
* ``GO A`` moves in joint space (joint-interpolated) to ``A``, ``GOS A`` in a straight
  line; ``GONEAR A,d`` and ``GOSNEAR A,d`` go to the approach point ``d`` mm back along
  the tool's approach (z) axis from ``A``;
* ``OPEN``, ``CLOSE`` the gripper (the robot stops exactly where it acts);
* ``CALL P``, ``RETURN``, ``JUMP label``, ``IF expr op expr THEN [JUMP] label`` with
  ``op`` one of ``= <> # < > <= >=``, ``HALT``;
* ``FRAME O,X,Y`` makes the frame with origin ``O``, x axis toward ``X`` and the x-y
  plane through ``Y`` (three taught points) the working frame: locations and shifts are
  expressed in it; ``HERE A`` stores the current tool pose in ``A``; ``LTEACH A``
  checks that ``A`` was taught (has a value in ``.LOCATIONS``).

Running a program against an arm gives a :class:`MotionPlan`: every motion's target
pose, the inverse-geometry joint solution (closest to the previous one; an unreachable
target stops the run with the line named), GO/GOS semantics and the gripper events.
:meth:`MotionPlan.trajectory` turns it into sampled joint references through
:func:`~mbd.models.robots.trajectory.plan_joint_motion` (GO runs, blended at approach
points) and :func:`~mbd.models.robots.trajectory.plan_cartesian_motion` (GOS runs).
"""

from __future__ import annotations

import operator
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from mbd import expressions
from mbd.errors import MbdError
from mbd.expressions import Expression, ExpressionError, is_identifier
from mbd.models.robots.inverse_geometry import OutOfWorkspace
from mbd.models.robots.trajectory import Trajectory, plan_cartesian_motion, plan_joint_motion
from mbd.models.robots.transforms import euler_zyz, inverse_euler_zyz

__all__ = [
    "ArpsError",
    "ArpsRuntimeError",
    "ArpsSyntaxError",
    "Motion",
    "MotionPlan",
    "Program",
    "Statement",
    "load_program",
    "parse",
    "program_path",
    "run",
    "shipped_programs",
]

MM = 1e-3
DEG = np.pi / 180
PROGRAMS_DIR = Path(__file__).with_name("programs")


class ArpsError(MbdError, ValueError):
    """An ARPS program that cannot be read or run."""


class ArpsSyntaxError(ArpsError):
    """A line that is not a valid ARPS statement (the message names file and line)."""


class ArpsRuntimeError(ArpsError):
    """A statement that fails while running (undefined name, unreachable target...)."""


@dataclass(frozen=True)
class Statement:
    """One parsed statement: source line number, optional label, opcode and arguments."""

    line: int
    label: int | None
    op: str
    args: tuple
    text: str


@dataclass
class Program:
    """Parsed programs (main first) and the taught locations."""

    programs: dict[str, list[Statement]]
    locations: dict[str, tuple[float, ...]]
    source: str = "<program>"

    @property
    def main(self) -> str:
        return next(iter(self.programs))


NAME = r"[A-Z][A-Z0-9_.]*"
NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)"
_RELATIONS = {
    "=": operator.eq,
    "<>": operator.ne,
    "#": operator.ne,
    "<": operator.lt,
    ">": operator.gt,
    "<=": operator.le,
    ">=": operator.ge,
}


def _numbers(text: str, n: int, what: str, err) -> tuple[float, ...]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != n or not all(re.fullmatch(NUM, p) for p in parts):
        raise err(f"{what} needs {n} comma-separated numbers, got {text!r}")
    return tuple(float(p) for p in parts)


def _expression(text: str, variables: frozenset[str], err) -> Expression:
    """An ARPS arithmetic expression (numbers, variables, ``+ - * /``, parentheses) through
    the arithmetic grammar of :mod:`mbd.expressions` (never Python's)."""
    try:
        return expressions.parse(text, variables, powers=False)
    except ExpressionError as exc:
        hint = (
            " (a variable must be SET somewhere in the file)"
            if exc.reason.startswith("unknown name")
            else ""
        )
        raise err(f"expression {text!r}: {exc.summary}{hint}") from None


def _value(expr: Expression, variables: dict[str, float], err) -> float:
    unset = sorted(expr.names - variables.keys())
    if unset:
        raise err(f"variable {unset[0]} is used before it is SET")
    try:
        return expr.evaluate(variables)
    except ExpressionError as exc:
        raise err(f"expression {expr.text!r}: {exc.summary}") from None


def _parse_statement(line: int, text: str, source: str) -> Statement | None:
    code = text.split(";", 1)[0].strip().upper()
    if not code or code == "C" or code.startswith("C*") or code.startswith("C "):
        return None

    def err(msg: str) -> ArpsSyntaxError:
        return ArpsSyntaxError(f"{source}:{line}: {msg} (in {text.strip()!r})")

    label = None
    m = re.match(r"(\d+)\s+(.*)$", code)
    if m:
        label, code = int(m.group(1)), m.group(2)
    op, _, rest = code.partition(" ")
    rest = rest.strip()

    def one_name() -> tuple:
        if not re.fullmatch(NAME, rest):
            raise err(f"{op} needs one name, got {rest!r}")
        return (rest,)

    if op in ("OPEN", "CLOSE", "RETURN", "HALT"):
        if rest:
            raise err(f"{op} takes no arguments")
        args: tuple = ()
    elif op in ("GO", "GOS", "CALL", "HERE", "LTEACH"):
        args = one_name()
    elif op in ("GONEAR", "GOSNEAR"):
        m = re.fullmatch(rf"({NAME})\s*,\s*({NUM})", rest)
        if not m:
            raise err(f"{op} needs a location and a distance in mm, e.g. '{op} PART,50'")
        args = (m.group(1), float(m.group(2)))
    elif op == "LOCATE":
        m = re.fullmatch(rf"({NAME})\s*=\s*(.+)", rest)
        if not m:
            raise err("LOCATE needs 'LOCATE A=B' or 'LOCATE A=x,y,z,phi,theta,psi'")
        value = m.group(2).strip()
        args = (
            m.group(1),
            value if re.fullmatch(NAME, value) else _numbers(value, 6, "LOCATE", err),
        )
    elif op == "SHIFT":
        m = re.fullmatch(rf"({NAME})\s*=\s*(.+)", rest)
        if not m:
            raise err("SHIFT needs 'SHIFT A=dx,dy,dz' (mm)")
        args = (m.group(1), _numbers(m.group(2), 3, "SHIFT", err))
    elif op == "SET":
        m = re.fullmatch(rf"({NAME})\s*=\s*(.+)", rest)
        if not m:
            raise err("SET needs 'SET V=expression'")
        args = (m.group(1), m.group(2).strip())  # compiled once all SET targets are known
    elif op == "JUMP":
        if not re.fullmatch(r"\d+", rest):
            raise err(f"JUMP needs a label number, got {rest!r}")
        args = (int(rest),)
    elif op == "IF":
        m = re.fullmatch(r"(.+?)\s*(<>|<=|>=|=|#|<|>)\s*(.+?)\s+THEN\s+(?:JUMP\s+)?(\d+)", rest)
        if not m:
            raise err("IF needs 'IF expr op expr THEN JUMP label'")
        args = (m.group(1).strip(), m.group(2), m.group(3).strip(), int(m.group(4)))
    elif op == "FRAME":
        m = re.fullmatch(rf"({NAME})\s*,\s*({NAME})\s*,\s*({NAME})", rest)
        if not m:
            raise err("FRAME needs three taught points: 'FRAME ORIGIN,XPOINT,YPOINT'")
        args = m.groups()
    else:
        raise err(f"unknown command {op!r}")
    return Statement(line, label, op, args, text.strip())


def parse(text: str, source: str = "<program>") -> Program:
    """Parse program text; :class:`ArpsSyntaxError` names the source and line."""
    programs: dict[str, list[Statement]] = {}
    locations: dict[str, tuple[float, ...]] = {}
    block: str | None = None  # None: outside, ".LOCATIONS", else a program name
    implicit: list[Statement] = []
    for n, raw in enumerate(text.splitlines(), start=1):
        code = raw.split(";", 1)[0].strip().upper()

        def err(msg: str, n=n, raw=raw) -> ArpsSyntaxError:
            return ArpsSyntaxError(f"{source}:{n}: {msg} (in {raw.strip()!r})")

        if code.startswith("."):
            word, _, name = code.partition(" ")
            name = name.strip()
            if word == ".END":
                if block is None:
                    raise err(".END without .PROGRAM or .LOCATIONS")
                block = None
            elif block is not None:
                raise err(f"{word} inside an open block: close it with .END first")
            elif word == ".PROGRAM":
                if not re.fullmatch(NAME, name):
                    raise err(f".PROGRAM needs a name, got {name!r}")
                if name in programs:
                    raise err(f"program {name} is defined twice")
                programs[name], block = [], name
            elif word == ".LOCATIONS":
                block = ".LOCATIONS"
            else:
                raise err(f"unknown directive {word!r}")
            continue
        if block == ".LOCATIONS":
            if not code or code == "C" or code.startswith("C*") or code.startswith("C "):
                continue
            m = re.fullmatch(rf"({NAME})\s*=\s*(.+)", code)
            if not m:
                raise err("a taught location reads 'NAME = x, y, z, phi, theta, psi'")
            locations[m.group(1)] = _numbers(m.group(2), 6, f"location {m.group(1)}", err)
            continue
        st = _parse_statement(n, raw, source)
        if st is None:
            continue
        (programs[block] if block else implicit).append(st)
    if block is not None:
        raise ArpsSyntaxError(f"{source}: block {block} is not closed with .END")
    if implicit:
        if programs:
            raise ArpsSyntaxError(
                f"{source}:{implicit[0].line}: statement outside .PROGRAM ... .END "
                f"(in {implicit[0].text!r})"
            )
        programs["MAIN"] = implicit
    if not programs:
        raise ArpsSyntaxError(f"{source}: no statements")
    for name, body in programs.items():
        labels = [s.label for s in body if s.label is not None]
        for lab in set(labels):
            if labels.count(lab) > 1:
                line = [s.line for s in body if s.label == lab][1]
                raise ArpsSyntaxError(f"{source}:{line}: label {lab} used twice in program {name}")
        for s in body:
            target = s.args[0] if s.op == "JUMP" else s.args[3] if s.op == "IF" else None
            if target is not None and target not in labels:
                raise ArpsSyntaxError(
                    f"{source}:{s.line}: label {target} does not exist in program {name} "
                    f"(in {s.text!r})"
                )
    _compile_expressions(programs, source)
    for body in programs.values():
        for s in body:
            if s.op == "CALL" and s.args[0] not in programs:
                raise ArpsSyntaxError(
                    f"{source}:{s.line}: CALL of program {s.args[0]}, which is not defined "
                    f"(add .PROGRAM {s.args[0]} ... .END)"
                )
    return Program(programs, locations, source)


def _compile_expressions(programs: dict[str, list[Statement]], source: str) -> None:
    """Parse the expressions of SET and IF; their names are the variables that some SET
    of the file assigns (variables are global across the file's programs)."""
    variables = frozenset(
        s.args[0]
        for body in programs.values()
        for s in body
        if s.op == "SET" and is_identifier(s.args[0])
    )
    for body in programs.values():
        for k, s in enumerate(body):
            if s.op not in ("SET", "IF"):
                continue

            def err(msg: str, s=s) -> ArpsSyntaxError:
                return ArpsSyntaxError(f"{source}:{s.line}: {msg} (in {s.text!r})")

            if s.op == "SET":
                args = (s.args[0], _expression(s.args[1], variables, err))
            else:
                a, rel, b, label = s.args
                args = (_expression(a, variables, err), rel, _expression(b, variables, err), label)
            body[k] = replace(s, args=args)


def shipped_programs() -> list[str]:
    """Names of the programs shipped in ``mbd/planning/programs`` (without ``.arps``)."""
    return sorted(p.stem for p in PROGRAMS_DIR.glob("*.arps"))


def program_path(program: str | Path) -> Path:
    """A path as given, or the shipped program of that name."""
    p = Path(program)
    if p.exists():
        return p
    shipped = PROGRAMS_DIR / f"{program}.arps"
    if shipped.exists():
        return shipped
    raise ArpsError(
        f"ARPS program {str(program)!r} is neither a file nor a shipped program "
        f"({', '.join(shipped_programs())})"
    )


def load_program(program: str | Path) -> Program:
    """Parse a program file (a path or a shipped program's name)."""
    from mbd.user_paths import read_text

    p = program_path(program)
    return parse(read_text(p, "ARPS program"), p.name)


# ------------------------------------------------------------------------- running
@dataclass(frozen=True)
class Motion:
    """One motion: ``kind`` "joint" (GO, GONEAR) or "straight" (GOS, GOSNEAR).

    ``pose`` is the target tool pose in the base frame (4x4, metres), ``euler`` its
    z-y-z Euler angles as written (kept for Cartesian planning), ``q`` the joint
    solution, ``exact`` whether the robot stops there (gripper acts, or program end).
    """

    line: int
    statement: str
    kind: str
    location: str
    pose: np.ndarray
    euler: tuple[float, float, float]
    q: np.ndarray
    exact: bool = False


@dataclass
class MotionPlan:
    """What a run produced: motions, gripper events (index of the motion they follow)."""

    robot: Any
    q_start: np.ndarray
    motions: list[Motion] = field(default_factory=list)
    gripper: list[tuple[int, str, int]] = field(
        default_factory=list
    )  # (after motion, action, line)
    steps: int = 0

    def joint_corners(self) -> np.ndarray:
        """Start configuration followed by every motion's joint solution, (m + 1, n)."""
        return np.vstack([self.q_start] + [m.q for m in self.motions])

    def to_json(self) -> dict:
        """Plain-JSON form of the plan (mm and degrees, like the program)."""

        def pose(m: Motion) -> list[float]:
            return [round(float(v) / MM, 3) for v in m.pose[:3, 3]] + [
                round(a / DEG, 3) for a in m.euler
            ]

        return {
            "robot": self.robot.name,
            "q_start": [float(v) for v in self.q_start],
            "motions": [
                {
                    "line": m.line,
                    "statement": m.statement,
                    "kind": m.kind,
                    "location": m.location,
                    "pose_mm_deg": pose(m),
                    "q": [float(v) for v in m.q],
                    "exact": m.exact,
                }
                for m in self.motions
            ],
            "gripper": [{"after_motion": i, "action": a, "line": ln} for i, a, ln in self.gripper],
            "steps": self.steps,
        }

    def trajectory(
        self,
        Ts: float = 0.01,
        qd_max: Any = 1.0,
        qdd_max: Any = 4.0,
        v_max: Any = (0.25, 0.25, 0.25, 1.0, 1.0, 1.0),
        a_max: Any = (1.0, 1.0, 1.0, 4.0, 4.0, 4.0),
    ) -> tuple[Trajectory, list[tuple[str, float, float]]]:
        """Sampled joint references for the whole plan, and its segments.

        Runs of joint motions become one :func:`plan_joint_motion` (approach points are
        blended corners, exact stops duplicated), each run of straight motions one
        :func:`plan_cartesian_motion`; every run starts and ends at rest, so they join
        continuously.  Returns the trajectory and ``(kind, t_start, t_end)`` per run.
        """
        n = self.robot.n
        runs: list[tuple[str, list[int]]] = []
        for k, m in enumerate(self.motions):
            if runs and runs[-1][0] == m.kind and not self.motions[k - 1].exact:
                runs[-1][1].append(k)
            else:
                runs.append((m.kind, [k]))
        self._check_size(runs, Ts, qd_max, qdd_max, v_max, a_max)
        ts, qs, qds, qdds, segs = [], [], [], [], []
        t0, q_prev, euler_prev = 0.0, self.q_start, None
        pose_prev = self.robot.forward_kinematics(self.q_start)
        for kind, idx in runs:
            if kind == "joint":
                corners = np.vstack([q_prev] + [self.motions[k].q for k in idx])
                exact = [i + 1 for i, k in enumerate(idx[:-1]) if self.motions[k].exact]
                path = plan_joint_motion(corners, qd_max, qdd_max, exact=exact, t0=t0, quantum=Ts)
                tr = path.sample(Ts)
                t, q, qd, qdd = tr.t, tr.q, tr.qd, tr.qdd
            else:
                rows = self._cartesian_corners(pose_prev, euler_prev, idx)
                exact = [i + 1 for i, k in enumerate(idx[:-1]) if self.motions[k].exact]
                cart = plan_cartesian_motion(
                    rows, v_max, a_max, self.robot, Ts, exact=exact, q_start=q_prev
                )
                tr = cart.joints
                t, q, qd, qdd = tr.t + t0, tr.q, tr.qd, tr.qdd
            skip = 1 if ts else 0  # the first sample repeats the previous run's last
            ts.append(t[skip:])
            qs.append(q[skip:])
            qds.append(qd[skip:])
            qdds.append(qdd[skip:])
            segs.append((kind, float(t[0]), float(t[-1])))
            last = self.motions[idx[-1]]
            t0, q_prev, pose_prev, euler_prev = float(t[-1]), q[-1], last.pose, last.euler
        names = tuple(self.robot.joint_names)
        if not ts:
            z = np.zeros((1, n))
            return Trajectory(np.zeros(1), self.q_start[None, :], z, z, names), []
        return (
            Trajectory(np.concatenate(ts), np.vstack(qs), np.vstack(qds), np.vstack(qdds), names),
            segs,
        )

    def _cartesian_corners(
        self, pose_prev: np.ndarray, euler_prev: Any, idx: list[int]
    ) -> np.ndarray:
        """``(x, y, z, phi, theta, psi)`` rows of a straight run from ``pose_prev``."""
        if euler_prev is None:
            euler_prev = inverse_euler_zyz(pose_prev[:3, :3])
        rows = [np.concatenate([pose_prev[:3, 3], euler_prev])]
        rows += [np.concatenate([self.motions[k].pose[:3, 3], self.motions[k].euler]) for k in idx]
        return np.array(rows)

    def _check_size(self, runs, Ts, qd_max, qdd_max, v_max, a_max) -> None:
        """Estimate the sampled trajectory from the runs' planned durations (planning
        without sampling is cheap) and refuse one beyond the memory budget."""
        from mbd.budget import check_memory, format_bytes, memory_budget

        n = self.robot.n
        joint_bytes = 16.0 * (1 + 3 * n)  # t, q, qd, qdd, and their concatenation
        cart_bytes = joint_bytes + 8.0 * (31 + 21 * n)  # poses, twists, Jacobians
        total = samples = 0.0
        q_prev, euler_prev = self.q_start, None
        pose_prev = self.robot.forward_kinematics(self.q_start)
        for kind, idx in runs:
            exact = [i + 1 for i, k in enumerate(idx[:-1]) if self.motions[k].exact]
            if kind == "joint":
                corners = np.vstack([q_prev] + [self.motions[k].q for k in idx])
                path = plan_joint_motion(corners, qd_max, qdd_max, exact=exact, quantum=Ts)
            else:
                rows = self._cartesian_corners(pose_prev, euler_prev, idx)
                path = plan_joint_motion(rows, v_max, a_max, exact=exact, quantum=Ts)
            k = path.duration / Ts + 1
            samples += k
            total += k * (joint_bytes if kind == "joint" else cart_bytes)
            last = self.motions[idx[-1]]
            q_prev, pose_prev, euler_prev = last.q, last.pose, last.euler
        budget = memory_budget()
        check_memory(
            total,
            f"the trajectory sampled every Ts = {Ts:g} s ({samples:.3g} samples of {n} joints)",
            f"sample it more coarsely (Ts = {max(Ts * total / budget, Ts):.3g} s or more fits in "
            f"{format_bytes(budget)})",
        )


def _pose(values: tuple[float, ...]) -> tuple[np.ndarray, tuple[float, float, float]]:
    T = np.eye(4)
    euler = tuple(v * DEG for v in values[3:])
    T[:3, :3] = euler_zyz(*euler)
    T[:3, 3] = np.asarray(values[:3]) * MM
    return T, euler  # type: ignore[return-value]


def _stopped_exactly(plan: MotionPlan) -> None:
    """The robot stops exactly at the last motion so far (gripper action, program end)."""
    if plan.motions:
        plan.motions[-1] = replace(plan.motions[-1], exact=True)


class _Interpreter:
    """The state of one run: the robot's joints, locations, working frame, variables,
    the call stack and the program counter; one method per instruction (:data:`_EXECUTE`)."""

    def __init__(self, program: Program, robot: Any, q_start: Any, max_steps: int) -> None:
        self.program, self.robot, self.max_steps = program, robot, max_steps
        self.src = program.source
        self.q = np.asarray(robot.q_home if q_start is None else q_start, dtype=float)
        self.plan = MotionPlan(robot, self.q.copy())
        self.locs = {name: _pose(values) for name, values in program.locations.items()}
        self.taught = dict(self.locs)
        self.frame = np.eye(4)
        self.variables: dict[str, float] = {}
        self.stack: list[tuple[str, int]] = []
        self.prog, self.pc = program.main, 0
        self.halted = False

    def error(self, st: Statement, msg: str) -> ArpsRuntimeError:
        return ArpsRuntimeError(f"{self.src}:{st.line}: {msg} (in {st.text!r})")

    def run(self) -> MotionPlan:
        while not self.halted:
            body = self.program.programs[self.prog]
            if self.pc >= len(body):
                if not self.stack:
                    break
                self.prog, self.pc = self.stack.pop()
                continue
            st = body[self.pc]
            self.pc += 1
            self.plan.steps += 1
            if self.plan.steps > self.max_steps:
                raise ArpsRuntimeError(
                    f"{self.src}:{st.line}: more than {self.max_steps} statements run: "
                    "endless loop?"
                )
            execute = _EXECUTE.get(st.op)
            if execute is None:  # a Program built by hand, not by parse()
                raise self.error(st, f"unknown instruction {st.op!r}")
            execute(self, st)
        _stopped_exactly(self.plan)
        return self.plan

    # -- helpers -----------------------------------------------------------------------
    def location(self, name: str, st: Statement) -> tuple[np.ndarray, tuple]:
        if name not in self.locs:
            raise ArpsRuntimeError(
                f"{self.src}:{st.line}: location {name} has no value (teach it in .LOCATIONS, "
                f"or LOCATE/HERE it first) (in {st.text!r})"
            )
        return self.locs[name]

    def value(self, expr: Expression, st: Statement) -> float:
        return _value(expr, self.variables, lambda msg: self.error(st, msg))

    def move(self, st: Statement, kind: str, name: str, approach: float) -> None:
        T, euler = self.location(name, st)
        if approach:
            back = np.eye(4)
            back[2, 3] = -approach * MM
            T = T @ back
        T_base = self.frame @ T
        try:
            q = self.robot.inverse_kinematics(T_base, self.q)
        except OutOfWorkspace as exc:
            raise ArpsRuntimeError(
                f"{self.src}:{st.line}: {st.op} {name}: {exc} (in {st.text!r})"
            ) from exc
        self.q = np.asarray(q, dtype=float).ravel()
        base_euler = (
            euler
            if np.allclose(self.frame[:3, :3], np.eye(3))
            else inverse_euler_zyz(T_base[:3, :3], euler[0])
        )
        self.plan.motions.append(
            Motion(st.line, st.text, kind, name, T_base, tuple(base_euler), self.q)
        )

    def jump(self, label: int) -> None:
        body = self.program.programs[self.prog]
        self.pc = next(i for i, s in enumerate(body) if s.label == label)

    # -- instructions ----------------------------------------------------------------
    def locate(self, st: Statement) -> None:
        name, source = st.args
        self.locs[name] = self.location(source, st) if isinstance(source, str) else _pose(source)

    def shift(self, st: Statement) -> None:
        name, offset = st.args
        T, euler = self.location(name, st)
        T = T.copy()
        T[:3, 3] += np.asarray(offset) * MM
        self.locs[name] = (T, euler)

    def set_variable(self, st: Statement) -> None:
        name, expr = st.args
        self.variables[name] = self.value(expr, st)

    def go(self, st: Statement) -> None:
        self.move(st, "joint", st.args[0], 0.0)

    def gos(self, st: Statement) -> None:
        self.move(st, "straight", st.args[0], 0.0)

    def gonear(self, st: Statement) -> None:
        self.move(st, "joint", *st.args)

    def gosnear(self, st: Statement) -> None:
        self.move(st, "straight", *st.args)

    def gripper(self, st: Statement) -> None:
        _stopped_exactly(self.plan)
        self.plan.gripper.append((len(self.plan.motions) - 1, st.op.lower(), st.line))

    def call(self, st: Statement) -> None:
        self.stack.append((self.prog, self.pc))
        self.prog, self.pc = st.args[0], 0

    def return_from_call(self, st: Statement) -> None:
        if not self.stack:
            raise self.error(st, "RETURN without CALL")
        self.prog, self.pc = self.stack.pop()

    def jump_to_label(self, st: Statement) -> None:
        self.jump(st.args[0])

    def if_then(self, st: Statement) -> None:
        a, rel, b, label = st.args
        if _RELATIONS[rel](self.value(a, st), self.value(b, st)):
            self.jump(label)

    def halt(self, st: Statement) -> None:
        self.halted = True

    def here(self, st: Statement) -> None:
        T = np.linalg.solve(self.frame, self.robot.forward_kinematics(self.q))
        self.locs[st.args[0]] = (T, inverse_euler_zyz(T[:3, :3]))

    def lteach(self, st: Statement) -> None:
        if st.args[0] not in self.taught:
            raise self.error(st, f"LTEACH {st.args[0]}: no taught value; give it in .LOCATIONS")

    def set_frame(self, st: Statement) -> None:
        """The working frame of three points (origin, on the x axis, in the x-y plane)."""
        o, x, y = ((self.frame @ self.location(n, st)[0][:, 3])[:3] for n in st.args)
        ex = x - o
        if np.linalg.norm(ex) < 1e-9:
            raise self.error(st, "FRAME: origin and x point coincide")
        ex /= np.linalg.norm(ex)
        ez = np.cross(ex, y - o)
        if np.linalg.norm(ez) < 1e-9:
            raise self.error(st, "FRAME: the three points lie on one line")
        ez /= np.linalg.norm(ez)
        F = np.eye(4)
        F[:3, :3] = np.column_stack([ex, np.cross(ez, ex), ez])
        F[:3, 3] = o
        self.frame = F


#: What each instruction does (every opcode :func:`parse` accepts has one entry).
_EXECUTE = {
    "LOCATE": _Interpreter.locate,
    "SHIFT": _Interpreter.shift,
    "SET": _Interpreter.set_variable,
    "GO": _Interpreter.go,
    "GOS": _Interpreter.gos,
    "GONEAR": _Interpreter.gonear,
    "GOSNEAR": _Interpreter.gosnear,
    "OPEN": _Interpreter.gripper,
    "CLOSE": _Interpreter.gripper,
    "CALL": _Interpreter.call,
    "RETURN": _Interpreter.return_from_call,
    "JUMP": _Interpreter.jump_to_label,
    "IF": _Interpreter.if_then,
    "HALT": _Interpreter.halt,
    "HERE": _Interpreter.here,
    "LTEACH": _Interpreter.lteach,
    "FRAME": _Interpreter.set_frame,
}


def run(
    program: Program,
    robot: Any,
    q_start: Any = None,
    max_steps: int = 100_000,
) -> MotionPlan:
    """Execute ``program`` against ``robot`` (a :class:`~mbd.models.robots.RobotArm`).

    Parameters
    ----------
    q_start:
        Joint configuration at RUN (default: the robot's ``q_home``).
    max_steps:
        Statements executed before the run is declared an endless loop.
    """
    return _Interpreter(program, robot, q_start, max_steps).run()
