"""The layer contracts of docs/DESIGN.md (``[tool.importlinter]`` in pyproject.toml) hold,
and they fail when a layer is crossed: each crossing below is added to a copy of
``mbd/`` and ``lint-imports`` (import-linter, a second party's import graph) must report
it, so the check run by ``.ci/run`` cannot pass by checking nothing."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mbd.catalog import CATALOG

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")
CONFIG = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]


def layer_of(module: str) -> int:
    """Index of the layer of ``mbd.<name>...`` in the contract (0 is the top)."""
    layers = next(c for c in CONFIG["contracts"] if c["type"] == "layers")["layers"]
    name = module.split(".")[1]
    names = [{n.strip(" ()") for n in layer.replace(":", "|").split("|")} for layer in layers]
    return next(i for i, layer in enumerate(names) if name in layer)


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` on the package ``mbd`` found under ``root``."""
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-logo", "--no-cache", str(root / "pyproject.toml")],
        cwd=root,
        env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin", "COLUMNS": "300"},
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture(scope="module")
def copy(tmp_path_factory) -> Path:
    """The Python files of ``mbd/`` and the contracts, away from the installed package."""
    root = tmp_path_factory.mktemp("layers")
    shutil.copy(ROOT / "pyproject.toml", root)
    shutil.copytree(
        ROOT / "mbd",
        root / "mbd",
        ignore=lambda d, names: (
            [n for n in names if not (n.endswith(".py") or Path(d, n).is_dir())] + ["__pycache__"]
        ),
    )
    return root


def broken(done: subprocess.CompletedProcess) -> set[str]:
    """Ids of the contracts that ``lint-imports`` reported broken."""
    return {c["id"] for c in CONFIG["contracts"] if f"{c['name']} BROKEN" in done.stdout}


def test_the_repository_keeps_every_contract(copy):
    done = lint_imports(copy)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"Contracts: {len(CONFIG['contracts'])} kept, 0 broken." in done.stdout
    assert f"Analyzed {sum(1 for _ in (ROOT / 'mbd').rglob('*.py'))} files" in done.stdout


CROSSINGS = [
    # (module, line added, the contracts it breaks, what lint-imports must report)
    ("system.py", "import mbd.simulation", {"layers"}, "mbd.system -> mbd.simulation"),
    ("models/dc_motor.py", "import mbd.analysis.gamma", {"layers"}, "mbd.models.dc_motor ->"),
    # analysis and planning are independent; analysis reads models only as a System
    ("analysis/routh.py", "import mbd.planning.grid", {"layers", "system"}, "mbd.planning.grid"),
    ("codegen/names.py", "import mbd.sil.compare", {"layers"}, "mbd.codegen.names -> mbd.sil"),
    # codegen is above models, yet reads only the IR
    ("codegen/names.py", "import mbd.models.dc_motor", {"system"}, "mbd.codegen.names ->"),
    # a stage uses the API of mbd.codegen, not its modules
    ("sil/runner.py", "import mbd.codegen.kernels", {"generated-code"}, "mbd.codegen.kernels"),
    # a stage's command parses its arguments with mbd.arguments, not with the `mbd` command
    ("sil/cli.py", "import mbd.cli", {"layers"}, "mbd.sil.cli -> mbd.cli"),
    ("codegen/cli.py", "import mbd.cli", {"layers"}, "mbd.codegen.cli -> mbd.cli"),
    # the analysis lies below the catalog; only the command of `mbd gamma` loads models
    ("analysis/gamma.py", "import mbd.catalog", {"layers"}, "mbd.analysis.gamma -> mbd.catalog"),
    ("gamma_cli.py", "import mbd.codegen", {"layers"}, "mbd.gamma_cli -> mbd.codegen"),
    # the argument parsers lie below every stage
    ("arguments.py", "import mbd.simulation", {"layers"}, "mbd.arguments -> mbd.simulation"),
]


@pytest.mark.parametrize(("module", "line", "contracts", "report"), CROSSINGS)
def test_a_crossing_breaks_the_contract(copy, module, line, contracts, report):
    path = copy / "mbd" / module
    original = path.read_text()
    path.write_text(f"{original}\n{line}  # added by tests/test_layers.py\n")
    try:
        done = lint_imports(copy)
    finally:
        path.write_text(original)
    assert done.returncode == 1, done.stdout + done.stderr
    assert broken(done) == contracts, done.stdout
    assert report in done.stdout, done.stdout


def test_no_contract_lists_exceptions():
    """Model loading (mbd.catalog.load_model) and the shared arguments (mbd.arguments) lie
    below every stage's command, so no contract needs ``ignore_imports`` (issue 16)."""
    for contract in CONFIG["contracts"]:
        assert not contract.get("ignore_imports"), (contract["id"], contract["ignore_imports"])
    layers = next(c for c in CONFIG["contracts"] if c["type"] == "layers")
    assert layer_of("mbd.catalog") > layer_of("mbd.gamma_cli")
    assert layer_of("mbd.arguments") > max(
        layer_of(m) for m in ("mbd.analysis", "mbd.planning", "mbd.models", "mbd.simulation")
    ), layers["layers"]


def test_a_module_without_a_layer_breaks_the_contract(copy):
    new = copy / "mbd" / "unplaced.py"
    new.write_text('"""A module the layers do not name."""\n')
    try:
        done = lint_imports(copy)
    finally:
        new.unlink()
    assert done.returncode == 1, done.stdout + done.stderr
    assert broken(done) == {"layers"}, done.stdout
    assert "mbd.unplaced" in done.stdout


@pytest.mark.parametrize("name", sorted(CATALOG))
def test_the_catalog_names_only_models_of_the_layers_below_it(name):
    """The catalog imports its factories by name, unseen by lint-imports: each one's
    module must still lie below the catalog, so ``mbd.catalog.load`` obeys the layers."""
    module = CATALOG[name].factory.split(":")[0]
    assert layer_of(module) > layer_of("mbd.catalog"), f"{name}: {module}"
