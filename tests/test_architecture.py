"""The shape of the code: one-way imports between layers, and no reaching into privates.

The layer contracts live in ``pyproject.toml`` (``[tool.importlinter]``); this test runs
them, so that a default test run fails on an upward import.  The privacy check walks the
syntax trees of the library, the tests, the studies and the benchmarks: what one module
needs from another goes through that module's public names.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECKED = ("src", "tests", "studies", "benchmarks")
#: Private names of other libraries that the project reads on purpose: argparse has no
#: public walk over its subcommands and options (the help test needs one), and its help
#: formatter hook is the one way to show defaults.
THIRD_PARTY_PRIVATES = {
    "_actions",
    "_SubParsersAction",
    "_HelpAction",
    "_get_formatter",
    "_get_help_string",
}


def _sources() -> list[Path]:
    return sorted(p for d in CHECKED for p in (ROOT / d).rglob("*.py"))


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def private_uses(source: str) -> list[str]:
    """Imports of private names from other modules, and private attributes read off
    anything but ``self`` or ``cls``, each as ``"line: text"``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            found += [f"{node.lineno}: import {a.name}" for a in node.names if _is_private(a.name)]
        elif (
            isinstance(node, ast.Attribute)
            and _is_private(node.attr)
            and node.attr not in THIRD_PARTY_PRIVATES
        ):
            owner = node.value
            if not (isinstance(owner, ast.Name) and owner.id in ("self", "cls")):
                found.append(f"{node.lineno}: {ast.unparse(node)}")
    return found


def test_privacy_check_finds_private_uses() -> None:
    assert private_uses("from m import _a, b\nx = y._z\nself._w = 1\nq.__class__") == [
        "1: import _a",
        "2: y._z",
    ]


@pytest.mark.parametrize("path", _sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_private_access_across_modules(path: Path) -> None:
    uses = private_uses(path.read_text())
    assert not uses, f"{path.relative_to(ROOT)} uses private names: {uses}"


def test_import_layers_hold() -> None:
    lint = Path(sys.executable).with_name("lint-imports")
    result = subprocess.run(
        [str(lint), "--config", str(ROOT / "pyproject.toml")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr


#: The roots whose lazy exports (``ns_granular.solve``, ``dsmc.measure_shear``) would hide
#: an import from import-linter: a model or core module must name the defining module.
LAZY_ROOTS = ("ns_granular", "dsmc")


def root_package_uses(source: str) -> list[str]:
    """Imports of a lazy root package itself (``import ns_granular``, ``from dsmc import
    x``): what they reach is decided at run time, out of the layer contracts' sight."""
    uses = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            uses += [f"{node.lineno}: import {a.name}" for a in node.names if a.name in LAZY_ROOTS]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module in LAZY_ROOTS:
            uses.append(f"{node.lineno}: from {node.module} import ...")
    return uses


def test_root_package_check_finds_root_imports() -> None:
    source = (
        "import ns_granular\nfrom dsmc import measure_shear\nfrom ns_granular.core import scene\n"
    )
    assert root_package_uses(source) == ["1: import ns_granular", "2: from dsmc import ..."]


@pytest.mark.parametrize(
    "path",
    sorted(
        p
        for p in (ROOT / "src").rglob("*.py")
        if "app" not in p.relative_to(ROOT / "src").parts and p.name != "__init__.py"
    ),
    ids=lambda p: str(p.relative_to(ROOT)),
)
def test_models_and_core_name_no_lazy_root_export(path: Path) -> None:
    uses = root_package_uses(path.read_text())
    assert not uses, f"{path.relative_to(ROOT)} imports a lazy root package: {uses}"


def model_name_comparisons(source: str) -> list[str]:
    """Comparisons of a value with a registered model's name (``x == "dsmc"``,
    ``x in ("paper", "wnl")``), by line."""
    from ns_granular.core.names import SOLVE_MODEL_NAMES

    def names_in(node: ast.expr) -> list[str]:
        if isinstance(node, ast.Constant) and node.value in SOLVE_MODEL_NAMES:
            return [node.value]
        if isinstance(node, ast.Tuple | ast.List | ast.Set):
            return [n for e in node.elts for n in names_in(e)]
        if isinstance(node, ast.JoinedStr):  # f"evolve-{...}" compared whole
            return [
                str(v.value)
                for v in node.values
                if isinstance(v, ast.Constant)
                and any(m.startswith(str(v.value)) for m in SOLVE_MODEL_NAMES)
            ]
        return []

    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            for side in (node.left, *node.comparators):
                found += [f"line {node.lineno}: {n!r}" for n in names_in(side)]
    return found


def test_model_name_check_finds_comparisons() -> None:
    assert model_name_comparisons('if m == "dsmc": pass') == ["line 1: 'dsmc'"]
    assert model_name_comparisons('ok = name in ("paper", "x")') == ["line 1: 'paper'"]
    assert model_name_comparisons('get_model("dsmc")') == []


@pytest.mark.parametrize(
    "path",
    sorted((ROOT / "src" / "ns_granular" / "app").rglob("*.py")),
    ids=lambda p: str(p.relative_to(ROOT)),
)
def test_the_application_never_compares_model_names(path: Path) -> None:
    """solve, the sweeps and the command line know models only through the registry
    and the Model interface: behaviour that depends on the model is the model's."""
    assert model_name_comparisons(path.read_text()) == []
