"""The installed version of ns-granular, looked up once (importlib.metadata is slow to load)."""

from __future__ import annotations

from functools import cache

__all__ = ["version"]


@cache
def version() -> str:
    """The distribution's version, or ``0+unknown`` when run from an uninstalled tree."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as _dist_version

    try:
        return _dist_version("ns-granular")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "0+unknown"
