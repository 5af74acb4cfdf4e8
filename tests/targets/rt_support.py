"""Small test controllers of the POSIX target tests (importable from the test modules)."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

import mbd
from mbd.system import Discrete, Parameter, Signal, System

__all__ = [
    "USER_DBC",
    "Peer",
    "build_from_copy",
    "copy_with_backend",
    "pi_controller",
    "read_log",
    "reference_outputs",
    "start_target",
    "wide_controller",
]

# A user DBC for the PI controller of conftest: scaled integers, classic CAN, a Motorola
# signal and one signal that is not the controller's.
USER_DBC = """VERSION ""
NS_ :
BS_:
BU_: plant pi

BO_ 16 sensors: 8 plant
 SG_ r : 0|16@1- (0.001,0) [-32|32] "rad" pi
 SG_ y : 16|16@1- (0.001,0) [-10|10] "rad" pi
 SG_ status : 32|8@1+ (1,0) [0|255] "" pi

BO_ 17 commands: 8 pi
 SG_ u : 7|16@0- (0.0002,0) [-5|5] "N m" plant
"""


def wide_controller(n_in: int, n_out: int, Ts: float = 0.001) -> System:
    """A static gain controller with many I/O: out_j = sum of the inputs times (j + 1)."""
    u = [ca.SX.sym(f"in{i}") for i in range(n_in)]
    total = sum(u[1:], u[0])
    ctrl = Discrete.from_sx(
        Ts=Ts,
        states=[],
        inputs=[Signal(f"in{i}") for i in range(n_in)],
        outputs=[Signal(f"out{j}") for j in range(n_out)],
        z=[],
        u=u,
        p=[],
        z_next=[],
        y=[(j + 1) * total for j in range(n_out)],
    )
    return System("wide", discrete=ctrl)


def pi_controller(Ts: float = 0.01) -> System:
    """A discrete PI controller: u = Kp (r - y) + Ki z, z+ = z + Ts (r - y)."""
    r, y, z, kp, ki = (ca.SX.sym(n) for n in ("r", "y", "z", "Kp", "Ki"))
    e = r - y
    ctrl = Discrete.from_sx(
        Ts=Ts,
        states=[Signal("integral", unit="rad s")],
        inputs=[
            Signal("r", unit="rad", description="reference"),
            Signal("y", unit="rad", min=-10.0, max=10.0, description="measured angle"),
        ],
        outputs=[Signal("u", unit="N m", min=-5.0, max=5.0, safe=0.25, description="torque")],
        z=z,
        u=[r, y],
        p=[kp, ki],
        z_next=z + Ts * e,
        y=kp * e + ki * z,
    )
    return System(
        "pi",
        parameters=[Parameter("Kp", 2.0, unit="N m/rad"), Parameter("Ki", 0.5)],
        discrete=ctrl,
        description="PI test controller",
    )


def limited_pi() -> System:
    """The PI controller of rt_support with limits on its gains: Kp in [0, 10], Ki in [0, 5]."""
    r, y, z, kp, ki = (ca.SX.sym(n) for n in ("r", "y", "z", "Kp", "Ki"))
    e = r - y
    ctrl = Discrete.from_sx(
        Ts=0.01,
        states=[Signal("integral", unit="rad s")],
        inputs=[Signal("r", unit="rad"), Signal("y", unit="rad", min=-10.0, max=10.0)],
        outputs=[Signal("u", unit="N m", min=-50.0, max=50.0, safe=0.25)],
        z=z,
        u=[r, y],
        p=[kp, ki],
        z_next=z + 0.01 * e,
        y=kp * e + ki * z,
    )
    return System(
        "pix",
        parameters=[
            Parameter("Kp", 2.0, unit="N m/rad", min=0.0, max=10.0),
            Parameter("Ki", 0.5, min=0.0, max=5.0),
        ],
        discrete=ctrl,
    )


class Peer:
    """A python-can peer on the target's bus, encoding and decoding through the DBC."""

    def __init__(self, bus, db):
        self.bus, self.db = bus, db

    def send(self, name: str, **values: float) -> None:
        import can

        msg = self.db.get_message_by_name(name)
        self.bus.send(
            can.Message(
                arbitration_id=msg.frame_id,
                data=msg.encode(values, scaling=True, strict=False),
                is_fd=msg.is_fd,
                is_extended_id=msg.is_extended_frame,
            )
        )

    def send_raw(self, arbitration_id: int, data: bytes, **kw) -> None:
        import can

        self.bus.send(can.Message(arbitration_id=arbitration_id, data=data, **kw))

    def recv(self, name: str, timeout: float = 2.0) -> dict[str, float] | None:
        """The next frame ``name`` decoded, skipping others; None on timeout."""
        frame_id = self.db.get_message_by_name(name).frame_id
        end = time.monotonic() + timeout
        while (left := end - time.monotonic()) > 0:
            m = self._recv(left)
            if m is not None and m.arbitration_id == frame_id:
                return self.db.decode_message(frame_id, m.data, decode_choices=False)
        return None

    def _recv(self, timeout: float):
        import can

        try:
            return self.bus.recv(timeout)
        except can.CanOperationError:  # a malformed datagram a test sent on purpose
            return None

    def drain(self, seconds: float = 0.1) -> None:
        """Discard what arrives during ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self._recv(0.01)


def start_target(exe: Path, *args: str, ready_timeout: float = 30.0) -> subprocess.Popen:
    """Start the executable and wait for its ``ready`` line on stderr."""
    proc = subprocess.Popen(
        [str(exe), *args], stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    end = time.monotonic() + ready_timeout
    lines = []
    while time.monotonic() < end:
        line = proc.stderr.readline()
        if not line:
            break
        lines.append(line)
        if ": ready" in line:
            proc.startup = "".join(lines)  # what it printed before (warnings)
            return proc
    proc.kill()
    raise AssertionError(f"{exe.name} did not get ready: {''.join(lines)}")


def reference_outputs(system, inputs: list[list[float]]) -> list[float]:
    """u_k of the model for the input sequence: y = G(z, u, p); z = F(z, u, p).

    The bus carries u within its declared range [min, max] (the target saturates there).
    """
    d = system.discrete
    z, p, out = d.x0, system.p0, []
    lo, hi = d.outputs[0].min, d.outputs[0].max
    for u in inputs:
        out.append(min(max(float(d.G(z, u, p)[0]), lo), hi))
        z = np.array(d.F(z, u, p)).ravel()
    return out


def read_log(path) -> list[dict[str, float]]:
    with open(path) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def copy_with_backend(root: Path, c_file: str, c_source: str, entry: str) -> Path:
    """A copy of the ``mbd`` package under ``root / "pkg"`` with one more CAN backend and
    nothing else changed: ``c_source`` as ``targets/posix/<c_file>`` beside the shipped
    backends and ``entry`` (a ``BusBackend(...)`` call) appended to ``BUS_BACKENDS``.

    Returns the copy's ``mbd`` directory (its parent goes on ``PYTHONPATH``).
    """
    package = root / "pkg" / "mbd"
    shutil.copytree(
        Path(mbd.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__")
    )
    (package / "targets" / "posix" / c_file).write_text(c_source)
    registry = package / "targets" / "posix" / "backends.py"
    text = registry.read_text()
    registry.write_text(text.rstrip().removesuffix(")") + f"    {entry},\n)\n")
    return package


def build_from_copy(
    package: Path, system: str, out: Path, *, imports: str = "", path: tuple[Path, ...] = ()
) -> tuple[Path, Path]:
    """Build the POSIX target of ``system`` (a Python expression, after ``imports``) into
    ``out`` in a fresh interpreter that imports ``mbd`` from ``package`` (and modules
    from ``path``).

    Returns the ``mbd`` package that interpreter imported and the executable it built.
    """
    script = (
        f"import sys, mbd\n{imports}"
        "from mbd.targets.posix.build import build\n"
        "print(mbd.__file__)\n"
        f"print(build({system}, sys.argv[1]).executable)\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(map(str, (package.parent, *path)))}
    built = subprocess.run(
        [sys.executable, "-c", script, str(out)],
        capture_output=True,
        text=True,
        env=env,
        cwd=out.parent,
        timeout=600,
    )
    assert built.returncode == 0, built.stderr
    lines = built.stdout.splitlines()
    return Path(lines[0]), Path(lines[-1])
