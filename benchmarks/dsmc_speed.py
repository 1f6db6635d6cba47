"""Benchmark: DSMC particle-steps and collisions per second on one core (2D).

Setting of the issue: time step 0.15 mean free times, 30 particles per cell of side
lambda/2 (the square box is sized for that), collisions included, alpha = 0.9.
Prints, in the same run:

* numba kernels on one core: particle-steps/s and collisions/s (median of repeats),
  without and with the HCS sampler called once per collision per particle (every 7
  steps), and the ``parallel`` option on numba's threads (with the sampler);
* a plain vectorised-numpy implementation of the same algorithm, and the ratio;
* the machine's memory-copy bandwidth, and the fraction of the bandwidth roofline
  reached for the bytes a step must touch;
* where a serial step spends its time: the move, the sort and the collisions, in ns
  per particle;
* the collision schemes' speeds;
* cost per particle-step from N = 1e4 to 1e7 (linear scaling, no cache cliff).

Command::

    python benchmarks/dsmc_speed.py            # about 3 minutes
    python benchmarks/dsmc_speed.py --quick    # N up to 1e6, about 1 minute
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numba
import numpy as np

from dsmc.core import COLLISION_SCHEMES, DSMCConfig, DSMCSimulation
from dsmc.samplers import HCSSampler
from ns_granular.core.scene import Scene

PPC = 30
CELL = 0.5
#: About one collision per particle at dt = 0.15 mean free times: the runs' schedule.
SAMPLE_EVERY_STEPS = 7
#: Bytes a step must move per particle (2D, 8-byte floats and indices): the move reads
#: and writes pos and vel (64) and writes the cell index (8), counting cells on the way;
#: the scatter reads index, pos, vel (40) and writes pos, vel (32); the collision pass
#: reads and writes vel (32).  The rescale rides in the move.
BYTES_PER_PARTICLE = 64 + 8 + 40 + 32 + 32


def config(n: int, collisions: str = "cell", *, parallel: bool = False) -> DSMCConfig:
    m = max(2, round(math.sqrt(n / PPC)))
    return DSMCConfig(
        Scene(0.9, 2, L=m * CELL),
        n,
        cell_size=CELL,
        dt=0.15,
        seed=1,
        collisions=collisions,
        parallel=parallel,
    )


def time_numba(
    n: int,
    steps: int,
    repeats: int = 5,
    sample: bool = False,
    collisions: str = "cell",
    *,
    parallel: bool = False,
) -> dict:
    sim = DSMCSimulation(config(n, collisions, parallel=parallel))
    sampler = HCSSampler()
    sim.step()  # compile / load cache
    rates, coll = [], []
    for _ in range(repeats):
        c0 = sim.state.collisions
        t0 = time.perf_counter()
        for k in range(steps):
            sim.step()
            if sample and k % SAMPLE_EVERY_STEPS == 0:
                sampler.sample(sim)
        el = time.perf_counter() - t0
        rates.append(steps * n / el)
        coll.append((sim.state.collisions - c0) / el)
    return {"steps_per_s": statistics.median(rates), "coll_per_s": statistics.median(coll)}


def numpy_step(pos, vel, cfg: DSMCConfig, rng: np.random.Generator, gmax: np.ndarray) -> int:
    """The same algorithm in vectorised numpy (collisions of one step drawn at once)."""
    L, m = cfg.L, cfg.cells_per_side
    pos += vel * cfg.time_step
    np.mod(pos, L, out=pos)
    idx = np.minimum((pos * (m / L)).astype(np.int64), m - 1)
    cell = idx[:, 0] * m + idx[:, 1]
    order = np.argsort(cell, kind="stable")
    pos[:] = pos[order]
    vel[:] = vel[order]
    cell = cell[order]
    counts = np.bincount(cell, minlength=cfg.n_cells)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    cv = cfg.cell_length**2
    expected = 0.5 * counts * (counts - 1) * gmax * cfg.cross_section * cfg.time_step / cv
    ncand = (expected + rng.random(cfg.n_cells)).astype(np.int64)
    cells = np.repeat(np.arange(cfg.n_cells), ncand)
    nc = counts[cells]
    i = start[cells] + (rng.random(cells.size) * nc).astype(np.int64)
    j = start[cells] + (rng.random(cells.size) * (nc - 1)).astype(np.int64)
    j += j >= i
    g = vel[i] - vel[j]
    gabs = np.sqrt(np.sum(g * g, axis=1))
    np.maximum.at(gmax, cells, gabs)
    acc = rng.random(cells.size) * gmax[cells] < gabs
    i, j, g, gabs = i[acc], j[acc], g[acc], gabs[acc]
    s = 2 * rng.random(i.size) - 1
    c = np.sqrt(1 - s * s)
    gh = g / gabs[:, None]
    sigma = np.stack([c * gh[:, 0] - s * gh[:, 1], c * gh[:, 1] + s * gh[:, 0]], axis=1)
    dv = (0.5 * (1 + cfg.alpha) * np.sum(g * sigma, axis=1))[:, None] * sigma
    np.subtract.at(vel, i, dv)
    np.add.at(vel, j, dv)
    vel -= vel.mean(axis=0)
    vel *= math.sqrt(2 * 1.0 / np.mean(np.sum(vel * vel, axis=1)))
    return int(acc.sum())


def time_numpy(n: int, steps: int, repeats: int = 3) -> float:
    cfg = config(n)
    sim = DSMCSimulation(cfg)
    pos, vel = sim.state.pos.copy(), sim.state.vel.copy()
    gmax = sim.state.gmax.copy()
    rng = np.random.default_rng(0)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            numpy_step(pos, vel, cfg, rng, gmax)
        rates.append(steps * n / (time.perf_counter() - t0))
    return statistics.median(rates)


def pass_times(n: int, repeats: int = 15) -> dict[str, float]:
    """ns per particle of each pass of a serial step (the fastest of ``repeats``)."""
    sim = DSMCSimulation(config(n))
    sim.step()
    times: dict[str, list[float]] = {"move and sort": [], "collide": []}
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.move_and_sort()
        t1 = time.perf_counter()
        k = sim.collide(sample_separation=False)
        t2 = time.perf_counter()
        sim.finish_step(k)
        for key, dt in zip(times, (t1 - t0, t2 - t1), strict=True):
            times[key].append(dt)
    return {k: min(v) / n * 1e9 for k, v in times.items()}


def bandwidth() -> float:
    """Memory-copy bandwidth (bytes read + written per second), median of 5."""
    a = np.ones(2**25)  # 256 MiB
    b = np.empty_like(a)
    rates = []
    for _ in range(5):
        t0 = time.perf_counter()
        np.copyto(b, a)
        rates.append(2 * a.nbytes / (time.perf_counter() - t0))
    return statistics.median(rates)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    args = p.parse_args()
    bw = bandwidth()
    roof = bw / BYTES_PER_PARTICLE
    threads = numba.get_num_threads()
    print(
        f"memory-copy bandwidth {bw / 1e9:.1f} GB/s -> roofline {roof:.3g} particle-steps/s"
        f" at {BYTES_PER_PARTICLE} B per particle-step; numba threads: {threads}"
    )
    print(
        f"\n{'N':>10}{'numba steps/s':>16}{'coll/s':>12}{'+ sampler':>12}"
        f"{'parallel+smp':>14}{'numpy steps/s':>16}{'numba/numpy':>13}{'roofline':>10}"
    )
    for n in (200_000, 1_000_000):
        steps = 40 if n <= 200_000 else 10
        nb_ = time_numba(n, steps)
        smp = time_numba(n, steps, sample=True)
        par = time_numba(n, steps, sample=True, parallel=True)
        npy = time_numpy(n, max(3, steps // 4))
        print(
            f"{n:>10.0e}{nb_['steps_per_s']:>16.3g}{nb_['coll_per_s']:>12.3g}"
            f"{smp['steps_per_s']:>12.3g}{par['steps_per_s']:>14.3g}{npy:>16.3g}"
            f"{nb_['steps_per_s'] / npy:>13.1f}{smp['steps_per_s'] / roof:>10.2f}"
        )
    print(f"\n{'N':>10}{'move+sort ns':>14}{'collide ns':>12}  (serial, per particle)")
    for n in (200_000, 1_000_000):
        t = pass_times(n)
        print(f"{n:>10.0e}{t['move and sort']:>14.2f}{t['collide']:>12.2f}")
    print(f"\n{'N':>10}{'scheme':>10}{'numba steps/s':>16}{'coll/s':>12}{'cost vs cell':>14}")
    for n in (200_000, 1_000_000):
        steps = 40 if n <= 200_000 else 10
        base = time_numba(n, steps)["steps_per_s"]
        for scheme in sorted(COLLISION_SCHEMES):
            r = time_numba(n, steps, collisions=scheme)
            print(
                f"{n:>10.0e}{scheme:>10}{r['steps_per_s']:>16.3g}{r['coll_per_s']:>12.3g}"
                f"{base / r['steps_per_s']:>14.2f}"
            )
    sizes = [10_000, 100_000, 1_000_000] + ([] if args.quick else [10_000_000])
    print(f"\n{'N':>10}{'ns per particle-step':>22}")
    for n in sizes:
        steps = max(3, int(2e7 / n))
        r = time_numba(n, steps, repeats=3)
        print(f"{n:>10.0e}{1e9 / r['steps_per_s']:>22.2f}")


if __name__ == "__main__":
    main()
