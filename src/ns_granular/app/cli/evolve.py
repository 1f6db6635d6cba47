"""``ns-granular evolve``: time integration of the granular Navier-Stokes equations."""

from __future__ import annotations

import argparse
from typing import Any

from ns_granular.app.cli.common import (
    add_numerics,
    add_rheology,
    add_scene_args,
    emit,
    scene_from_args,
    show_progress,
)
from ns_granular.core.names import GEOMETRY_NAMES, SOLVER_NAMES


def add_parser(sub: Any) -> None:
    """Add ``evolve`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("evolve", help="integrate the rescaled Navier-Stokes equations")
    add_scene_args(p, need_length=False)
    p.add_argument(
        "--L-over-Lc", type=float, required=True, dest="L_over_Lc", help="box size over L_c"
    )
    p.add_argument(
        "--geometry", choices=GEOMETRY_NAMES, default="1d", help="1D (the shear profile) or 2D"
    )
    add_numerics(p, "spectral")
    add_rheology(p)
    p.add_argument("--noise", type=float, default=1e-3, help="rms of the initial noise")
    p.add_argument("--seed", type=int, default=0, help="seed of the initial noise")
    p.add_argument("--s-max", type=float, default=5000.0, dest="s_max", help="final scaled time s")
    p.add_argument("--solver", choices=SOLVER_NAMES, default="euler", help="time integrator")
    p.add_argument(
        "--wall-budget",
        type=float,
        default=600.0,
        dest="wall_budget",
        help="wall-time budget in seconds",
    )
    p.add_argument("--out", default=None, help="netCDF output file (default: none, not written)")
    p.add_argument("--progress", action="store_true", help="show a progress bar")
    p.set_defaults(handler=cmd_evolve)


def evolve_config(args: argparse.Namespace) -> Any:
    from ns_granular.navier_stokes.evolve import EvolveConfig

    return EvolveConfig(
        scene_from_args(args),
        geometry=args.geometry,
        scheme=args.scheme,
        grid=args.grid,
        s_max=args.s_max,
        solver=args.solver,
        wall_budget_s=args.wall_budget,
        rheology=args.rheology,
    )


def cmd_evolve(args: argparse.Namespace) -> int:
    """``ns-granular evolve``: integrate the rescaled Navier-Stokes equations."""
    from ns_granular.navier_stokes.evolve import evolve

    result = evolve(evolve_config(args), progress=show_progress(args))
    return emit(
        result,
        args,
        title="Navier-Stokes time integration",
        model=f"evolve-{args.geometry}",
    )
