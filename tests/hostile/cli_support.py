"""Running ``mbd`` in this process and judging what it printed: one line per error."""

from __future__ import annotations

import contextlib
import io
import re
from dataclasses import dataclass

from mbd.cli import INTERNAL_ERROR, main

#: Exit statuses a command may end with: done, an error in the input (or a failed check),
#: a usage error, "not Gamma-stable" and "unknown" (gamma), interrupted.
ALLOWED_STATUS = {0, 1, 2, 3, 4, 130}


@dataclass
class Run:
    argv: list[str]
    status: int
    out: str
    err: str

    @property
    def errors(self) -> list[str]:
        return [ln for ln in self.err.splitlines() if re.match(r"mbd( \S+)?: error: ", ln)]


def run_mbd(*argv: str) -> Run:
    """``mbd ARGV`` through :func:`mbd.cli.main`, stdout and stderr captured."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(list(argv))
    return Run(list(argv), status, out.getvalue(), err.getvalue())


def assert_one_line_error(run: Run, *fragments: str, status: int = 1) -> str:
    """The run failed with ``status`` and exactly one error line holding every fragment."""
    assert "Traceback" not in run.err, run.err
    assert run.status == status, (run.argv, run.status, run.err)
    assert len(run.errors) == 1, (run.argv, run.err)
    line = run.errors[0]
    for text in fragments:
        assert text in line, (text, line)
    return line


def assert_well_behaved(run: Run) -> None:
    """What every run satisfies, whatever its arguments: a known status, no traceback, no
    internal error, and one error line exactly when it failed on its input."""
    assert "Traceback" not in run.err, (run.argv, run.err)
    assert run.status != INTERNAL_ERROR, (run.argv, run.err)
    assert run.status in ALLOWED_STATUS, (run.argv, run.status, run.err)
    if run.status == 2:  # usage error, or `mbd` without a command (help, no error line)
        assert len(run.errors) <= 1, (run.argv, run.err)
    elif run.status == 130:
        assert "interrupted" in run.err, (run.argv, run.err)
    elif run.errors:
        assert len(run.errors) == 1 and run.status == 1, (run.argv, run.status, run.err)
