"""Registries of interchangeable parts (schemes, solvers, coefficient sets, closures...).

Every registry is built by :func:`registry` from the names in
:mod:`ns_granular.core.names`, and every lookup goes through :func:`lookup`, whose error
lists the registered names.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TypeVar

__all__ = ["lookup", "registry"]

V = TypeVar("V")


def registry(kind: str, names: tuple[str, ...], entries: Mapping[str, V]) -> dict[str, V]:
    """The registry of ``entries``, checked to hold exactly ``names``.

    Raises
    ------
    RuntimeError
        At import, when the entries and the names in :mod:`ns_granular.core.names`
        differ (a part registered without its name, or the reverse).
    """
    if sorted(entries) != sorted(names):
        msg = (
            f"the {kind} registry holds {sorted(entries)} but ns_granular.core.names "
            f"lists {sorted(names)}: register the part and its name together"
        )
        raise RuntimeError(msg)
    return dict(entries)


def lookup(registry: Mapping[str, V], name: str, kind: str) -> V:
    """``registry[name]``, or a ValueError that lists the registered names."""
    try:
        return registry[name]
    except (KeyError, TypeError):
        msg = f"unknown {kind} {name!r}; registered: {sorted(registry)}"
        raise ValueError(msg) from None
