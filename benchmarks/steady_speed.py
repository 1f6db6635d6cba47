"""Benchmark: Newton steady solve and branch continuation against time integration.

Prints (2-core machine, medians of repeats, compilation excluded by a warm-up call):

* one Newton solve of the 1D model at alpha = 0.95, L/L_c = 1.2, 64 cells, from the
  analytic guess (issue target: < 1 s);
* a 50-point branch with the stability of every point (target: < 30 s);
* the time ``evolve`` needs from HCS + noise to the same state to 1e-6 in A_n;
* the ratios.

Command::

    python benchmarks/steady_speed.py      # about 1 minute
"""

from __future__ import annotations

import logging
import statistics
import time

from ns_granular.evolve import EvolveConfig, evolve
from ns_granular.steady import BranchConfig, SteadyConfig, continue_branch, solve_steady


def median_time(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    logging.basicConfig(level=logging.ERROR)
    cfg = SteadyConfig(0.95, 2, 1.2, grid=64)
    solve_steady(cfg)  # warm-up (numba cache load)
    t_newton, res = median_time(lambda: solve_steady(cfg), 5)
    ref = res.observables.A_n  # type: ignore[attr-defined]

    # branch: 50 points from the bifurcation to L/L_c = 2 with stability
    bcfg = BranchConfig(0.95, 2, R_to=2.0, grid=64, ds=0.02, ds_max=0.025, max_points=50)
    t_branch, ds = median_time(lambda: continue_branch(bcfg), 1)
    points = ds.sizes["point"]  # type: ignore[attr-defined]

    # evolve to the same state: stop when A_n is within 1e-6 of the Newton value
    ecfg = EvolveConfig(0.95, 2, 1.2, grid=64, steady_tol=1e-9, s_max=20000)
    evolve(EvolveConfig(0.95, 2, 1.2, grid=64, s_max=10))  # warm-up
    t_evolve, er = median_time(lambda: evolve(ecfg), 3)
    err = abs(er.observables.A_n / ref - 1)  # type: ignore[attr-defined]

    print(
        f"Newton steady solve (64 cells):      {t_newton:8.3f} s  "
        f"({res.iterations} iterations, residual {res.residual:.1e})"
    )  # type: ignore[attr-defined]
    print(
        f"branch, {points} points with stability: {t_branch:8.2f} s  "
        f"({t_branch / points:.3f} s per point)"
    )
    print(
        f"evolve from noise to steady:         {t_evolve:8.2f} s  "
        f"(A_n within {err:.1e} of Newton; whole call, "
        f"{er.steps} steps)"
    )  # type: ignore[attr-defined]
    print(f"ratio evolve / Newton:               {t_evolve / t_newton:8.1f}")
    print(f"ratio evolve / branch point:         {t_evolve / (t_branch / points):8.1f}")


if __name__ == "__main__":
    main()
