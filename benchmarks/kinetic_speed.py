"""Cost benchmark: the kinetic shear state on its default grid, with its error estimate.

For the Shakhov and BGK models at L/L_c 1.2 (alpha 0.9, 0.95, 0.97) and 1.5 (alpha 0.9,
0.95), prints the iterations of the fine solve and of the two coarser ones, and the wall time
(median of ``--repeats``; numba's compilation excluded by a warm-up solve).

Run (about 5 minutes on 2 cores)::

    python benchmarks/kinetic_speed.py
"""

from __future__ import annotations

import argparse
import statistics
import time

from ns_granular.core.scene import Scene
from ns_granular.kinetic.steady import KineticConfig, solve_kinetic

POINTS = ((0.95, 1.2), (0.9, 1.2), (0.97, 1.2), (0.95, 1.5), (0.9, 1.5))


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=1, help="timed solves per point")
    p.add_argument("--models", nargs="+", default=["shakhov", "bgk"], help="kinetic models")
    args = p.parse_args(argv)
    solve_kinetic(KineticConfig(Scene(0.95, 2, L_over_Lc=1.1), estimate_error=False))
    print("model    alpha  L/L_c  nv  c_max  iterations (fine, coarse x, coarse v)  wall_s")
    for model in args.models:
        for alpha, R in POINTS:
            cfg = KineticConfig(Scene(alpha, 2, L_over_Lc=R), model=model)
            walls = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                res = solve_kinetic(cfg)
                walls.append(time.perf_counter() - t0)
            its = tuple(
                res.cost.get(k)
                for k in ("iterations", "coarse_x_iterations", "coarse_v_iterations")
            )
            print(
                f"{model:8s} {alpha:5g}  {R:5g}  {cfg.nv:2d}  {cfg.c_max:5.1f}  "
                f"{its!s:36s}  {statistics.median(walls):6.1f}"
            )


if __name__ == "__main__":
    main()
