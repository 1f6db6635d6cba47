"""Benchmark: what a time integration compiles, call after call in one process.

The right-hand side is the scheme's cached kernel, called directly, and the fixed-step
stepper (``ns_granular.navier_stokes.stepping``) takes the time step, box and parameters
at run time: numba compiles it once per kernel and process.  The first call pays that
compilation (and loads the cached kernels); a repeat, a new scene (other alpha, L/L_c
and grid) and the 2D box (the same spectral kernel) compile nothing.  Each line is the
median wall time of a short run (s = 20) over ``--repeats`` calls; the first is one call.

Command::

    python benchmarks/evolve_repeat.py            # about 10 s
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time

from ns_granular.core.scene import Scene
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve

S_MAX = 20.0
#: (label, scene, geometry, grid), timed in this order.
CASES = (
    ("repeat, 1D", Scene(0.95, 2, L_over_Lc=1.2), "1d", 15),
    ("new scene, 1D", Scene(0.9, 2, L_over_Lc=1.3), "1d", 21),
    ("2D box", Scene(0.95, 2, L_over_Lc=1.2), "2d", 9),
)


def _wall(scene: Scene, geometry: str, grid: int) -> float:
    t0 = time.perf_counter()
    evolve(EvolveConfig(scene, geometry=geometry, grid=grid, s_max=S_MAX))
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--repeats", type=int, default=3, help="calls per case (default 3)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    first = _wall(*CASES[0][1:])
    print(f"first call, 1D grid {CASES[0][3]}, s_max {S_MAX:g}: {first:.2f} s")
    for label, scene, geometry, grid in CASES:
        walls = [_wall(scene, geometry, grid) for _ in range(args.repeats)]
        print(f"{label}, grid {grid}: {statistics.median(walls):.3f} s (median)")


if __name__ == "__main__":
    main()
