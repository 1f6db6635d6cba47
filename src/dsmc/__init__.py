"""dsmc: direct simulation Monte Carlo of inelastic hard disks and spheres (numba)."""

from __future__ import annotations
