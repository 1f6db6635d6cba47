"""ns-granular: the free shear state of freely cooling granular gases.

Subpackages and modules
-----------------------
scene
    The physical set-up of a run (gas, box, initial condition), derived once.
transport
    Navier-Stokes transport coefficients of inelastic hard disks and spheres (Appendix A).
theory
    Linear stability of the homogeneous cooling state and the small-amplitude free
    shear state (section III of Brey, Ruiz-Montero & Dominguez).
schemes, pde
    Spatial discretisations and the rescaled Navier-Stokes equations (py-pde).
evolve, steady
    Time integration; Newton's method and continuation.
results
    The result contract every run returns.
units
    Mean free path, the scaled length l and the time scales s, tau, t.
"""

from __future__ import annotations

from functools import cache

__all__ = ["__version__"]


@cache
def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ns-granular")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "0+unknown"


def __getattr__(name: str) -> str:
    # the version is looked up on first use: importlib.metadata costs 70 ms at start-up
    if name == "__version__":
        return _version()
    msg = f"module {__name__!r} has no attribute {name!r}"
    raise AttributeError(msg)
