"""Benchmark: error against cost of the steady solve for both schemes, branch, evolve.

Prints (2-core machine, medians of repeats, compilation excluded by a warm-up call):

* for ``fd2`` and ``spectral`` at several grids, one Newton solve of the 1D model at
  alpha = 0.95, L/L_c = 1.2 (no error estimate), with the largest relative error of
  A_n, omega~ and the cooling ratio against 41-point spectral (issue target: 1e-6 in
  under 0.1 s), and the same with the error estimate switched on;
* a 50-point branch with the stability of every point (target: < 30 s);
* the time ``evolve`` needs from HCS + noise to the same state, and the ratios.

Command::

    python benchmarks/steady_speed.py      # about 1 minute
"""

from __future__ import annotations

import logging
import statistics
import time
from typing import Any

import numpy as np

from ns_granular.core.scene import Scene
from ns_granular.navier_stokes.continuation import BranchConfig, continue_branch
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

SCENE = Scene(0.95, 2, L_over_Lc=1.2)
GRIDS = {"fd2": (32, 64, 128, 256, 512), "spectral": (9, 13, 17, 21, 25)}


def median_time(fn: Any, repeats: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _values(res: Any) -> np.ndarray:
    o = res.observables
    return np.array([o.A_n, o.omega_tilde, o.cooling_ratio])


def main() -> None:
    logging.basicConfig(level=logging.ERROR)
    exact = _values(solve_steady(SteadyConfig(SCENE, scheme="spectral", grid=41)))
    print("Newton, alpha 0.95, L/L_c 1.2: scheme, points, median s, max rel. error, ")
    print("  and with the error estimate: median s, estimated / true error of A_n")
    newton_64 = 0.0
    for scheme, grids in GRIDS.items():
        for N in grids:
            cfg = SteadyConfig(SCENE, scheme=scheme, grid=N, error_estimate=False)
            solve_steady(cfg)  # warm-up (numba cache load)
            t, res = median_time(lambda cfg=cfg: solve_steady(cfg), 3)
            err = float(np.max(np.abs(_values(res) / exact - 1)))
            ecfg = SteadyConfig(SCENE, scheme=scheme, grid=N)
            te, eres = median_time(lambda ecfg=ecfg: solve_steady(ecfg), 3)
            true = abs(eres.observables.A_n - exact[0])
            ratio = eres.error("A_n") / max(true, 1e-16)
            print(
                f"  {scheme:<9} {N:>4}  {t:7.3f} s  {err:9.1e}   {te:7.3f} s  "
                f"estimate/true {ratio:8.2g}"
            )
            if scheme == "fd2" and N == 64:
                newton_64 = t

    bcfg = BranchConfig(Scene(0.95, 2), R_to=2.0, ds=0.02, ds_max=0.025, max_points=50)
    t_branch, br = median_time(lambda: continue_branch(bcfg), 1)
    points = br.dataset.sizes["point"]
    print(
        f"branch (spectral 21), {points} points with stability: {t_branch:6.2f} s "
        f"({t_branch / points:.3f} s per point)"
    )
    for scheme, grid in (("fd2", 64), ("spectral", 17)):
        ecfg = EvolveConfig(SCENE, scheme=scheme, grid=grid, steady_tol=1e-9, s_max=20000)
        evolve(EvolveConfig(SCENE, scheme=scheme, grid=grid, s_max=10))  # warm-up
        t_evolve, er = median_time(lambda ecfg=ecfg: evolve(ecfg), 3)
        err = abs(er.observables.A_n / exact[0] - 1)
        print(
            f"evolve {scheme} {grid}: {t_evolve:6.2f} s, {er.steps} steps, A_n error {err:.1e}; "
            f"evolve / Newton(fd2 64) = {t_evolve / newton_64:.0f}"
        )


if __name__ == "__main__":
    main()
