"""The particle-number bias of NTC and of simplified Bernoulli trials on the shear state.

At alpha 0.95, L/L_c 1.2 (hard disks), cells lambda/4 (the production's), the DSMC with
simplified Bernoulli trials (``collisions="sbt"``, Stefanov 2011) runs at 5, 10 and 20
particles per cell and dt 0.1 mean free times, and at 5 and 10 per cell at dt 0.05 and
(10 per cell) 0.2: its time-step dependence at few particles per cell.  The table sets
each setting, and NTC's at 10, 20 and 40 per cell (the Boltzmann-limit design's
members), against the Boltzmann limit of ``docs/data/boltzmann_limits.json``, in percent
and in combined errors (the limit's checked error and the setting's standard error over
seeds).

    nice -n 19 python studies/dsmc_sbt.py compute --seeds 2   # about 30 CPU minutes
    python studies/dsmc_sbt.py table                          # Markdown, to stdout

Members (resumable, checkpointed) live under ``docs/data/sbt/<setting>``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path

import numpy as np

from ns_granular.app.sweep import SweepConfig, merge, run_sweep

DATA = Path(__file__).resolve().parents[1] / "docs" / "data"
ROOT = DATA / "sbt"
LIMITS = DATA / "boltzmann_limits.json"
POINT = (0.95, 1.2)
CELL = 0.25
#: setting -> (per cell, dt); run in this order, cheapest first
SBT = {
    "sbt_per_cell_5": (5.0, 0.1),
    "sbt_per_cell_10": (10.0, 0.1),
    "sbt_per_cell_5_dt_0.05": (5.0, 0.05),
    "sbt_per_cell_20": (20.0, 0.1),
    "sbt_per_cell_10_dt_0.05": (10.0, 0.05),
    "sbt_per_cell_10_dt_0.2": (10.0, 0.2),
}
#: NTC's members at the same cells and dt: (label, per cell, folder)
NTC = (
    ("ntc_per_cell_10", 10.0, DATA / "shear_sweep"),
    ("ntc_per_cell_20", 20.0, DATA / "shear_convergence" / "per_cell_20"),
    ("ntc_per_cell_40", 40.0, DATA / "shear_convergence" / "per_cell_40"),
)
KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "a_xx")


def compute(seeds: int, root: Path = ROOT) -> None:
    """Run every SBT setting, seed by seed."""
    alpha, ratio = POINT
    for seed in range(seeds):
        for name, (per_cell, dt) in SBT.items():
            cfg = SweepConfig(
                "dsmc", (alpha,), (ratio,), seeds=1, first_seed=seed, cell_size=CELL,
                dt=dt, per_cell=per_cell, collisions="sbt",
            )  # fmt: skip
            logging.info("seed %d: %s", seed, name)
            run_sweep(cfg, root / name, scheduler="serial", progress=True)


def setting_values(folder: Path) -> dict[str, tuple[float, float, int]] | None:
    """Mean over seeds, its standard error and the seed count of each observable at the
    point (None: no finished member)."""
    try:
        ds = merge(folder)
    except ValueError:
        return None
    alpha, ratio = POINT
    if alpha not in ds["alpha"].values or ratio not in ds["L_over_Lc"].values:
        return None
    p = ds.sel(alpha=alpha, L_over_Lc=ratio)
    out = {}
    for k in KEYS:
        v, s = p[k].values, p[f"{k}_stderr"].values
        keep = np.isfinite(v)
        if not keep.any():
            return None
        v, s = v[keep], s[keep]
        # the seeds' scatter where there are several, else the member's own error
        sem = (
            float(np.std(v, ddof=1) / math.sqrt(v.size))
            if v.size > 2
            else float(np.sqrt(np.sum(s**2)) / v.size)
        )
        out[k] = (float(v.mean()), sem, int(v.size))
    return out


def table(root: Path = ROOT) -> list[str]:
    """Markdown: each setting against the Boltzmann limit."""
    limits = json.loads(LIMITS.read_text())["points"]
    limit = next(p for p in limits if (p["alpha"], p["L_over_Lc"]) == POINT)
    rows = [(name, SBT[name][0], SBT[name][1], root / name) for name in SBT]
    rows += [(label, pc, 0.1, folder) for label, pc, folder in NTC]
    lines = [
        f"alpha {POINT[0]}, L/L_c {POINT[1]}, cells lambda/4: setting / limit - 1 in percent "
        "(combined sigma)\n",
        "| setting | per cell | dt | seeds | " + " | ".join(KEYS) + " |",
        "|---|---|---|---|" + "---|" * len(KEYS),
    ]
    for name, pc, dt, folder in rows:
        vals = setting_values(folder)
        if vals is None:
            continue
        cells = []
        for k in KEYS:
            mean, sem, _ = vals[k]
            q0 = limit[k]["limit"]
            err = limit[k].get("checked_error", limit[k]["limit_error"])
            cells.append(
                f"{100 * (mean / q0 - 1):+.1f}% ({(mean - q0) / math.hypot(sem, err):+.1f})"
            )
        seeds = vals[KEYS[0]][2]
        lines.append(f"| {name} | {pc:g} | {dt:g} | {seeds} | " + " | ".join(cells) + " |")
    return lines


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute", help="run the SBT settings (resumable)")
    c.add_argument("--seeds", type=int, default=2, help="seeds per setting (default 2)")
    c.add_argument("--root", type=Path, default=ROOT, help="where the settings' sweeps live")
    t = sub.add_parser("table", help="the settings against the Boltzmann limit")
    t.add_argument("--root", type=Path, default=ROOT, help="where the settings' sweeps live")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    if args.step == "compute":
        compute(args.seeds, root=args.root)
    else:
        print("\n".join(table(root=args.root)))


if __name__ == "__main__":
    main()
