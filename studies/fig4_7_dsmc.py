"""Figs. 4-7 with DSMC points: A_n, A_T, omega~ and the cooling ratio against L/L_c.

The DSMC free shear state (:mod:`dsmc.shear`, the theory start, cells lambda/4,
dt 0.1 mean free times, 10 particles per cell, 2 seeds per point) for alpha = 0.9 and
0.95 (0.97 where time allowed), hard disks, beside 1D Navier-Stokes (Newton), the
paper's theory and the weakly nonlinear theory.

Steps (each resumable; ``compute`` skips finished members and resumes started ones):

    python studies/fig4_7_dsmc.py compute --alpha 0.9 0.95 --workers 2     # ~1 CPU hour
    python studies/fig4_7_dsmc.py merge                                     # seconds
    python studies/fig4_7_dsmc.py plot --out docs/figures                   # seconds
    python studies/fig4_7_dsmc.py table                                     # the README table

Data: ``docs/data/shear_sweep/members/*.nc`` (one small file per DSMC run, committed),
merged into ``docs/data/shear_sweep.nc``; checkpoints of unfinished runs lie in
``docs/data/shear_sweep/checkpoints`` (not committed).  Runtime per member on one
core of the development machine: 1-6 minutes at alpha 0.9, 4-20 at 0.95.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from ns_granular.io import read_dataset, write_dataset
from ns_granular.plotting import save_figure
from ns_granular.sweep import SweepConfig, merge, run_sweep

DATA = Path(__file__).resolve().parents[1] / "docs" / "data"
SWEEP_DIR = DATA / "shear_sweep"
MERGED = DATA / "shear_sweep.nc"
RATIOS = (1.05, 1.1, 1.2, 1.35, 1.5)
ALPHAS = (0.9, 0.95)
SEEDS = 2
#: (DSMC key, figure, axis label) of Figs. 4-7.
FIGURES = (
    ("A_n", "fig4_A_n", "A_n"),
    ("A_T", "fig5_A_T", "A_T"),
    ("omega_tilde", "fig6_omega", "omega~"),
    ("cooling_ratio", "fig7_cooling", "zeta*_S / zeta*"),
)
KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio")


#: ``--quick``: a cheap box (alpha 0.7, L_c about 15 lambda), coarse cells, short runs.
QUICK = {"cell_size": 0.5, "window": 60.0, "settle": 10.0}


def sweep_config(model: str, alphas, ratios, seeds: int = SEEDS, **options) -> SweepConfig:
    return SweepConfig(model, tuple(alphas), tuple(ratios), seeds=seeds, **options)


def compute(
    alphas, ratios, seeds: int, workers: int, scheduler: str, directory: Path, **options
) -> None:
    config = sweep_config("dsmc", alphas, ratios, seeds, **options)
    run_sweep(config, directory, scheduler=scheduler, workers=workers, progress=True)


def merge_all(directory: Path, out: Path) -> xr.Dataset:
    """The DSMC members and the three Navier-Stokes/theory models at the same points."""
    dsmc = merge(directory)
    alphas, ratios = dsmc["alpha"].values, dsmc["L_over_Lc"].values
    parts = [
        dsmc[[f"{k}_{s}" for k in KEYS for s in ("mean", "sem", "count")]].rename(
            {f"{k}_{s}": f"dsmc_{k}_{s}" for k in KEYS for s in ("mean", "sem", "count")}
        )
    ]
    for model in ("newton", "paper", "wnl"):
        ds = run_sweep(sweep_config(model, alphas, ratios), directory / model, scheduler="serial")
        parts.append(
            ds[[f"{k}_mean" for k in KEYS]].rename({f"{k}_mean": f"{model}_{k}" for k in KEYS})
        )
    out_ds = xr.merge(parts)
    out_ds.attrs.update(dsmc.attrs)
    out_ds.attrs["script"] = "studies/fig4_7_dsmc.py merge"
    write_dataset(out_ds, out)
    return out_ds


def table(ds: xr.Dataset) -> list[str]:
    """Markdown rows: DSMC (+- sem) and its difference from Navier-Stokes in percent and sigma."""
    rows = [
        "| alpha | L/L_c | seeds | " + " | ".join(f"{k} DSMC (NS), diff" for k in KEYS[:4]) + " |",
        "|---|---|---|" + "---|" * 4,
    ]
    for a in ds["alpha"].values:
        for r in ds["L_over_Lc"].values:
            p = ds.sel(alpha=a, L_over_Lc=r)
            count = int(p["dsmc_A_n_count"])
            if count == 0:
                continue
            cells = []
            for k in KEYS[:4]:
                m, e, ns = (
                    float(p[f"dsmc_{k}_mean"]),
                    float(p[f"dsmc_{k}_sem"]),
                    float(p[f"newton_{k}"]),
                )
                cells.append(
                    f"{m:.4f} +- {e:.4f} ({ns:.4f}), {100 * (m / ns - 1):+.1f}% "
                    f"({(m - ns) / e:+.1f} sigma)"
                )
            rows.append(f"| {a:g} | {r:g} | {count} | " + " | ".join(cells) + " |")
    return rows


def plot(ds: xr.Dataset, out: Path) -> list[Path]:
    from ns_granular.theory import free_shear_state, weakly_nonlinear_shear_state

    paths = []
    fine = np.linspace(1.0005, max(1.6, float(ds["L_over_Lc"].max()) + 0.05), 120)
    colours = dict(zip(ds["alpha"].values, ("C0", "C1", "C2", "C3"), strict=False))
    for key, name, label in FIGURES:
        fig = Figure(figsize=(5, 3.6), layout="constrained")
        ax = fig.subplots()
        for a in ds["alpha"].values:
            c = colours[a]
            p = ds.sel(alpha=a)
            ax.errorbar(
                p["L_over_Lc"],
                p[f"dsmc_{key}_mean"],
                yerr=p[f"dsmc_{key}_sem"],
                fmt="o",
                color=c,
                label=f"DSMC, alpha {a:g}",
            )
            ax.plot(p["L_over_Lc"], p[f"newton_{key}"], "-", color=c, label=f"Navier-Stokes, {a:g}")
            th_key = "A" if key in ("A_n", "A_T") else key
            paper = [getattr(free_shear_state(a, 2, L_over_Lc=r), th_key) for r in fine]
            wnl = [getattr(weakly_nonlinear_shear_state(a, 2, L_over_Lc=r), th_key) for r in fine]
            ax.plot(fine, paper, ":", color=c, lw=1)
            ax.plot(fine, wnl, "--", color=c, lw=1)
        ax.set_xlabel("L / L_c")
        ax.set_ylabel(label)
        ax.set_title(
            f"{label}: DSMC (points), NS (solid), paper (dotted), WNL (dashed)", fontsize=8
        )
        ax.legend(fontsize=6)
        paths.append(save_figure(fig, out / f"{name}.png"))
    return paths


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--alpha", type=float, nargs="+", default=list(ALPHAS))
    c.add_argument("--L-over-Lc", type=float, nargs="+", default=list(RATIOS), dest="ratios")
    c.add_argument("--seeds", type=int, default=SEEDS)
    c.add_argument("--workers", type=int, default=2)
    c.add_argument("--scheduler", default="local")
    c.add_argument("--dir", type=Path, default=SWEEP_DIR)
    c.add_argument("--quick", action="store_true", help="alpha 0.7, coarse cells: a smoke test")
    m = sub.add_parser("merge")
    m.add_argument("--dir", type=Path, default=SWEEP_DIR)
    m.add_argument("--out", type=Path, default=MERGED)
    pl = sub.add_parser("plot")
    pl.add_argument("--data", type=Path, default=MERGED)
    pl.add_argument("--out", type=Path, default=Path("docs/figures"))
    t = sub.add_parser("table")
    t.add_argument("--data", type=Path, default=MERGED)
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    if args.step == "compute":
        options = QUICK if args.quick else {}
        alphas, ratios = ([0.7], [1.3, 1.4]) if args.quick else (args.alpha, args.ratios)
        compute(alphas, ratios, args.seeds, args.workers, args.scheduler, args.dir, **options)
    elif args.step == "merge":
        merge_all(args.dir, args.out)
        print(f"wrote {args.out}")
    elif args.step == "plot":
        for path in plot(read_dataset(args.data), args.out):
            print(f"wrote {path}")
    else:
        print("\n".join(table(read_dataset(args.data))))


if __name__ == "__main__":
    main()
