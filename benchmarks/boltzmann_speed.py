"""Cost benchmark: the Boltzmann free shear state at L/L_c 1.2, with its error estimate.

At (alpha, L/L_c) = (0.95, 1.2) on the default grid (and at ``--alpha``'s other values),
prints where the time goes: the operator's weights (once per velocity grid and rules),
the Shakhov start, the Boltzmann iteration, the five variants of the error estimate,
and per iteration the collision sum, the loss frequency, the energy loss and the rest
(streaming, the preconditioner, the moments), as medians of ``--repeats`` iterations;
then the whole solve's wall time and its largest relative error.  numba's compilation
is excluded by a warm-up on a small grid.

Run (about 2 minutes on one core)::

    python benchmarks/boltzmann_speed.py
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

from ns_granular.core.names import ERROR_KEYS
from ns_granular.core.scene import Scene
from ns_granular.kinetic import boltzmann_steady as bs
from ns_granular.kinetic.boltzmann import BoltzmannOperator

#: Iterations timed per component.
REPEATS = 10


def _median_s(call: object, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        call()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def per_iteration(
    config: bs.BoltzmannConfig, f: bs.Array, beta: float, repeats: int
) -> dict[str, float]:
    """Median seconds per iteration of the step and of its parts."""
    op = config.operator
    it = bs.BoltzmannIteration(config, beta)
    parts = {
        "step": _median_s(lambda: it.step(f), repeats),
        "collision sum": _median_s(lambda: op.bilinear(f[0], f[0]), repeats),
        "loss frequency": _median_s(lambda: op.loss_frequency(f[0]), repeats),
        "energy loss": _median_s(lambda: op.energy_loss(f[0]), repeats),
    }
    parts["rest"] = parts["step"] - sum(v for k, v in parts.items() if k != "step")
    return parts


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--alpha", type=float, nargs="+", default=[0.95], help="alphas")
    p.add_argument("--repeats", type=int, default=REPEATS, help="timed iterations")
    args = p.parse_args(argv)
    warm = bs.BoltzmannConfig(Scene(0.95, 2, L_over_Lc=1.2), nx=5, nv=24, c_max=6.0)
    bs.solve_boltzmann(replace(warm, estimate_error=False, max_iter=3))
    for alpha in args.alpha:
        scene = Scene(alpha, 2, L_over_Lc=1.2)
        t0 = time.perf_counter()
        full = bs.solve_boltzmann(bs.BoltzmannConfig(scene))
        wall = time.perf_counter() - t0
        worst = max(full.errors[k] / abs(full.values[k]) for k in ERROR_KEYS)
        config = replace(full.config, estimate_error=False)
        t0 = time.perf_counter()
        _ = BoltzmannOperator(alpha, config.grid.nv, config.grid.h).weights
        weights = time.perf_counter() - t0
        t0 = time.perf_counter()
        start, beta = bs.shakhov_start(config)
        shakhov = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = bs.solve_boltzmann(config, initial=start)
        iteration = time.perf_counter() - t0
        steps = res.cost["iterations"]
        assert res.f is not None
        parts = per_iteration(config, res.f, beta, args.repeats)
        g = config.grid
        print(f"alpha {alpha:g}, L/L_c 1.2: nx {g.nx}, nv {g.nv}, c_max {g.c_max:g}")
        print(f"  operator weights        {weights:6.2f} s")
        print(f"  Shakhov start           {shakhov:6.2f} s")
        print(f"  Boltzmann iteration     {iteration:6.2f} s ({steps} iterations)")
        for name, seconds in parts.items():
            print(f"    per iteration: {name:15s} {1e3 * seconds:7.1f} ms")
        print(f"  whole solve with its error estimate {wall:6.1f} s: {full.message}")
        print(f"  largest relative error (A_n, A_T, omega~, cooling ratio) {worst:.1e}")
        for key in ERROR_KEYS:
            print(f"    {key:14s} {full.values[key]:.6f} +- {full.errors[key]:.1e}")


if __name__ == "__main__":
    main()
