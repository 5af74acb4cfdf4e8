"""Every exception class of mbd has its own name (issue 16: one error family, no class
defined twice), so a message, a traceback or an ``except`` clause names one thing."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import mbd

PACKAGE = Path(mbd.__file__).parent


def _exception_classes() -> dict[str, list[str]]:
    """Class name -> the modules that define it, for classes named ``*Error``,
    ``*Exception`` or deriving from a class so named (read from the source, not imported)."""
    found: dict[str, list[str]] = defaultdict(list)
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if not isinstance(node, ast.ClassDef):
                continue
            bases = [
                b.id if isinstance(b, ast.Name) else getattr(b, "attr", "") for b in node.bases
            ]
            if node.name.endswith(("Error", "Exception")) or any(
                b.endswith(("Error", "Exception", "Interrupt")) for b in bases
            ):
                found[node.name].append(str(path.relative_to(PACKAGE.parent)))
    return found


def test_the_scan_sees_the_error_classes():
    classes = _exception_classes()
    assert {"MbdError", "ModelError", "SimulationError", "ChatteringError"} <= set(classes)


def test_no_exception_class_name_is_defined_twice():
    twice = {name: where for name, where in _exception_classes().items() if len(where) > 1}
    assert not twice, f"exception classes defined more than once: {twice}"
