"""The two-vortex steady state of the 2D equations and its spectrum: the saddle whose
unstable rate sets the vortex's lifetime (the paper's first open question, Sec. V).

In the Fig. 1 box (alpha 0.95, L = 39 lambda, hard disks) the subspace symmetric under
exchanging x and y (with :math:`u_x` and :math:`u_y`) is invariant; its steady state,
found by :func:`ns_granular.navier_stokes.steady_2d.solve_steady_2d` (symmetric time
integration, then Newton on the whole 2D discretisation), on each grid: its Newton
residuals, its amplitudes, the unstable rate lambda and the symmetry of its eigenvector
(the exchange's eigenvalue, -1: antisymmetric), to compare with the rate fitted from
the escape times of ``studies/vortex_escape_ns.py``.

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

from ns_granular.core.io import provenance, write_json
from ns_granular.core.scene import Scene
from ns_granular.navier_stokes.steady_2d import Steady2DConfig, solve_steady_2d

ALPHA = 0.95
PAPER_L = 39.0
GRIDS = (15, 21)
OUT = Path("docs/data/vortex_state_2d.json")
ESCAPE = Path("docs/data/vortex_escape_ns.json")
#: No figure: ``table`` prints the state and its rate.
FIGURE_FILES: tuple[str, ...] = ()


def vortex_state(grid: int) -> dict[str, Any]:
    """The two-vortex steady state on ``grid`` points, its residuals and spectrum
    (:func:`ns_granular.navier_stokes.steady_2d.solve_steady_2d`)."""
    config = Steady2DConfig(
        Scene(ALPHA, 2, L=PAPER_L), state="vortex", grid=grid, error_estimate=False
    )
    res = solve_steady_2d(config)
    if not res.success:
        return {"grid": grid, "message": res.message}
    amplitude = math.sqrt(2 * res.values["energy_x"])  # a mode's omega~ at n ~ 1
    return {
        "grid": grid,
        "residual_history": res.extra["residual_history"],
        "energy_x": res.values["energy_x"],
        "energy_y": res.values["energy_y"],
        "amplitude": amplitude,
        "leading_eigenvalue": res.values["leading_eigenvalue"],
        "leading_exchange_eigenvalue": res.extra["leading_exchange"],
        "unstable": res.extra["unstable_modes"],
        "neutral": res.extra["neutral_modes"],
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
    lines = ["points  residual  amplitude  lambda (per s)  exchange  unstable  neutral"]
    for r in d["rows"]:
        lines.append(
            f"{r['grid']:>6}  {r['residual_history'][-1]:8.1e}  {r['amplitude']:9.5f}  "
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
