r"""Accuracy benchmark: a DSMC particle's free flights between its collisions.

In the Boltzmann gas a particle of speed :math:`v` collides at the rate
:math:`\nu(v) \propto \langle|v - w|\rangle_w` and has no memory: its flights are
exponential with mean :math:`1/\nu(v)`.  Flights start at collisions, so a particle of
speed v starts them at a rate proportional to :math:`f(v)\nu(v)`, and over the flights

.. math::
    E[T] = \frac{1}{\langle\nu\rangle}, \qquad
    E[T^2] = \frac{2\langle 1/\nu\rangle}{\langle\nu\rangle}, \qquad
    R \equiv \frac{E[T^2]}{2E[T]^2} = \langle\nu\rangle\langle 1/\nu\rangle,

averages over the Maxwellian.  :math:`R\,E[T]` is the mean time from a random instant
to a particle's next collision: how long its velocity persists, which in a relaxation
picture sets the kinetic viscosity.  For hard disks :math:`R = 1.0542`
(:func:`boltzmann_ratio`).

The DSMC collides particles at the end of a step.  A flight of k steps (k = 0: a
second collision in the same step) has :math:`E[k\,\Delta t] = E[T]` and
:math:`E[(k\,\Delta t)^2] = E[T^2] + \Delta t^2/6` for flights that start at random
phases, so :math:`R_k = E[k^2]/(2E[k]^2) = R + \Delta t^2/12` (in mean free times:
1e-4 and 7e-4 at the time steps here) if the particle's collisions are those of the
Boltzmann gas.  The benchmark measures
:math:`R_k`, the probability of the next collision k = 0, 1, 2 steps after one (over
:math:`\Delta t / E[T]`, so 1 for a constant hazard; about 0.5 at k = 0, where on
average half a step is left), and the share of collisions with the particle's
previous partner, in an elastic gas of hard disks (2D), cells of 0.15 and 0.16
lambda with dt 0.0375 and 0.09 mean free times, 10, 30 and 100 per cell, the
roundings of the candidate numbers.  Error bars: the scatter of eight stretches of the
run.

Command::

    python benchmarks/dsmc_free_flights.py            # about 3 minutes
    python benchmarks/dsmc_free_flights.py --quick    # two rows, a short run
"""

from __future__ import annotations

import argparse
import math

import numba as nb
import numpy as np
from numpy.typing import NDArray
from scipy import integrate, special

from dsmc.core import CANDIDATE_ROUNDINGS, DSMCConfig, DSMCSimulation
from dsmc.kernels import (
    candidate_count,
    collide_pair,
    move_and_index,
    sample_direction,
    scatter_by_cell,
    uniform_partner,
)
from dsmc.rng import RNGWords, draw, load, store
from ns_granular.core.scene import Scene

#: (cell / lambda, dt / t_mf, particles per cell, rounding) of the rows.
PER_CELL_ROUNDINGS = (
    (10, "carry"), (10, "random"), (10, "poisson"), (30, "carry"), (30, "poisson"),
    (100, "carry"),
)  # fmt: skip
ROWS = tuple(
    (cell, dt, per_cell, rounding)
    for cell, dt in ((0.15, 0.0375), (0.16, 0.09))
    for per_cell, rounding in PER_CELL_ROUNDINGS
)
BOX = 6.0
#: Run length and the warm-up left out, in mean free times (flights are timed from
#: the first step, so a flight counted must start after it: a shorter warm-up misses
#: the longest flights of the first stretch, which lowers R); the stretches of the
#: error bars.
RUN_TMF, WARMUP_TMF, STRETCHES = 300.0, 20.0, 8
#: Longest flight counted, in steps (the rest go to the last bin: a few in 1e9).
MAX_STEPS = 2000


def boltzmann_ratio() -> float:
    r""":math:`\langle\nu\rangle\langle1/\nu\rangle` for hard disks at equilibrium.

    With velocities in units of the thermal speed, :math:`v - w` is Gaussian about
    v, so :math:`\nu(v) \propto \langle|v-w|\rangle = \sqrt{\pi/2}\,
    L_{1/2}(-v^2/2)`, a Rice mean; the speed density is :math:`v e^{-v^2/2}`.
    """

    def nu(v: float) -> float:
        x = v * v / 4.0
        # L_{1/2}(-2x) = e^{-x} [(1 + 2x) I0(x) + 2x I1(x)]
        return math.sqrt(math.pi / 2) * ((1 + 2 * x) * special.i0e(x) + 2 * x * special.i1e(x))

    def mean(g) -> float:  # type: ignore[no-untyped-def]
        return integrate.quad(lambda v: g(v) * v * math.exp(-v * v / 2), 0, np.inf)[0]

    return mean(nu) * mean(lambda v: 1.0 / nu(v))


@nb.njit(inline="always")
def _record(p: int, q: int, step: int, last: NDArray[np.int64], hist: NDArray[np.int64]) -> None:
    """Particle ``p`` collides with ``q`` at ``step``: file its flight and partner.

    ``last[p]`` holds (step, partner) of its previous collision; ``hist[:-1]`` counts
    flights by their steps, ``hist[-1]`` those that ended with the previous partner."""
    if last[p, 0] >= 0:
        hist[min(step - last[p, 0], hist.shape[0] - 2)] += 1
        if last[p, 1] == q:
            hist[-1] += 1
    last[p, 0] = step
    last[p, 1] = q


#: not cached: the tests import this script by path, where numba cannot cache
@nb.njit
def flight_pass(
    vel: NDArray[np.float64],
    start: NDArray[np.int64],
    gmax: NDArray[np.float64],
    remainder: NDArray[np.float64],
    rate: float,
    alpha: float,
    rng: NDArray[np.uint64],
    rounding: int,
    ids: NDArray[np.int64],
    step: int,
    last: NDArray[np.int64],
    hist: NDArray[np.int64],
) -> int:
    """The NTC pass of :func:`dsmc.kernels.collide_cells` (``cell`` partners, 2D), with
    each collision filed by :func:`_record` (``ids[:, 0]``: the particles' ids).  The
    same draws and arithmetic: a test holds it to the library's pass bit for bit."""
    words: RNGWords = load(rng)
    collisions = 0
    for c in range(start.shape[0] - 1):
        first = start[c]
        nc = start[c + 1] - first
        if nc < 2:
            continue
        expected = 0.5 * nc * (nc - 1) * gmax[c] * rate
        m, words = candidate_count(expected, c, remainder, rounding, words)
        g_max = gmax[c]
        for _ in range(m):
            u, words = draw(words)
            i = first + int(u * nc)
            j, words = uniform_partner(i, first, nc, words)
            gx = vel[i, 0] - vel[j, 0]
            gy = vel[i, 1] - vel[j, 1]
            gabs = math.sqrt(gx * gx + gy * gy)
            if gabs > g_max:
                g_max = gabs
            u, words = draw(words)
            if u * g_max < gabs:
                ux, uy, uz, words = sample_direction(gx, gy, 0.0, gabs, 2, words)
                collide_pair(vel, i, j, ux, uy, uz, alpha)
                collisions += 1
                _record(ids[i, 0], ids[j, 0], step, last, hist)
                _record(ids[j, 0], ids[i, 0], step, last, hist)
        gmax[c] = g_max
    store(rng, words)
    return collisions


def flights(
    cell: float, dt: float, per_cell: int, rounding: str, *, run: float = RUN_TMF, seed: int = 1
) -> dict:
    """Free-flight statistics of one elastic run (see the module notes)."""
    m = round(BOX / cell)
    cfg = DSMCConfig(
        Scene(1.0, 2, L=m * cell), per_cell * m * m, cell_size=cell, dt=dt, seed=seed,
        rounding=rounding,
    )  # fmt: skip
    sim = DSMCSimulation(cfg)
    s, n = sim.state, cfg.particles
    pos, vel, pos2, vel2 = s.pos, s.vel, np.empty_like(s.pos), np.empty_like(s.vel)
    ids = np.repeat(np.arange(n), 2).reshape(n, 2)
    ids2 = np.empty_like(ids)
    cells = np.empty(n, dtype=np.int64)
    start = np.zeros(cfg.n_cells + 1, dtype=np.int64)
    last = np.full((n, 2), -1, dtype=np.int64)
    steps = round(run / dt)
    warmup = round(WARMUP_TMF / dt)
    per_stretch = (steps - warmup) // STRETCHES
    hists = np.zeros((STRETCHES, MAX_STEPS + 2), dtype=np.int64)
    discarded = np.zeros(MAX_STEPS + 2, dtype=np.int64)  # the warm-up's flights
    still = np.zeros(cfg.dim)
    code = CANDIDATE_ROUNDINGS[rounding]
    for k in range(warmup + STRETCHES * per_stretch):
        move_and_index(pos, vel, cfg.time_step, cfg.L, cfg.cells_per_side, cells, still, 1.0, start)
        scatter_by_cell(cells, pos, vel, pos2, vel2, start, ids, ids2)
        pos, pos2, vel, vel2, ids, ids2 = pos2, pos, vel2, vel, ids2, ids
        b = (k - warmup) // per_stretch
        hist = hists[b] if b >= 0 else discarded
        flight_pass(
            vel,
            start,
            s.gmax,
            s.remainder,
            sim.candidate_rate,
            1.0,
            s.rng,
            code,
            ids,
            k,
            last,
            hist,
        )

    def summary(h: NDArray[np.int64]) -> dict:
        k = np.arange(MAX_STEPS + 1)
        counts = h[:-1]
        total = counts.sum()
        mean = (k * counts).sum() / total
        hazard = counts[:3] / total * mean  # per step, over dt / E[T]
        return {
            "R": float((k * k * counts).sum() / total / (2 * mean * mean)),
            "h0": float(hazard[0]), "h1": float(hazard[1]), "h2": float(hazard[2]),
            "repeat": float(h[-1] / total), "flights": int(total),
        }  # fmt: skip

    parts = [summary(h) for h in hists]
    out = summary(hists.sum(axis=0))
    for key in ("R", "h0", "h1", "h2", "repeat"):
        out[f"{key}_err"] = float(np.std([p[key] for p in parts], ddof=1) / math.sqrt(STRETCHES))
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    args = p.parse_args()
    rows = ROWS[:2] if args.quick else ROWS
    run = 50.0 if args.quick else RUN_TMF
    r = boltzmann_ratio()
    print(f"elastic hard disks, box {BOX} lambda, {run} mean free times; Boltzmann gas R = {r:.4f}")
    print(f"{'cell':>6} {'dt':>7} {'per cell':>8} {'rounding':>8} {'R':>16} {'R vs Boltzmann':>15} "
          f"{'h0':>6} {'h1':>6} {'h2':>6} {'repeat':>7}")  # fmt: skip
    for cell, dt, per_cell, rounding in rows:
        f = flights(cell, dt, per_cell, rounding, run=run)
        print(
            f"{cell:6.2f} {dt:7.4f} {per_cell:8d} {rounding:>8} {f['R']:9.4f} +- {f['R_err']:.4f}"
            f" {100 * (f['R'] / r - 1):+14.2f}% {f['h0']:6.3f} {f['h1']:6.3f} {f['h2']:6.3f}"
            f" {100 * f['repeat']:6.2f}%"
        )


if __name__ == "__main__":
    main()
