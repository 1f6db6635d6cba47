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

from ns_granular.app.sweep import SweepConfig, merge, run_sweep

ROOT = Path(__file__).resolve().parents[1] / "docs" / "data" / "shear_convergence"
PRODUCTION = {"cell_size": 0.25, "dt": 0.1, "per_cell": 10.0}
#: name -> the settings that differ from the production ones
VARIANTS = {
    "cells_0.167": {"cell_size": 1 / 6},
    "dt_0.05": {"dt": 0.05},
    "per_cell_20": {"per_cell": 20.0},
}
KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "a_xx")
#: ``--quick``: alpha 0.7 (a cheap box), coarse production cells, short windows.
QUICK = {"cell_size": 0.5, "window": 40.0, "settle": 10.0}
PRODUCTION_DIR = ROOT.parent / "shear_sweep"


def config(settings: dict, alpha: float, ratios, seeds: int, base: dict) -> SweepConfig:
    return SweepConfig("dsmc", (alpha,), tuple(ratios), seeds=seeds, **{**base, **settings})


def compute(
    alpha: float,
    ratios,
    seeds: int,
    workers: int,
    scheduler: str,
    root: Path = ROOT,
    base: dict | None = None,
) -> None:
    """Run every variant; outside the default ROOT also the production setting itself
    (in ROOT the production runs are the Figs. 4-7 sweep's)."""
    base = PRODUCTION if base is None else base
    variants = VARIANTS if root == ROOT else {"production": {}, **VARIANTS}
    for name, settings in variants.items():
        logging.info("variant %s", name)
        run_sweep(
            config(settings, alpha, ratios, seeds, base),
            root / name,
            scheduler=scheduler,
            workers=workers,
            progress=True,
        )


def table(alpha: float, ratios, root: Path = ROOT) -> list[str]:
    """Variant - production, in percent of production, with the combined sigma."""
    base = merge(PRODUCTION_DIR if root == ROOT else root / "production")
    lines = ["| L/L_c | variant | " + " | ".join(KEYS) + " |", "|---|---|" + "---|" * len(KEYS)]
    for name in VARIANTS:
        try:
            var = merge(root / name)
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


def main(argv: list[str] | None = None) -> None:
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
    c.add_argument("--root", type=Path, default=ROOT)
    c.add_argument("--quick", action="store_true", help="alpha 0.7, coarse: a smoke test")
    t = sub.add_parser("table")
    t.add_argument("--alpha", type=float, default=0.95)
    t.add_argument("--ratios", type=float, nargs="+", default=[1.2])
    t.add_argument("--root", type=Path, default=ROOT)
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    if args.step == "compute":
        if args.quick:
            compute(0.7, [1.3], 1, 1, "serial", args.root, {**PRODUCTION, **QUICK})
        else:
            compute(args.alpha, args.ratios, args.seeds, args.workers, args.scheduler, args.root)
    else:
        print("\n".join(table(args.alpha, args.ratios, args.root)))


if __name__ == "__main__":
    main()
