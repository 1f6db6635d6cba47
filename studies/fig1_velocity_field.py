"""Fig. 1: the scaled velocity field u / sqrt(2 theta) at four times, 2D Navier-Stokes.

The paper's Fig. 1 is a DSMC run of hard disks at alpha = 0.95, L = 39 lambda
(L/L_c ~ 1.205): HCS, two vortices, distortion, two shear bands.  This study integrates
the 2D granular Navier-Stokes model from HCS + seeded noise and draws the velocity field
at four times chosen from the recorded state labels (first vortex or shear, the middle
of the transition, and the final shear state).

Expected runtime: about 10 s at the default --grid 21 (spectral, 2 cores).

Commands::

    python studies/fig1_velocity_field.py compute --grid 21 --out out/fig1.nc
    python studies/fig1_velocity_field.py plot out/fig1.nc --png out/fig1.png
"""

from __future__ import annotations

import argparse
import logging

import numpy as np

from ns_granular.app.plotting import plot_velocity_fields, save_figure
from ns_granular.core.io import read_dataset, write_dataset
from ns_granular.core.scene import HCSNoise, Scene
from ns_granular.core.units import tau_from_s
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve

#: The figures this study writes into docs/figures (the documentation's gallery shows them).
FIGURE_FILES = ("fig1_velocity_field.png",)

PAPER_L = 39.0  # lambda
ALPHA = 0.95


def compute(grid: int, noise: float, seed: int, s_max: float, out: str) -> None:
    """Run the 2D model and save observables and snapshots to ``out``."""
    scene = Scene(ALPHA, 2, L=PAPER_L, initial=HCSNoise(noise, seed))
    cfg = EvolveConfig(
        scene,
        geometry="2d",
        grid=grid,
        s_max=s_max,
        sample_interval=5.0,
        snapshot_interval=10.0,
        steady_tol=1e-8,
    )
    res = evolve(cfg, progress=True)
    write_dataset(res.dataset, out)
    logging.info("final state %s after s = %.1f; wrote %s", res.observables.state, res.s_final, out)


def pick_times(ds) -> list[float]:
    """Four snapshot times: first non-HCS label, two during the transition, the end."""
    s = ds["s"].values
    states = ds["state"].values
    snaps = ds["snapshot_s"].values
    active = s[states != "hcs"]
    start = active[0] if active.size else s[0]
    settled = s[(states == "shear") & (s >= start)]
    end = snaps[-1]
    mid = settled[0] if settled.size else (start + end) / 2
    wanted = [start, (start + mid) / 2, mid, end]
    return [float(snaps[np.argmin(np.abs(snaps - w))]) for w in wanted]


def plot(path: str, png: str) -> None:
    """Draw the four velocity fields from a dataset written by :func:`compute`."""
    ds = read_dataset(path)
    l_M = float(ds.attrs["l_M"])
    frames = []
    for t in pick_times(ds):
        snap = ds["snapshots"].sel(snapshot_s=t)
        tau = float(tau_from_s(t, 2))
        frames.append((tau, snap.sel(field="ux").values, snap.sel(field="uy").values))
    stride = max(1, ds.sizes["x"] // 16)
    fig = plot_velocity_fields(
        frames, l_M, stride=stride, title=f"alpha = {ALPHA}, L/L_c = {ds.attrs['L_over_Lc']:.3f}"
    )
    save_figure(fig, png)
    logging.info("wrote %s", png)


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--grid", type=int, default=21)
    c.add_argument("--noise", type=float, default=1e-2)
    c.add_argument("--seed", type=int, default=1)
    c.add_argument("--s-max", type=float, default=5000.0, dest="s_max")
    c.add_argument("--out", default="out/fig1.nc")
    q = sub.add_parser("plot")
    q.add_argument("path")
    q.add_argument("--png", default="out/fig1.png")
    args = p.parse_args(argv)
    if args.step == "compute":
        compute(args.grid, args.noise, args.seed, args.s_max, args.out)
    else:
        plot(args.path, args.png)


if __name__ == "__main__":
    main()
