r"""Accuracy and cost benchmark: the kinetic shear state against its phase-space grid.

For each scene and kinetic model, solves the steady shear state on grids that refine x
(``nx``), the velocity spacing (``nv`` at fixed ``c_max``) and the velocity cut-off
(``c_max`` at fixed spacing), and prints, for every grid, the values, their distance
from the finest grid and the error that the default estimate claims (the sum of the
differences from the two coarser grids of :meth:`KineticConfig.coarser`), with the wall
time.  A claim is honest when it is at least the distance from the finest grid.

Run (about 5 minutes on 2 cores)::

    python benchmarks/kinetic_convergence.py
"""

from __future__ import annotations

import argparse
import logging
import time

from ns_granular.core.scene import Scene
from ns_granular.kinetic.steady import KineticConfig, solve_kinetic

KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "a_xx")
SCENES = ((0.95, 1.2), (0.9, 1.3))
#: (nx, nv, c_max): the default first, then one refinement at a time, then the reference
GRIDS = (
    (15, 32, 9.0),
    (11, 32, 9.0),
    (21, 32, 9.0),
    (15, 24, 9.0),
    (15, 40, 9.0),
    (15, 37, 10.5),
    (25, 48, 11.0),
)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", nargs="+", default=["shakhov", "bgk"])
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    for alpha, R in SCENES:
        scene = Scene(alpha, 2, L_over_Lc=R)
        for model in args.models:
            rows = []
            for nx, nv, cmax in GRIDS:
                cfg = KineticConfig(
                    scene,
                    model=model,
                    nx=nx,
                    nv=nv,
                    c_max=cmax,
                    estimate_error=(nx, nv, cmax) == GRIDS[0],
                )
                t0 = time.perf_counter()
                res = solve_kinetic(cfg)
                rows.append((cfg, res, time.perf_counter() - t0))
            ref = rows[-1][1]
            print(f"\nalpha {alpha}, L/L_c {R}, model {model}")
            print("  nx  nv c_max   wall_s  " + "  ".join(f"{k:>22s}" for k in KEYS))
            for cfg, res, wall in rows:
                cells = "  ".join(
                    f"{res.values[k]:.8f} {abs(res.values[k] - ref.values[k]):.1e}" for k in KEYS
                )
                print(f"  {cfg.nx:2d}  {cfg.nv:2d}  {cfg.c_max:4.1f} {wall:8.2f}  {cells}")
            default = rows[0][1]
            claims = "  ".join(f"{default.errors[k]:22.1e}" for k in KEYS)
            print(f"  claimed error of the default grid:  {claims}")


if __name__ == "__main__":
    main()
