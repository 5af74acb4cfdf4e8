"""Where the Modelica Standard Library and its reference results are: only through the
environment (the project ships neither).

- ``MBD_MSL_PATH``: the MSL 4.1.0 folder (it holds ``Modelica/package.mo``);
- ``MBD_MSL_REFERENCE``: the Modelica Association's reference results (it holds
  ``Modelica/.../comparisonSignals.txt``);
- ``MBD_REQUIRE_MSL=1``: a test that needs them fails instead of being skipped (CI).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def _folder(variable: str, marker: str) -> Path:
    value = os.environ.get(variable, "")
    path = Path(value) if value else None
    if path is not None and (path / marker).exists():
        return path
    reason = (
        f"{variable} is not set" if not value else f"{variable}={value} has no {marker}"
    ) + f" (the folder with {marker})"
    if os.environ.get("MBD_REQUIRE_MSL") == "1":
        pytest.fail(f"MBD_REQUIRE_MSL=1 but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def msl_path() -> Path:
    """The MSL 4.1.0 folder (a Modelica path entry)."""
    return _folder("MBD_MSL_PATH", "Modelica/package.mo")


@pytest.fixture(scope="session")
def msl_reference() -> Path:
    """The folder of the Association's reference results."""
    return _folder("MBD_MSL_REFERENCE", "Modelica")
