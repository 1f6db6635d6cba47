"""Benchmark: wall time to the free shear state and accuracy, by grid and py-pde solver.

Cases (issue targets on a 2-core machine, compilation excluded):

* 1D, alpha = 0.95, L/L_c = 1.2, HCS + noise (1e-3) to the steady state: < 10 s;
* 2D, 64 x 64, Fig. 1 case (L = 39 lambda), HCS + noise (1e-2) to the shear state: < 60 s.

For each run it prints the median wall time of the integration (the right-hand side is
compiled before the clock starts; py-pde's stepper compilation, about 1 s, is inside the
first repeat and is printed as the difference first - median), the scaled time reached,
the solver steps, and the error of A_n against the finest-grid rk4 result.

Command::

    python benchmarks/pde_solvers.py            # about 5 minutes
    python benchmarks/pde_solvers.py --quick    # 1D only, about 1 minute
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time

from ns_granular.evolve import EvolveConfig, evolve
from ns_granular.theory import critical_length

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
        "compile_rhs": res.compile_s,
        "s": res.s_final,
        "steps": res.steps,
        "A_n": res.observables.A_n,
        "stop": res.stop_reason,
    }


def table(title: str, rows: list[tuple[str, int, dict]], reference: float) -> None:
    print(f"\n{title}  (A_n reference {reference:.8f})")
    print(
        f"{'solver':<15}{'grid':>6}{'wall s':>9}{'stepper compile':>17}{'s_final':>9}"
        f"{'steps':>9}{'A_n rel err':>13}  stop"
    )
    for solver, grid, r in rows:
        if "error" in r:
            print(f"{solver:<15}{grid:>6}  {r['error']}")
            continue
        err = abs(r["A_n"] / reference - 1)
        print(
            f"{solver:<15}{grid:>6}{r['wall']:>9.2f}{r['first_minus_median']:>17.2f}"
            f"{r['s']:>9.0f}{r['steps']:>9}{err:>13.2e}  {r['stop']}"
        )


def main() -> None:
    logging.basicConfig(level=logging.ERROR)
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    args = p.parse_args()

    base = {
        "alpha": 0.95,
        "dim": 2,
        "L_over_Lc": 1.2,
        "noise": 1e-3,
        "seed": 0,
        "s_max": 8000.0,
        "steady_tol": 1e-9,
        "wall_budget_s": 120.0,
    }
    ref = run(EvolveConfig(**base, grid=256), 1)  # euler: the fixed point is the same
    rows = [("rk4", g, run(EvolveConfig(**base, grid=g, solver="rk4"), 3)) for g in (32, 64, 128)]
    rows += [
        ("euler", g, run(EvolveConfig(**base, grid=g, solver="euler"), 3)) for g in (32, 64, 128)
    ]
    rows += [
        (s, 64, run(EvolveConfig(**base, grid=64, solver=s), 3))
        for s in SOLVERS_1D
        if s not in ("rk4", "euler")
    ]
    table("1D model, alpha = 0.95, L/L_c = 1.2, HCS + noise", rows, ref["A_n"])
    if args.quick:
        return
    ratio = 39.0 / float(critical_length(0.95, 2))
    base2 = {
        "alpha": 0.95,
        "dim": 2,
        "L_over_Lc": ratio,
        "model": "2d",
        "noise": 1e-2,
        "seed": 1,
        "s_max": 8000.0,
        "steady_tol": 1e-8,
        "wall_budget_s": 300.0,
    }
    ref1d = run(EvolveConfig(**{**base2, "model": "1d"}, grid=256), 1)
    rows2 = [
        (s, g, run(EvolveConfig(**base2, grid=g, solver=s), 1))
        for s in ("euler", "rk4")
        for g in (32, 64)
    ]
    table(
        "2D model, Fig. 1 case (L = 39 lambda), HCS + noise; reference: 1D, 256 cells",
        rows2,
        ref1d["A_n"],
    )


if __name__ == "__main__":
    main()
