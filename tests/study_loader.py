"""Import a script of ``studies/`` or ``benchmarks/`` as a module (scripts, not packages)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

STUDIES = Path(__file__).resolve().parents[1] / "studies"
BENCHMARKS = STUDIES.parent / "benchmarks"


def load_study(name: str) -> ModuleType:
    """The module ``studies/<name>.py``.

    It is in ``sys.modules`` only while it executes, where
    dataclasses look their module up; afterwards it is not, so that dask's workers
    receive its functions by value, as when the script runs as ``__main__``."""
    return _load(STUDIES / f"{name}.py", name)


def load_benchmark(name: str) -> ModuleType:
    """The module ``benchmarks/<name>.py`` (as :func:`load_study`)."""
    return _load(BENCHMARKS / f"{name}.py", name)


def _load(path: Path, name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules[spec.name]
    return module
