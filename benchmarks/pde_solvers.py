"""Benchmark: wall time to the free shear state and accuracy, by grid and py-pde solver.

Cases (issue targets on a 2-core machine, compilation excluded):

* 1D, alpha = 0.95, L/L_c = 1.2, HCS + noise (1e-3) to the steady state: < 10 s;
* 2D, 64 x 64, Fig. 1 case (L = 39 lambda), HCS + noise (1e-2) to the shear state: < 60 s.

For each run it prints the median wall time of the integration (the fixed-step solvers,
euler and rk4, compile their stepper before the clock starts; py-pde's own solvers
compile inside the first repeat, printed as the difference first - median), the scaled
time reached, the solver steps, and the error of A_n against the 33-point spectral
fixed point.

Command::

    python benchmarks/pde_solvers.py            # about 5 minutes
    python benchmarks/pde_solvers.py --quick    # 1D only, about 1 minute
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time
from typing import Any

from ns_granular.core.scene import HCSNoise, Scene
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve

SOLVERS_1D = ["rk4", "rk45-adaptive", "euler", "euler-adaptive", "implicit", "scipy-bdf"]


def run(cfg: EvolveConfig, repeats: int) -> dict:
    walls = []
    res = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        try:
            res = evolve(cfg)
        except Exception as err:  # report, do not stop the benchmark
            return {"error": f"{type(err).__name__}: {str(err)[:70]}"}
        walls.append(res.wall_s)
        if time.perf_counter() - t0 > 120:
            break
    assert res is not None
    return {
        "wall": statistics.median(walls),
        "first_minus_median": walls[0] - statistics.median(walls),
        "s": res.s_final,
        "steps": res.steps,
        "A_n": res.observables.A_n,
        "stop": res.stop_reason,
    }


def table(title: str, rows: list[tuple[str, int, dict]], reference: float) -> None:
    print(f"\n{title}  (A_n reference {reference:.8f})")
    print(
        f"{'scheme, solver':<22}{'grid':>6}{'wall s':>9}{'first - median':>17}{'s_final':>9}"
        f"{'steps':>9}{'A_n rel err':>13}  stop"
    )
    for solver, grid, r in rows:
        if "error" in r:
            print(f"{solver:<22}{grid:>6}  {r['error']}")
            continue
        err = abs(r["A_n"] / reference - 1)
        print(
            f"{solver:<22}{grid:>6}{r['wall']:>9.2f}{r['first_minus_median']:>17.2f}"
            f"{r['s']:>9.0f}{r['steps']:>9}{err:>13.2e}  {r['stop']}"
        )


def main() -> None:
    logging.basicConfig(level=logging.ERROR)
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    args = p.parse_args()

    scene = Scene(0.95, 2, L_over_Lc=1.2, initial=HCSNoise(1e-3, 0))
    base = {"s_max": 8000.0, "steady_tol": 1e-9, "wall_budget_s": 120.0}

    def cfg(scheme: str, grid: int, solver: str = "euler", sc: Scene = scene, **kw: Any):
        return EvolveConfig(sc, scheme=scheme, grid=grid, solver=solver, **{**base, **kw})

    ref = run(cfg("spectral", 33), 1)  # the fixed point does not depend on the integrator
    rows = [
        (f"fd2 {s}", g, run(cfg("fd2", g, s), 3)) for s in ("euler", "rk4") for g in (32, 64, 128)
    ]
    rows += [
        (f"spectral {s}", g, run(cfg("spectral", g, s), 3))
        for s in ("euler", "rk4")
        for g in (13, 17, 21)
    ]
    rows += [
        (f"fd2 {s}", 64, run(cfg("fd2", 64, s), 3)) for s in SOLVERS_1D if s not in ("rk4", "euler")
    ]
    table("1D model, alpha = 0.95, L/L_c = 1.2, HCS + noise", rows, ref["A_n"])
    if args.quick:
        return
    fig1 = Scene(0.95, 2, L=39.0, initial=HCSNoise(1e-2, 1))
    two = {"geometry": "2d", "steady_tol": 1e-8, "wall_budget_s": 300.0}
    ref1d = run(cfg("spectral", 33, sc=fig1, steady_tol=1e-10), 1)
    rows2 = [
        (f"fd2 {s}", g, run(cfg("fd2", g, s, sc=fig1, **two), 1))
        for s in ("euler",)
        for g in (32, 64)
    ]
    rows2 += [
        (f"spectral {s}", g, run(cfg("spectral", g, s, sc=fig1, **two), 1))
        for s in ("euler",)
        for g in (15, 17, 21)
    ]
    table(
        "2D model, Fig. 1 case (L = 39 lambda), HCS + noise; reference: 1D spectral, 33 points",
        rows2,
        ref1d["A_n"],
    )


if __name__ == "__main__":
    main()
