"""The Dask client of a user's ``--scheduler`` address, with errors that name it.

SIL sweeps and Gamma grids run on a Dask cluster when given a scheduler address; both
connect through :func:`connect`, so a missing ``distributed`` package, a malformed address
and a scheduler that does not answer are one :class:`SchedulerError` each, not a
traceback from inside Dask.
"""

from __future__ import annotations

from typing import Any

from mbd.errors import MbdError

__all__ = ["SchedulerError", "connect", "require_distributed"]


class SchedulerError(MbdError):
    """A Dask scheduler that cannot be used; the message names its address."""


def require_distributed(address: str) -> None:
    """Raise unless Dask's ``distributed`` package can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise SchedulerError(
            f"Dask scheduler {address}: Dask's distributed package is not installed; install "
            "it (pip install 'dask[distributed]', the 'dist' extra of mbd) or run without a "
            "scheduler"
        ) from None


def connect(address: str) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address`` (``tcp://HOST:PORT``)."""
    require_distributed(address)
    from distributed import Client

    try:
        return Client(address)
    except (ValueError, OSError) as exc:  # a malformed address, nobody answering there
        raise SchedulerError(
            f"Dask scheduler {address}: cannot reach it ({exc}); give its address as "
            "tcp://HOST:PORT and check that it runs"
        ) from None
