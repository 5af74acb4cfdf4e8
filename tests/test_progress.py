"""Progress lines: on a terminal only, throttled, ended with a newline."""

import io

import pytest

from mbd.progress import Progress

pytestmark = pytest.mark.hostile


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_is_shown_on_a_terminal_and_never_in_a_pipe():
    tty = Terminal()
    bar = Progress(10.0, "simulate lag", unit="s", stream=tty, after=0.0)
    bar.update(5.0)
    bar.update(6.0)  # within half a second of the last line: not printed
    bar.close()
    text = tty.getvalue()
    assert text.count("\r") == 1 and "simulate lag: 5 / 10 s (50.0 %)" in text
    assert "(Ctrl-C stops)" in text and text.endswith("\n")
    pipe = io.StringIO()
    bar = Progress(10.0, "simulate lag", stream=pipe, after=0.0)
    bar.update(5.0)
    bar.close()
    assert pipe.getvalue() == ""
