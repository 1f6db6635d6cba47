"""``ns-granular steady``: Newton solve of the steady free shear state (1D)."""

from __future__ import annotations

import argparse
from typing import Any

from ns_granular.app.cli.common import (
    add_numerics,
    add_rheology,
    add_scene_args,
    emit,
    scene_from_args,
)


def add_parser(sub: Any) -> None:
    """Add ``steady`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("steady", help="Newton solve of the steady free shear state (1D)")
    add_scene_args(p, need_length=False)
    p.add_argument(
        "--L-over-Lc", type=float, required=True, dest="L_over_Lc", help="box size over L_c (> 1)"
    )
    add_numerics(p, "spectral")
    add_rheology(p)
    p.add_argument("--out", default=None, help="netCDF output file (default: none, not written)")
    p.set_defaults(handler=cmd_steady)


def cmd_steady(args: argparse.Namespace) -> int:
    """``ns-granular steady``: Newton solve of the free shear state (1D model)."""
    from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

    cfg = SteadyConfig(
        scene_from_args(args), scheme=args.scheme, grid=args.grid, rheology=args.rheology
    )
    return emit(
        solve_steady(cfg),
        args,
        title="Steady free shear state (Newton)",
        model="newton",
    )
