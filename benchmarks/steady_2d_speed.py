"""Cost benchmark: a 2D steady state on the default grid with its spectrum, on one core.

``ns-granular steady --geometry 2d`` at the Fig. 1 box (alpha 0.95, L/L_c 1.205) on 15
points: the shear state (the 1D state embedded, its spectrum by blocks along the
bands) and the two-vortex state (symmetric integration, Newton on the whole 2D
discretisation with its dense Jacobian, the whole spectrum), each with and without
the error estimate (the same state on 13 and 11 points); then the shear state in a
box twice as long.  Prints the median wall time of ``--repeats`` solves each, and the
leading eigenvalue.  BLAS and numba are held to one thread; numba's compilation is
excluded by a warm-up on 11 points.

Run (about 3 minutes on one core)::

    python benchmarks/steady_2d_speed.py
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

from ns_granular.core.scene import Scene  # noqa: E402
from ns_granular.navier_stokes.steady_2d import Steady2DConfig, solve_steady_2d  # noqa: E402

#: The target: a state with its leading eigenvalues in under this, on one core.
TARGET_S = 30.0
CASES = (
    ("shear", 1.0, False),
    ("shear", 1.0, True),
    ("shear", 2.0, True),
    ("vortex", 1.0, False),
    ("vortex", 1.0, True),
)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grid", type=int, default=15)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args(argv)
    scene = Scene(0.95, 2, L_over_Lc=1.205)
    for state in ("shear", "vortex"):  # compile
        solve_steady_2d(Steady2DConfig(scene, state=state, grid=11, error_estimate=False))
    print(f"grid {args.grid}, one thread, median of {args.repeats}; target {TARGET_S:g} s")
    print(f"{'state':<8}{'aspect':>7}{'errors':>8}{'wall s':>9}  leading eigenvalue")
    for state, aspect, errors in CASES:
        cfg = Steady2DConfig(
            scene, state=state, grid=args.grid, aspect=aspect, error_estimate=errors
        )
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            res = solve_steady_2d(cfg)
            times.append(time.perf_counter() - t0)
        lead = res.values["leading_eigenvalue"]
        print(
            f"{state:<8}{aspect:>7g}{'yes' if errors else 'no':>8}"
            f"{statistics.median(times):>9.2f}  {lead:.6g} ({res.values['leading_symmetry']})"
        )


if __name__ == "__main__":
    main()
