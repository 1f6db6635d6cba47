r"""Accuracy benchmark: where the DSMC's HCS cooling per collision departs from MD.

The cooling per collision of a run, :math:`\zeta = -\langle\ln(E_1/E_0)\rangle /
\Delta\tau` per step (energies before and after a step's collisions, the rescale
undone), is split into three measured factors,

.. math::
    \zeta = \zeta_{pool}\,(1 + s)(1 + e),

* :math:`\zeta_{pool}`: the cooling the step's candidates promise before any of them
  collides, :math:`(1-\alpha^2)\sum|g|^3 / (8 d\,T \sum|g|)` over all pairs that share
  a cell after the move (a candidate is a uniform pair of its cell, accepted with
  probability :math:`|g|/g_{max}`, and loses :math:`(1-\alpha^2)(g\cdot\hat\sigma)^2/4`
  of energy, :math:`g^2/8` on average over the directions);
* :math:`s`: the energy the step's collisions actually lose over what
  :math:`\zeta_{pool}` promises for their number (measured on the steps whose pool is
  evaluated);
* :math:`e = -\ln(1-x)/x - 1`: the difference between the step's fractional loss
  :math:`x` and its logarithm, about :math:`x/2 = \zeta\Delta\tau/2`.

In continuous time (MD), the energy a pool of particles loses per collision falls with
the energy as the collisions proceed, :math:`s = -x/2`, and :math:`s + e` vanishes.
So :math:`s + e` is the step's own error, and :math:`\zeta_{pool}` against MD is that
of the pairs the cells offer.  Hard spheres, alpha 0.8, cells of 0.16 lambda (the
default) in a box of 4 lambda, 10 per cell, one seed to tau 150 per row.

Command::

    python benchmarks/dsmc_hcs_step.py            # about 3 minutes
    python benchmarks/dsmc_hcs_step.py --quick    # two rows to tau 30, under a minute
"""

from __future__ import annotations

import argparse
import math
import warnings

import numba as nb
import numpy as np

from dsmc.core import DEFAULT_CELL, DSMCConfig, DSMCSimulation
from dsmc.run import HCS_TRANSIENT_TAU, MD_HCS
from ns_granular.core.scene import Scene

ALPHA, DIM, BOX, PER_CELL = 0.8, 3, 4.0, 10
#: (rounding, dt in mean free times) of the rows.
ROWS = tuple((r, dt) for r in ("carry", "random") for dt in (0.09, 0.03, 0.015))
#: The pool is evaluated every this many steps (a pass over all same-cell pairs).
POOL_EVERY = 4


@nb.njit(cache=True)
def pool_sums(vel: np.ndarray, start: np.ndarray, sums: np.ndarray) -> None:
    """Per cell c, the sums of |g| and |g|^3 over its pairs into ``sums[c]``."""
    d = vel.shape[1]
    for c in range(start.shape[0] - 1):
        g1 = g3 = 0.0
        for i in range(start[c], start[c + 1]):
            for j in range(i + 1, start[c + 1]):
                g2 = 0.0
                for k in range(d):
                    x = vel[i, k] - vel[j, k]
                    g2 += x * x
                g = math.sqrt(g2)
                g1 += g
                g3 += g * g2
        sums[c, 0] = g1
        sums[c, 1] = g3


def decompose(rounding: str, dt: float, tau: float, seed: int = 1) -> dict[str, float]:
    """One run's cooling per collision and its three factors (module notes), each as a
    relative difference (the cooling ones against MD)."""
    m = round(BOX / DEFAULT_CELL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 10 per cell in small cells is the point
        cfg = DSMCConfig(
            Scene(ALPHA, DIM, L=m * DEFAULT_CELL), PER_CELL * m**DIM, dt=dt, seed=seed,
            rounding=rounding,
        )  # fmt: skip
    sim = DSMCSimulation(cfg)
    n = cfg.particles
    log_loss = lin_loss = 0.0  # sums over the measured steps
    collisions = 0
    pooled_collisions = 0  # over the steps whose pool is evaluated
    lost = promised = pool_cooling = 0.0
    cells = np.zeros((cfg.n_cells, 2))
    # over the pooled steps: the pools' sums by occupancy, and (carry) those of the
    # cells that draw candidates this step, each weighted as its candidates count
    by_occupancy = np.zeros((4 * PER_CELL, 2))
    drawing = np.zeros(2)
    while sim.tau < tau:
        sim.move_and_sort()
        s = sim.state
        start = sim.cell_offsets
        measured = sim.tau >= HCS_TRANSIENT_TAU
        pooled = measured and s.step % POOL_EVERY == 0
        e0 = 0.5 * float(np.sum(s.vel * s.vel))
        if pooled:
            pool_sums(s.vel, start, cells)
            occupancy = np.minimum(np.diff(start), by_occupancy.shape[0] - 1)
            for col in range(2):
                by_occupancy[:, col] += np.bincount(
                    occupancy, weights=cells[:, col], minlength=by_occupancy.shape[0]
                )
            if rounding == "carry":  # the candidates each cell draws, known beforehand
                pairs = 0.5 * occupancy * (occupancy - 1)
                draws = np.floor(pairs * s.gmax * sim.candidate_rate + s.remainder)
                weight = np.divide(draws, pairs * s.gmax, out=np.zeros_like(draws), where=pairs > 0)
                drawing += weight @ cells
            g1, g3 = cells.sum(axis=0)
            per_collision = (1 - ALPHA**2) / 8 * g3 / g1  # energy the pool promises
        k = sim.collide(sample_separation=False)
        e1 = 0.5 * float(sim.collision_sums[DIM])
        if measured:
            x = 1 - e1 / e0
            log_loss += -math.log1p(-x)
            lin_loss += x
            collisions += k
        if pooled:
            lost += e0 - e1
            promised += k * per_collision
            pool_cooling += k * per_collision * n / (2 * e0)  # d ln E / d tau, k times
            pooled_collisions += k
        sim.finish_step(k)
    md = MD_HCS[ALPHA][0]
    zeta = -log_loss / (2 * collisions / n)
    zeta_pool = -pool_cooling / pooled_collisions
    g1, g3 = by_occupancy.sum(axis=0)
    sparse, crowded = by_occupancy[:PER_CELL].sum(axis=0), by_occupancy[PER_CELL + 1 :].sum(0)
    return {
        "zeta_vs_md": zeta / md - 1,
        "pool_vs_md": zeta_pool / md - 1,
        "s": lost / promised - 1,
        "e": log_loss / lin_loss - 1,
        # energy lost per collision by the pairs of cells below and above the mean
        # occupancy, against all pairs
        "sparse": sparse[1] / sparse[0] / (g3 / g1) - 1,
        "crowded": crowded[1] / crowded[0] / (g3 / g1) - 1,
        # carry: the pools of the cells that draw candidates, against all pools
        "drawing": drawing[1] / drawing[0] / (g3 / g1) - 1 if drawing[0] else math.nan,
    }


def _drawing(value: float) -> str:
    """The drawing cells' column: random rounding draws from every cell alike."""
    return "(all cells alike)" if math.isnan(value) else f"{value:+.3%}"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    rows, tau = (ROWS[:1] + ROWS[3:4], 30.0) if args.quick else (ROWS, 150.0)
    print(
        "| rounding | dt / t_mf | zeta vs MD | zeta_pool vs MD | s | e | s + e "
        f"| pairs of cells < {PER_CELL} | > {PER_CELL} | pairs of the drawing cells |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for rounding, dt in rows:
        r = decompose(rounding, dt, tau)
        print(
            f"| {rounding} | {dt:g} | {r['zeta_vs_md']:+.3%} | {r['pool_vs_md']:+.3%} | "
            f"{r['s']:+.3%} | {r['e']:+.3%} | {r['s'] + r['e']:+.3%} | {r['sparse']:+.3%} | "
            f"{r['crowded']:+.3%} | {_drawing(r['drawing'])} |"
        )


if __name__ == "__main__":
    main()
