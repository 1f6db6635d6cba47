"""Name lookup shared by the registries of the package (schemes, solvers, coefficients...)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TypeVar

V = TypeVar("V")


def lookup(registry: Mapping[str, V], name: str, kind: str) -> V:
    """``registry[name]``, or a ValueError that lists the registered names."""
    try:
        return registry[name]
    except (KeyError, TypeError):
        msg = f"unknown {kind} {name!r}; registered: {sorted(registry)}"
        raise ValueError(msg) from None
