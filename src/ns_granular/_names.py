"""Registry names for the command line's help, importable without numba or py-pde.

``tests/ns_granular/test_cli.py`` checks that these equal the registries' keys.
"""

from __future__ import annotations

SCHEME_NAMES = ("fd2", "spectral")
SOLVER_NAMES = ("euler", "euler-adaptive", "implicit", "rk4", "rk45-adaptive", "scipy-bdf")
GEOMETRY_NAMES = ("1d", "2d")
COEFFICIENT_NAMES = ("elastic", "granular")
COLLISION_NAMES = ("cell", "nearest")
ROUNDING_NAMES = ("carry", "poisson", "random")
RHEOLOGY_NAMES = ("burnett", "maxwell", "newtonian")
