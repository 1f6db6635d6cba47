"""Benchmark: the first and the repeated time integration of one scene in one process.

A run compiles its right-hand side and py-pde's stepper.  The right-hand side is kept
per kernel, grid, box and parameters (``ns_granular.navier_stokes.pde``), so a repeat on
the same scene (a sweep's seeds, a study's second call) compiles only the stepper.  It
prints the wall time of each call of a short run (s = 20) in 1D and 2D; the first call
also loads the cached kernels.

Command::

    python benchmarks/evolve_repeat.py            # about 40 s
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time

from ns_granular.core.scene import Scene
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve

#: (geometry, grid) of the timed runs.
CASES = (("1d", 15), ("2d", 9))
S_MAX = 20.0


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--repeats", type=int, default=3, help="calls per case (default 3)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    scene = Scene(0.95, 2, L_over_Lc=1.2)
    for geometry, grid in CASES:
        walls = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            evolve(EvolveConfig(scene, geometry=geometry, grid=grid, s_max=S_MAX))
            walls.append(time.perf_counter() - t0)
        repeat = statistics.median(walls[1:]) if len(walls) > 1 else float("nan")
        print(
            f"{geometry}, grid {grid}, s_max {S_MAX:g}: first {walls[0]:.2f} s, "
            f"repeat (median) {repeat:.2f} s"
        )


if __name__ == "__main__":
    main()
