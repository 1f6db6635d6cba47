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
    python studies/vortex_state_2d.py plot         # seconds: the states' snapshots

Data: ``docs/data/vortex_state_2d.json``; ``docs/data/vortex_state_2d_fields.nc``, on the
finest grid: the shear state and the two-vortex state of the Fig. 1 box, the vortex's
unstable mode, and the shear state at L/L_c 1.75 with its leading (Hopf, m = 1) mode,
which ``plot`` draws (``docs/figures/fig_states_2d.png``: the density's deviation from
its mean in colour, the flow as arrows).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ns_granular.core.io import provenance, read_dataset, write_dataset, write_json
from ns_granular.core.scene import Scene
from ns_granular.navier_stokes.steady_2d import Steady2DConfig, Steady2DResult, solve_steady_2d

ALPHA = 0.95
PAPER_L = 39.0
GRIDS = (15, 21)
OUT = Path("docs/data/vortex_state_2d.json")
ESCAPE = Path("docs/data/vortex_escape_ns.json")
FIELDS = Path("docs/data/vortex_state_2d_fields.nc")
FIGURE = Path("docs/figures/fig_states_2d.png")
FIGURE_FILES = ("fig_states_2d.png",)
#: Past the 2D boundary (1.568 at alpha 0.95): the shear state whose Hopf mode is drawn.
BEYOND_RATIO = 1.75


def vortex_state(grid: int) -> dict[str, Any]:
    """The two-vortex steady state on ``grid`` points, its residuals and spectrum
    (:func:`ns_granular.navier_stokes.steady_2d.solve_steady_2d`)."""
    res = _solve(Scene(ALPHA, 2, L=PAPER_L), "vortex", grid)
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


def _solve(scene: Scene, state: str, grid: int) -> Steady2DResult:
    return solve_steady_2d(Steady2DConfig(scene, state=state, grid=grid, error_estimate=False))


def snapshots(grid: int, out: Path) -> xr.Dataset:
    """The states and modes that ``plot`` draws, on ``grid`` points."""
    fig1 = Scene(ALPHA, 2, L=PAPER_L)
    shear, vortex = _solve(fig1, "shear", grid), _solve(fig1, "vortex", grid)
    beyond = _solve(Scene(ALPHA, 2, L_over_Lc=BEYOND_RATIO), "shear", grid)
    cases = {
        "shear": (shear, False),
        "vortex": (vortex, False),
        "vortex_unstable_mode": (vortex, True),
        f"shear_{BEYOND_RATIO}": (beyond, False),
        f"shear_{BEYOND_RATIO}_leading_mode": (beyond, True),
    }
    data = {}
    for name, (res, mode) in cases.items():
        fields = res.leading_mode if mode else res.fields
        assert fields is not None, res.message
        data[name] = (("field", "x", "y"), fields)
    ds = xr.Dataset(
        data,
        coords={"field": ["n", "u_x", "u_y", "T"]},
        attrs={
            "alpha": ALPHA,
            "L": PAPER_L,
            "beyond_ratio": BEYOND_RATIO,
            "grid": grid,
            **provenance("studies/vortex_state_2d.py compute"),
        },
    )
    write_dataset(ds, out)
    return ds


def plot(fields: Path, png: Path) -> None:
    """The density's deviation from its mean in colour, the flow as arrows, per panel."""
    import matplotlib.pyplot as plt

    from ns_granular.app.plotting import save_figure

    ds = read_dataset(fields)
    titles = {
        "shear": "shear state, Fig. 1 box",
        "vortex": "two-vortex saddle, Fig. 1 box",
        "vortex_unstable_mode": "its unstable mode (antisymmetric)",
        f"shear_{BEYOND_RATIO}": f"shear state, L/L_c {BEYOND_RATIO}",
        f"shear_{BEYOND_RATIO}_leading_mode": "its Hopf mode (m = 1, real part)",
    }
    fig, axes = plt.subplots(1, len(titles), figsize=(4 * len(titles), 4))
    for ax, (name, title) in zip(axes, titles.items(), strict=True):
        n, ux, uy = (ds[name].sel(field=f).values for f in ("n", "u_x", "u_y"))
        side = np.arange(n.shape[0]) / n.shape[0]
        lim = float(np.abs(n - n.mean()).max())
        ax.pcolormesh(
            side, side, (n - n.mean()).T, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="nearest"
        )
        speed = float(np.hypot(ux, uy).max())  # the longest arrow 1.5 cells long
        scale = speed * n.shape[0] / 1.5
        ax.quiver(side, side, ux.T, uy.T, angles="xy", scale_units="xy", scale=scale)
        ax.set(title=title, xlabel="x / L", ylabel="y / L", aspect="equal")
    save_figure(fig, png)
    logging.info("wrote %s", png)


def compute(out: Path, grids: tuple[int, ...], fields: Path = FIELDS) -> dict[str, Any]:
    snapshots(max(grids), fields)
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
    c.add_argument("--fields", type=Path, default=FIELDS)
    t = sub.add_parser("table", help="the state and its rate")
    t.add_argument("--data", type=Path, default=OUT)
    f = sub.add_parser("plot", help="the states' snapshots")
    f.add_argument("--fields", type=Path, default=FIELDS)
    f.add_argument("--png", type=Path, default=FIGURE)
    args = p.parse_args(argv)
    if args.cmd == "plot":
        plot(args.fields, args.png)
        return
    if args.cmd == "compute":
        compute(args.out, tuple(args.grids), args.fields)
    print("\n".join(table(args.out if args.cmd == "compute" else args.data)))


if __name__ == "__main__":
    main()
