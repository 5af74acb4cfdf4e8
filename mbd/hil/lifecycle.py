"""How the processes of a HIL session live and end with the command that started them.

``mbd hil`` on udp_multicast re-executes itself inside a private network namespace: the
command the user started (the *parent*, :func:`run_session_process`) waits for the
session (the *child*), which starts the target executable.  None of them may outlive
the command the user stopped or killed:

- the parent runs the session in a process group of its own, forwards the first SIGINT,
  SIGTERM or SIGHUP to it and waits for it to stop cleanly (a second signal kills it);
- the session asks the kernel for SIGTERM when its parent dies (``PR_SET_PDEATHSIG``,
  prctl(2)) and refuses to start when the parent is already gone (the request covers
  only a parent alive when it is made).  A session stopped that way ends as after
  Ctrl-C, with the end ``parent exited`` in its summary (:func:`parent_exited`);
- the target asks the kernel for the same on its own parent, the session
  (:class:`mbd.hil.session.TargetProcess`);
- a session killed by a signal it cannot handle (SIGKILL) writes nothing itself: the
  parent writes its ``summary.json`` (:func:`write_killed_summary`), from the recording
  directory the session announced when it opened it (:func:`announce_record_dir`).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from mbd.errors import MbdError
from mbd.process_lifetime import die_with_parent

__all__ = [
    "FORWARDED_SIGNALS",
    "PARENT_ENV",
    "STATUS_ENV",
    "ParentExited",
    "announce_record_dir",
    "die_with_parent",
    "parent_exited",
    "run_session_process",
    "signal_exit_code",
    "watch_parent",
    "write_killed_summary",
]

PARENT_ENV = "MBD_HIL_PARENT_PID"  # the pid of the parent, for the session to check
STATUS_ENV = "MBD_HIL_STATUS_FILE"  # where the session writes its recording directory
FORWARDED_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class ParentExited(MbdError):
    """The command that started this session exited before the session began."""


def watch_parent() -> None:
    """In a session started by :func:`run_session_process`: die with the parent.

    Raises
    ------
    ParentExited
        When the parent is gone already.
    """
    parent = os.environ.get(PARENT_ENV)
    if parent is None:
        return
    die_with_parent(signal.SIGTERM)
    if os.getppid() != int(parent):  # it died before the request: no signal will come
        raise ParentExited(f"the command that started this session (pid {parent}) has exited")


def parent_exited() -> bool:
    """True in a session whose parent (see :func:`watch_parent`) has died."""
    parent = os.environ.get(PARENT_ENV)
    return parent is not None and os.getppid() != int(parent)


def announce_record_dir(path: str | Path) -> None:
    """Tell the parent where this session records (it writes the summary of a session
    killed by SIGKILL there)."""
    status = os.environ.get(STATUS_ENV)
    if status:
        with contextlib.suppress(OSError):
            Path(status).write_text(str(Path(path).resolve()))


def signal_exit_code(sig: int) -> int:
    """The shell's exit status of a process ended by signal ``sig`` (128 + N)."""
    return 128 + int(sig)


def write_killed_summary(record_dir: Path, sig: int) -> Path:
    """The ``summary.json`` of a session killed by ``sig`` before it could write its own."""
    name = signal.Signals(sig).name
    summary = {
        "exit_reason": "killed",
        "completed": False,
        "ended": {
            "how": "killed",
            "signal": name,
            "detail": f"the session process was killed by {name} and wrote no summary; "
            "the recording holds everything up to its last flush",
        },
        "exit_code": {"value": signal_exit_code(sig), "meaning": f"killed by {name}"},
        "record_dir": str(record_dir),
    }
    path = record_dir / "summary.json"
    path.write_text(json.dumps(summary, indent=1) + "\n")
    return path


def run_session_process(cmd: Sequence[str], env: Mapping[str, str]) -> int:
    """Run the session command ``cmd`` as the parent described in the module docstring;
    its exit status (128 + N when a signal N ended it)."""
    with tempfile.TemporaryDirectory(prefix="mbd_hil_") as tmp:
        status = Path(tmp) / "record_dir"
        child_env = {**env, PARENT_ENV: str(os.getpid()), STATUS_ENV: str(status)}
        proc = subprocess.Popen(list(cmd), env=child_env, start_new_session=True)
        forwarded: list[int] = []

        def forward(signum, frame) -> None:
            # the first signal asks the session to stop cleanly; a second one insists
            with contextlib.suppress(ProcessLookupError):
                if forwarded:
                    proc.kill()
                else:
                    proc.send_signal(signum)
            forwarded.append(signum)

        old = {sig: signal.signal(sig, forward) for sig in FORWARDED_SIGNALS}
        try:
            code = proc.wait()
        finally:
            for sig, handler in old.items():
                signal.signal(sig, handler)
        if code >= 0:
            return code
        sig = -code
        record_dir = status.read_text() if status.exists() else None
        if record_dir and not (Path(record_dir) / "summary.json").exists():
            with contextlib.suppress(OSError):
                write_killed_summary(Path(record_dir), sig)
        return signal_exit_code(sig)
