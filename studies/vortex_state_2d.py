"""The two-vortex steady state of the 2D equations and its spectrum: the saddle whose
unstable rate sets the vortex's lifetime (the paper's first open question, Sec. V).

In the Fig. 1 box (alpha 0.95, L = 39 lambda, hard disks) the subspace symmetric under
exchanging x and y (with :math:`u_x` and :math:`u_y`) is invariant.  The 2D spectral
equations of ``evolve --geometry 2d``, integrated from the symmetric flow
:math:`\\mathbf u = a\\,(\\sin k_m y, \\sin k_m x)` for ``S_APPROACH`` (round-off
breaks the symmetry only at rate lambda, from 1e-16), come close to a steady state of
that subspace; Newton on the whole 2D discretisation (dense finite-difference Jacobian,
least-squares steps across the neutral directions) converges to it quadratically.  Its
spectrum gives the unstable rate lambda and the symmetry of its eigenvector (the
exchange's eigenvalue, -1: antisymmetric), to compare with the rate fitted from the
escape times of ``studies/vortex_escape_ns.py``.

Commands::

    python studies/vortex_state_2d.py compute      # about a minute (15 and 21 points)
    python studies/vortex_state_2d.py table

Data: ``docs/data/vortex_state_2d.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg

from ns_granular.core.io import provenance, write_json
from ns_granular.core.scene import GivenState, Scene
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve, make_model
from ns_granular.navier_stokes.initial import fields_from_array
from ns_granular.navier_stokes.pde import make_grid

ALPHA = 0.95
PAPER_L = 39.0
GRIDS = (15, 21)
S_APPROACH = 200.0
FD_STEP = 1e-6
#: Newton's end, its iteration budget, and the least-squares cut-off of the neutral
#: directions.
NEWTON_TOL = 1e-11
NEWTON_ITER = 12
LSTSQ_COND = 1e-10
#: Eigenvalues below this in size are the neutral modes.
NEUTRAL = 1e-4
OUT = Path("docs/data/vortex_state_2d.json")
ESCAPE = Path("docs/data/vortex_escape_ns.json")
#: No figure: ``table`` prints the state and its rate.
FIGURE_FILES: tuple[str, ...] = ()


def _exchange(v: np.ndarray) -> np.ndarray:
    """The exchange of x and y (with u_x and u_y) of fields (4, N, N)."""
    n, ux, uy, T = v
    return np.stack([n.T, uy.T, ux.T, T.T])


def vortex_state(grid: int, s_approach: float = S_APPROACH) -> dict[str, Any]:
    """The two-vortex steady state on ``grid`` points, its residual and spectrum."""
    scene = Scene(ALPHA, 2, L=PAPER_L)
    config = EvolveConfig(scene, geometry="2d", grid=grid)
    g = make_grid(scene.l_M, config.points, make_model(config).grid_dim)
    x, y = g.cell_coords[..., 0], g.cell_coords[..., 1]
    k, a = scene.k_m, scene.theory("paper").omega_tilde
    ones = np.ones_like(x)
    start = fields_from_array(g, np.stack([ones, a * np.sin(k * y), a * np.sin(k * x), ones]))
    near = evolve(
        EvolveConfig(
            scene.with_initial(GivenState(state=start)),
            geometry="2d",
            grid=grid,
            s_max=s_approach,
            steady_tol=1e-13,
        )
    ).state
    shape = near.data.shape
    rate, _ = make_model(config).make_rate_functions(near)

    def f(v: np.ndarray) -> np.ndarray:
        return np.asarray(rate(v.reshape(shape), 0.0)).reshape(-1)

    def jacobian(v: np.ndarray) -> np.ndarray:
        jac = np.empty((v.size, v.size))
        for j in range(v.size):
            step = np.zeros_like(v)
            step[j] = FD_STEP
            jac[:, j] = (f(v + step) - f(v - step)) / (2 * FD_STEP)
        return jac

    v = near.data.reshape(-1).copy()
    history = [float(np.max(np.abs(f(v))))]
    while history[-1] > NEWTON_TOL and len(history) <= NEWTON_ITER:
        v = v + scipy.linalg.lstsq(jacobian(v), -f(v), cond=LSTSQ_COND)[0]
        history.append(float(np.max(np.abs(f(v)))))
    values, vectors = np.linalg.eig(jacobian(v))
    neutral = np.abs(values) < NEUTRAL
    lead = int(np.argmax(np.where(neutral, -np.inf, values.real)))
    mode = vectors[:, lead].real.reshape(shape)
    symmetry = float(np.sum(mode * _exchange(mode)) / np.sum(mode * mode))
    fields = v.reshape(shape)
    xs = (np.arange(grid) + 0.5) * scene.l_M / grid
    wave = np.exp(1j * k * xs)
    n, ux, uy = fields[:3]
    return {
        "grid": grid,
        "residual_history": history,
        "a_x": float(2 * abs(np.mean(uy * wave[:, None])) / math.sqrt(2)),
        "a_y": float(2 * abs(np.mean(ux * wave[None, :])) / math.sqrt(2)),
        "energy_x": float(np.mean(n * uy**2) / 2),
        "energy_y": float(np.mean(n * ux**2) / 2),
        "exchange_asymmetry": float(np.max(np.abs(fields - _exchange(fields)))),
        "unstable": int(np.sum((values.real > 0) & ~neutral)),
        "leading_eigenvalue": float(values[lead].real),
        "leading_imag": float(values[lead].imag),
        "leading_exchange_eigenvalue": symmetry,
        "neutral": int(neutral.sum()),
        "next_eigenvalue": float(np.sort(values.real[~neutral])[-2]),
    }


def compute(out: Path, grids: tuple[int, ...]) -> dict[str, Any]:
    rows = [vortex_state(grid) for grid in grids]
    for r in rows:
        logging.info(
            "%d points: lambda %.5f, residuals %s",
            r["grid"],
            r["leading_eigenvalue"],
            r["residual_history"],
        )
    payload = {
        "alpha": ALPHA,
        "L": PAPER_L,
        "rows": rows,
        **provenance("studies/vortex_state_2d.py compute"),
    }
    if ESCAPE.exists():
        payload["escape_fit_rate"] = json.loads(ESCAPE.read_text())["rate"]
    write_json(out, payload)
    return payload


def table(data: Path) -> list[str]:
    d = json.loads(data.read_text())
    lines = ["points  residual  a_x=a_y   lambda (per s)  exchange  unstable  neutral"]
    for r in d["rows"]:
        lines.append(
            f"{r['grid']:>6}  {r['residual_history'][-1]:8.1e}  {r['a_x']:.5f}  "
            f"{r['leading_eigenvalue']:14.5f}  {r['leading_exchange_eigenvalue']:8.3f}  "
            f"{r['unstable']:>8}  {r['neutral']:>7}"
        )
    if "escape_fit_rate" in d:
        lines.append(f"rate fitted from the escape times: {d['escape_fit_rate']:.5f} per s")
    return lines


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compute", help="the state and its spectrum on each grid")
    c.add_argument("--out", type=Path, default=OUT)
    c.add_argument("--grids", type=int, nargs="+", default=list(GRIDS))
    t = sub.add_parser("table", help="the state and its rate")
    t.add_argument("--data", type=Path, default=OUT)
    args = p.parse_args(argv)
    if args.cmd == "compute":
        compute(args.out, tuple(args.grids))
    print("\n".join(table(args.out if args.cmd == "compute" else args.data)))


if __name__ == "__main__":
    main()
