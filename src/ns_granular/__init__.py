"""ns-granular: the free shear state of freely cooling granular gases.

Subpackages and modules
-----------------------
transport
    Navier-Stokes transport coefficients of inelastic hard disks and spheres (Appendix A).
theory
    Linear stability of the homogeneous cooling state and the small-amplitude free
    shear state (section III of Brey, Ruiz-Montero & Dominguez).
units
    Mean free path, the scaled length l and the time scales s, tau, t.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ns-granular")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = ["__version__"]
