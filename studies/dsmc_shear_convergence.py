"""Convergence of the DSMC shear observables in cell size, time step and particles per cell.

At alpha = 0.95, hard disks, L/L_c = 1.2 (and 1.1 with --ratios), the production
setting of ``studies/fig4_7_dsmc.py`` (cells lambda/4, dt 0.1 mean free times, 10 per
cell) is refined one parameter at a time: cells lambda/6, dt 0.05, 20 per cell.  Each
variant is a sweep of its own (resumable members) under docs/data/shear_convergence.

    python studies/dsmc_shear_convergence.py compute --seeds 1     # ~30 CPU minutes
    python studies/dsmc_shear_convergence.py table                 # the README table

Runtime per member on one core of the development machine: 4-9 minutes.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from ns_granular.sweep import SweepConfig, merge, run_sweep

ROOT = Path(__file__).resolve().parents[1] / "docs" / "data" / "shear_convergence"
PRODUCTION = {"cell_size": 0.25, "dt": 0.1, "per_cell": 10.0}
#: name -> the settings that differ from the production ones
VARIANTS = {
    "cells_0.167": {"cell_size": 1 / 6},
    "dt_0.05": {"dt": 0.05},
    "per_cell_20": {"per_cell": 20.0},
}
KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "a_xx")
PRODUCTION_DIR = ROOT.parent / "shear_sweep"


def config(settings: dict, alpha: float, ratios, seeds: int) -> SweepConfig:
    return SweepConfig("dsmc", (alpha,), tuple(ratios), seeds=seeds, **{**PRODUCTION, **settings})


def compute(alpha: float, ratios, seeds: int, workers: int, scheduler: str) -> None:
    for name, settings in VARIANTS.items():
        logging.info("variant %s", name)
        run_sweep(
            config(settings, alpha, ratios, seeds),
            ROOT / name,
            scheduler=scheduler,
            workers=workers,
            progress=True,
        )


def table(alpha: float, ratios) -> list[str]:
    """Variant - production, in percent of production, with the combined sigma."""
    base = merge(PRODUCTION_DIR)
    lines = ["| L/L_c | variant | " + " | ".join(KEYS) + " |", "|---|---|" + "---|" * len(KEYS)]
    for name in VARIANTS:
        try:
            var = merge(ROOT / name)
        except ValueError:
            continue
        for r in ratios:
            if r not in var["L_over_Lc"].values:
                continue
            cells = []
            for k in KEYS:
                b = base.sel(alpha=alpha, L_over_Lc=r)
                v = var.sel(alpha=alpha, L_over_Lc=r)
                bm, be = float(b[f"{k}_mean"]), float(b[f"{k}_sem"])
                vm, ve = float(v[f"{k}_mean"]), float(v[f"{k}_sem"])
                sig = (be**2 + ve**2) ** 0.5
                cells.append(f"{100 * (vm / bm - 1):+.1f}% ({(vm - bm) / sig:+.1f} sigma)")
            lines.append(f"| {r:g} | {name} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--alpha", type=float, default=0.95)
    c.add_argument("--ratios", type=float, nargs="+", default=[1.2])
    c.add_argument("--seeds", type=int, default=1)
    c.add_argument("--workers", type=int, default=2)
    c.add_argument("--scheduler", default="local")
    t = sub.add_parser("table")
    t.add_argument("--alpha", type=float, default=0.95)
    t.add_argument("--ratios", type=float, nargs="+", default=[1.2])
    args = p.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    if args.step == "compute":
        compute(args.alpha, args.ratios, args.seeds, args.workers, args.scheduler)
    else:
        print("\n".join(table(args.alpha, args.ratios)))


if __name__ == "__main__":
    main()
