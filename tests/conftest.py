"""How the suite shares two workers (``.ci/run``: pytest-xdist, ``-n 2 --dist loadgroup``).

Every test joins one xdist group, and a group runs on one worker, test after test:

- ``serial``: the tests that must not run at the same time as each other.  Those marked
  ``netns`` (sessions in private network namespaces; tests/hil runs all of them in one
  namespace, started by the first), every test of :data:`SERIAL_DIRECTORIES` (HIL sessions
  and real-time targets paced by the wall clock, SCHED_FIFO, signals to process trees) and
  every test marked ``serial`` elsewhere.  They share one worker while the other runs the
  rest, so no two of them compete for the CPU or the scheduler's real-time class.
- otherwise its file: a module's tests stay together, so its module-scoped fixtures
  (compiled FMUs, built targets, simulated trajectories) are built once, not on both workers.

Without xdist (``pytest`` alone, the namespace re-runs) the groups change nothing.
"""

from __future__ import annotations

from pathlib import Path

import pytest

__all__ = ["SERIAL_DIRECTORIES"]

#: test directories (under tests/) whose tests all join the serial group
SERIAL_DIRECTORIES = ("hil", "targets")

_TESTS = Path(__file__).parent


def _is_serial(item: pytest.Item) -> bool:
    if item.get_closest_marker("netns") or item.get_closest_marker("serial"):
        return True
    return any(item.path.is_relative_to(_TESTS / d) for d in SERIAL_DIRECTORIES)


@pytest.hookimpl(trylast=True)  # after deselection: only the tests that run
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Put each test in the ``serial`` group or in the group of its file."""
    for item in items:
        if _is_serial(item):
            item.add_marker(pytest.mark.serial)
            item.add_marker(pytest.mark.xdist_group("serial"))
        else:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
