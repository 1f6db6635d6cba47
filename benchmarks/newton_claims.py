r"""Accuracy benchmark: Newton's claimed errors against the true error, on both sides of
the floating-point floor.

For one scene and every normal-stress closure, solves the steady state on spectral
grids from 9 to 25 points with the default error estimate, and prints for each value
the claim, the true error (the distance from a reference on 41 points converged to a
residual of 1e-14) and which part of the claim dominates: the discretisation
(``grid``) on the coarse grids, the floor from the residual and its round-off
(``floor``) once the grid's error falls below it.  A claim is honest when it is at least
the true error; the reference's own error is below 1e-12.

Run (about 10 s on one core)::

    python benchmarks/newton_claims.py
    NUMBA_CPU_NAME=generic python benchmarks/newton_claims.py  # another floating-point path
"""

from __future__ import annotations

import argparse

from ns_granular.core.names import RHEOLOGY_NAMES
from ns_granular.core.scene import Scene
from ns_granular.navier_stokes.closures import get_rheology
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady
from ns_granular.navier_stokes.shear_state import coarse_grids, error_from_pair, error_keys

GRIDS = (13, 15, 17, 21, 25)
REFERENCE_GRID = 41
REFERENCE_TOL = 1e-14
KEYS = ("A_n", "omega_tilde", "cooling_ratio", "a_xx")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--alpha", type=float, default=0.95)
    p.add_argument("--L-over-Lc", type=float, default=1.2, dest="L_over_Lc")
    p.add_argument("--grids", type=int, nargs="+", default=list(GRIDS))
    args = p.parse_args(argv)
    scene = Scene(args.alpha, 2, L_over_Lc=args.L_over_Lc)
    print(f"alpha {args.alpha}, d 2, L/L_c {args.L_over_Lc}; reference: {REFERENCE_GRID} points")
    print(f"{'rheology':>10} {'grid':>4} {'key':>14} {'claim':>9} {'true':>9} {'ratio':>7}  "
          "dominant")  # fmt: skip
    dishonest = 0
    for rheology in RHEOLOGY_NAMES:
        ref = solve_steady(
            SteadyConfig(
                scene, grid=REFERENCE_GRID, rheology=rheology, tol=REFERENCE_TOL,
                error_estimate=False,
            )
        )  # fmt: skip
        keys = [k for k in KEYS if k in error_keys(get_rheology(rheology))]
        for grid in args.grids:
            res = solve_steady(SteadyConfig(scene, grid=grid, rheology=rheology))
            coarse = [
                (nc, solve_steady(
                    SteadyConfig(scene, grid=nc, rheology=rheology, error_estimate=False)
                ).values)
                for nc in coarse_grids("spectral", grid)
            ]  # fmt: skip
            for k in keys:
                claim, true = res.error(k), abs(res.values[k] - ref.values[k])
                grid_part = max(
                    error_from_pair("spectral", res.values[k], c[k], grid / nc) for nc, c in coarse
                )
                dominant = "grid" if grid_part > claim / 2 else "floor"
                dishonest += claim < true
                print(
                    f"{rheology:>10} {grid:>4} {k:>14} {claim:9.2e} {true:9.2e} "
                    f"{claim / max(true, 1e-300):7.1e}  {dominant}"
                )
    print(f"{dishonest} claims below the true error")
    return int(dishonest > 0)


if __name__ == "__main__":
    raise SystemExit(main())
