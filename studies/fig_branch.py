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

from ns_granular.app.plotting import plot_branches, save_figure, stack_branches
from ns_granular.core.io import read_dataset, write_dataset
from ns_granular.core.scene import Scene
from ns_granular.navier_stokes.continuation import BranchConfig, continue_branch

#: The figures this study writes into docs/figures (the documentation's gallery shows them).
FIGURE_FILES = ("fig_branch.png",)

ALPHAS = (0.97, 0.95, 0.9)


def compute(grid: int, R_to: float, alphas: list[float], out: str) -> None:
    branches = {}
    for a in alphas:
        ds = continue_branch(BranchConfig(Scene(a, 2), R_to=R_to, grid=grid)).dataset
        branches[a] = ds
        logging.info(
            "alpha %.2f: %d points, bifurcation at %.8f",
            a,
            ds.sizes["point"],
            ds.attrs["critical_ratio"],
        )
    merged = stack_branches(branches)
    merged.attrs.update(grid=grid, R_to=R_to, dim=2)
    write_dataset(merged, out)


def plot(path: str, png: str) -> None:
    save_figure(plot_branches(read_dataset(path)), png)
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
