r"""Accuracy benchmark: the relaxation of a uniform shear stress in the DSMC.

A sheared Maxwellian, :math:`v_x \to v_x + \gamma v_y` applied to an equilibrated
elastic gas of hard disks, carries the stress :math:`P = \langle v_x v_y\rangle /
\langle v^2\rangle`, which the collisions relax.  With no gradient in the box, no
momentum crosses the cells, so the cell size does not enter (it does in the
shear-wave decay of ``studies/dsmc_viscosity.py``): what is left is the kinetic part
of the viscosity, set by the collisions' statistics alone.  By linear response its
relaxation time

.. math::
    \tau_\eta = \int_0^\infty \frac{P(t)}{P(0)}\,dt
    \approx \Delta t\,\Big(\tfrac12 + \sum_{k\ge1} \frac{P_k}{P_0}\Big)

(the trapezoid rule over the steps, as the DSMC's discrete time makes the
Green-Kubo sum, to :math:`t_c` = 3 mean free times, with the exponential tail fitted
over [1, 3] beyond) is the kinetic viscosity over :math:`nT`, in mean free times.
The runs come in pairs of :math:`\pm\gamma` from the same state, whose difference
cancels the even orders in :math:`\gamma` and most of the noise.  Rows: 0.15 lambda,
dt 0.0375 mean free times, 10 per cell with each rounding of the candidate numbers,
and 30 per cell.  Error bars: the scatter of the pairs.

Command::

    python benchmarks/dsmc_stress_relaxation.py            # about 3 minutes
    python benchmarks/dsmc_stress_relaxation.py --quick    # two rows, small runs
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from numpy.typing import NDArray

from dsmc.core import DSMCConfig, DSMCSimulation, DSMCState
from ns_granular.core.scene import Scene

#: (particles per cell, rounding) of the rows, at CELL and DT.
ROWS = ((10, "carry"), (10, "random"), (10, "poisson"), (30, "carry"))
CELL, DT = 0.15, 0.0375
#: Shear of the initial state, and the times (mean free times): equilibration before
#: it, the end of the record, the trapezoid's end and the start of the tail fit.
GAMMA = 0.2
WARM, END, T_CUT, T_TAIL = 2.0, 5.0, 3.0, 1.0


def stress_history(cfg: DSMCConfig, state: DSMCState, gamma: float) -> NDArray[np.float64]:
    """P = <v_x v_y> / <v^2> after each step of a run from ``state`` sheared by gamma."""
    sim = DSMCSimulation(cfg, DSMCState.from_arrays(state.arrays()))  # a copy
    v = sim.state.vel
    v[:, 0] += gamma * v[:, 1]
    steps = round(END / cfg.dt)
    out = np.empty(steps + 1)
    for k in range(steps + 1):
        if k:
            sim.step()
            v = sim.state.vel
        out[k] = np.mean(v[:, 0] * v[:, 1]) / np.mean(v * v)
    return out


def relaxation_time(response: NDArray[np.float64], dt: float, rate: float) -> float:
    """tau_eta of a normalised response: trapezoid to T_CUT plus an exponential tail of
    the given decay ``rate`` (per mean free time)."""
    kc = round(T_CUT / dt)
    head = dt * (0.5 * response[0] + response[1:kc].sum() + 0.5 * response[kc])
    return float(head + response[kc] / rate)


def relaxation(per_cell: int, rounding: str, *, particles: int, pairs: int) -> dict[str, float]:
    """tau_eta (mean free times) and its error over ``pairs`` runs of +-gamma."""
    m = max(2, round(math.sqrt(particles / per_cell)))
    responses = []
    for p in range(pairs):
        cfg = DSMCConfig(
            Scene(1.0, 2, L=m * CELL), per_cell * m * m, cell_size=CELL, dt=DT, seed=100 + p,
            rounding=rounding,
        )  # fmt: skip
        sim = DSMCSimulation(cfg)
        for _ in range(round(WARM / DT)):
            sim.step()
        up, down = (stress_history(cfg, sim.state, g) for g in (GAMMA, -GAMMA))
        responses.append((up - down) / (up[0] - down[0]))
    r = np.array(responses)
    mean = r.mean(axis=0)
    t = np.arange(mean.size) * DT
    tail = (t >= T_TAIL) & (t <= T_CUT)
    rate = -np.polyfit(t[tail], np.log(mean[tail]), 1)[0]
    taus = [relaxation_time(x, DT, rate) for x in r]  # steps of DT mean free times
    return {
        "tau": relaxation_time(mean, DT, rate),
        "tau_err": float(np.std(taus, ddof=1) / math.sqrt(pairs)),
        "tail_rate": float(rate),
    }


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    args = p.parse_args()
    rows = ROWS[:2] if args.quick else ROWS
    particles, pairs = (1e5, 2) if args.quick else (1e6, 6)
    print(f"elastic hard disks, cells {CELL} lambda, dt {DT} t_mf, {particles:.0e} particles, "
          f"{pairs} pairs of +-{GAMMA} shear a row")  # fmt: skip
    print(f"{'per cell':>8} {'rounding':>8} {'tau_eta / t_mf':>18} {'tail rate':>10}")
    for per_cell, rounding in rows:
        f = relaxation(per_cell, rounding, particles=int(particles), pairs=pairs)
        tau = f"{f['tau']:10.4f} +- {f['tau_err']:.4f}"
        print(f"{per_cell:8d} {rounding:>8} {tau} {f['tail_rate']:10.4f}")


if __name__ == "__main__":
    main()
