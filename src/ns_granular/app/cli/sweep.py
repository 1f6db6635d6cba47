"""``ns-granular sweep``: a model over (alpha, L/L_c, seed), members resumable."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ns_granular.app.cli.common import (
    DEFAULT_DIM,
    DSMC_TAU_MAX,
    EXIT_NOT_CONVERGED,
    add_cells,
    add_collisions,
    add_initial,
    jsonable_tree,
    show_progress,
)
from ns_granular.core.names import COEFFICIENT_NAMES, FIDELITY_NAMES, SOLVE_MODEL_NAMES


def add_parser(sub: Any) -> None:
    """Add ``sweep`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("sweep", help="a model over (alpha, L/L_c, seed) on dask.distributed")
    p.add_argument(
        "--model",
        choices=SOLVE_MODEL_NAMES,
        default="dsmc",
        help="the description run at every point",
    )
    p.add_argument(
        "--fidelity",
        choices=FIDELITY_NAMES,
        default="default",
        help="the model's resolution preset (the DSMC takes the options below)",
    )
    p.add_argument("--alpha", type=float, nargs="+", required=True, help="restitution coefficients")
    p.add_argument(
        "--L-over-Lc",
        type=float,
        nargs="+",
        required=True,
        dest="L_over_Lc",
        help="box sizes over L_c (each > 1)",
    )
    p.add_argument(
        "--dim", type=int, default=DEFAULT_DIM, help="2 (hard disks) or 3 (hard spheres)"
    )
    p.add_argument(
        "--coefficients",
        choices=COEFFICIENT_NAMES,
        default="granular",
        help="transport-coefficient set of the scene (it sets L_c)",
    )
    p.add_argument("--seeds", type=int, default=1, help="DSMC seeds per point")
    p.add_argument("--seed", type=int, default=0, help="first seed")
    add_cells(p, 0.25, 0.1)
    p.add_argument(
        "--per-cell",
        type=float,
        default=10.0,
        dest="per_cell",
        help="DSMC particles per collision cell",
    )
    add_collisions(p)
    add_initial(p)
    p.add_argument(
        "--tau-max",
        type=float,
        default=DSMC_TAU_MAX,
        dest="tau_max",
        help="DSMC: give up after this many collisions per particle",
    )
    p.add_argument(
        "--window",
        type=float,
        default=None,
        help="DSMC: collisions per particle averaged (default: 8 relaxation times)",
    )
    p.add_argument(
        "--settle",
        type=float,
        default=None,
        help="DSMC: collisions per particle of shear before the window "
        "(default: 4 or 6 relaxation times)",
    )
    p.add_argument("--dir", required=True, help="folder of the members (resumable)")
    p.add_argument(
        "--beside",
        action="store_true",
        help="add this sweep's members beside members of other settings in --dir "
        "(refused otherwise)",
    )
    p.add_argument(
        "--scheduler",
        default="local",
        help="'local' (a dask LocalCluster), 'serial', 'slurm' or 'pbs' (batch jobs of "
        "dask-jobqueue: pip install 'ns-granular[hpc]'), or a dask scheduler address",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        help="worker processes of 'local', batch jobs of 'slurm' or 'pbs'",
    )
    p.add_argument(
        "--cluster-option",
        action="append",
        default=[],
        dest="cluster_options",
        metavar="KEY=VALUE",
        help="an option of the batch cluster, repeatable: queue=normal, account=granular, "
        "cores=16 (one worker process per core), memory=32GB, walltime=12:00:00 "
        "(default: 1 core, 2GB, 24:00:00)",
    )
    p.add_argument(
        "--out", default=None, help="netCDF file of the merged sweep (default: none, not written)"
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=cmd_sweep)


def cluster_options(pairs: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs as the batch cluster's options (integers as integers)."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            msg = f"--cluster-option {pair!r} is not KEY=VALUE (e.g. queue=normal)"
            raise ValueError(msg)
        out[key.replace("-", "_")] = int(value) if value.isdigit() else value
    return out


def cmd_sweep(args: argparse.Namespace) -> int:
    """``ns-granular sweep``: a model over (alpha, L/L_c, seed), members resumable."""
    from ns_granular.app.sweep import SweepConfig, run_sweep

    cfg = SweepConfig(
        args.model,
        tuple(args.alpha),
        tuple(args.L_over_Lc),
        dim=args.dim,
        coefficients=args.coefficients,
        fidelity=args.fidelity,
        seeds=args.seeds,
        first_seed=args.seed,
        cell_size=args.cell_size,
        dt=args.dt,
        per_cell=args.per_cell,
        collisions=args.collisions,
        initial=args.initial,
        tau_max=args.tau_max,
        window=args.window,
        settle=args.settle,
    )
    from tqdm.contrib.logging import logging_redirect_tqdm

    with logging_redirect_tqdm():  # a fault's one line keeps the progress bar whole
        ds = run_sweep(
            cfg,
            args.dir,
            scheduler=args.scheduler,
            workers=args.workers,
            progress=show_progress(args),
            beside=args.beside,
            cluster_options=cluster_options(args.cluster_options),
        )
    if args.out:
        from ns_granular.core.io import write_dataset

        write_dataset(ds, args.out)
    unconverged = json.loads(ds.attrs["unconverged"])
    # seeded models: mean +- sem over the seeds; deterministic: value +- error bound
    spread = "_sem" if "A_n_sem" in ds else "_error"
    rows = []
    for a in ds["alpha"].values:
        for r in ds["L_over_Lc"].values:
            p = ds.sel(alpha=a, L_over_Lc=r)
            row: dict[str, Any] = {"alpha": float(a), "L_over_Lc": float(r)}
            for k in ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio"):
                row[k] = float(p[f"{k}_mean"])
                row[k + spread] = float(p[k + spread])
            row["members"] = int(p["members_count"])
            row["converged"] = int(p["A_n_count"])
            row["stopped"] = [
                f"seed {u['seed']}: {u['message']}"
                for u in unconverged
                if (u["alpha"], u["L_over_Lc"]) == (row["alpha"], row["L_over_Lc"])
            ]
            rows.append(row)
    code = EXIT_NOT_CONVERGED if unconverged else 0
    if args.json:
        payload = {"model": args.model, "dir": str(args.dir), "points": rows}
        print(json.dumps(jsonable_tree(payload)))
    else:
        over = (
            "mean +- sem over the converged seeds"
            if spread == "_sem"
            else "one member, +- its numerical error bound"
        )
        print(f"Sweep of {args.model} in {args.dir} ({over} per point)")
        for row in rows:
            vals = "  ".join(
                f"{k} {row[k]:.5g} +- {row[k + spread]:.2g}"
                for k in ("A_n", "A_T", "omega_tilde", "cooling_ratio")
            )
            count = f"{row['converged']} of {row['members']}"
            print(f"  alpha {row['alpha']:g}  L/L_c {row['L_over_Lc']:g}  ({count})  {vals}")
    for row in rows:
        if row["stopped"]:
            print(
                f"ns-granular sweep: alpha {row['alpha']:g}, L/L_c {row['L_over_Lc']:g}: "
                f"{row['converged']} of {row['members']} members converged; "
                + "; ".join(row["stopped"]),
                file=sys.stderr,
            )
    return code
