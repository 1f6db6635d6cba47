"""Figs. 4, 6, 7 for full Navier-Stokes: the free-shear branch against the theories.

Continues the steady branch of the 1D model from its bifurcation to L/L_c = 2 for
alpha = 0.97, 0.95, 0.9 (hard disks) and plots A_n, omega~ and zeta*_S/zeta* against
L/L_c with the paper's eqs. (3.20), (3.21), (3.24) and the consistent weakly nonlinear
theory, plus the leading stability eigenvalue along each branch.

Expected runtime: about 10 s at the default --grid 21 (spectral, 2 cores).

Commands::

    python studies/fig_branch.py compute --grid 21 --out out/branch.nc
    python studies/fig_branch.py plot out/branch.nc --png out/branch.png
"""

from __future__ import annotations

import argparse
import logging

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from ns_granular.app.plotting import alpha_colour, save_figure
from ns_granular.core.io import read_dataset, write_dataset
from ns_granular.core.scene import Scene
from ns_granular.core.theory import free_shear_state, weakly_nonlinear_shear_state
from ns_granular.navier_stokes.continuation import BranchConfig, continue_branch

ALPHAS = (0.97, 0.95, 0.9)
KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "L_over_Lc", "stable")


def compute(grid: int, R_to: float, alphas: list[float], out: str) -> None:
    parts = []
    for a in alphas:
        ds = continue_branch(BranchConfig(Scene(a, 2), R_to=R_to, grid=grid)).dataset
        part = ds[list(KEYS)].assign(lead_eig=ds["eig_real"].isel(mode=0))
        parts.append(
            part.expand_dims(alpha=[a]).assign_coords(point=np.arange(part.sizes["point"]))
        )
        logging.info(
            "alpha %.2f: %d points, bifurcation at %.8f",
            a,
            ds.sizes["point"],
            ds.attrs["critical_ratio"],
        )
    merged = xr.concat(parts, dim="alpha", join="outer")
    merged.attrs.update(grid=grid, R_to=R_to, dim=2)
    write_dataset(merged, out)


def plot(path: str, png: str) -> None:
    ds = read_dataset(path)
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    labels = {
        "A_n": "A_n (Fig. 4)",
        "omega_tilde": "omega~ (Fig. 6)",
        "cooling_ratio": "zeta*_S / zeta* (Fig. 7)",
    }
    for a in ds["alpha"].values:
        b = ds.sel(alpha=a).dropna("point", subset=["L_over_Lc"])
        R = b["L_over_Lc"].values
        Rt = np.linspace(1.0005, float(R.max()), 200)
        paper = [free_shear_state(float(a), 2, L_over_Lc=r) for r in Rt]
        wnl = [weakly_nonlinear_shear_state(float(a), 2, L_over_Lc=r) for r in Rt]
        for ax, key in zip(axes[:3], labels, strict=False):
            line = ax.plot(
                R, b[key].values, "o", ms=3, color=alpha_colour(a), label=f"NS, alpha = {a}"
            )[0]
            ax.plot(
                Rt,
                [getattr(p, "A" if key == "A_n" else key) for p in paper],
                "-",
                color=line.get_color(),
                lw=1,
            )
            ax.plot(
                Rt,
                [getattr(w, "A" if key == "A_n" else key) for w in wnl],
                "--",
                color=line.get_color(),
                lw=1,
            )
            ax.set_title(labels[key])
        axes[3].plot(
            R, b["lead_eig"].values, "o-", ms=3, color=alpha_colour(a), label=f"alpha = {a}"
        )
    axes[3].axhline(0, color="k", lw=0.5)
    axes[3].set_title("leading eigenvalue (1D, u_x included)")
    axes[0].legend(fontsize=7, title="solid: paper, dashed: WNL", title_fontsize=7)
    for ax in axes:
        ax.set_xlabel("L / L_c")
        ax.grid(alpha=0.3)
    save_figure(fig, png)
    logging.info("wrote %s", png)


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--grid", type=int, default=21)
    c.add_argument("--to", type=float, default=2.0, dest="R_to")
    c.add_argument("--alphas", type=float, nargs="+", default=list(ALPHAS))
    c.add_argument("--out", default="out/branch.nc")
    q = sub.add_parser("plot")
    q.add_argument("path")
    q.add_argument("--png", default="out/branch.png")
    args = p.parse_args(argv)
    if args.step == "compute":
        compute(args.grid, args.R_to, args.alphas, args.out)
    else:
        plot(args.path, args.png)


if __name__ == "__main__":
    main()
