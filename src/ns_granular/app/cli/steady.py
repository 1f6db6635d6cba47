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
from ns_granular.core.names import GEOMETRY_NAMES, STATE_2D_NAMES


def add_parser(sub: Any) -> None:
    """Add ``steady`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("steady", help="Newton solve of the steady free shear state (1D)")
    add_scene_args(p, need_length=False)
    p.add_argument(
        "--L-over-Lc", type=float, required=True, dest="L_over_Lc", help="box size over L_c (> 1)"
    )
    add_numerics(p, "spectral")
    add_rheology(p)
    p.add_argument(
        "--geometry",
        choices=GEOMETRY_NAMES,
        default="1d",
        help="1d: the shear state's profiles; 2d: the square box of disks, with the "
        "spectrum (spectral only, 15 points by default)",
    )
    p.add_argument(
        "--state",
        choices=STATE_2D_NAMES,
        default="shear",
        help="2d: the shear state or the two-vortex state (symmetric under exchanging x and y)",
    )
    p.add_argument(
        "--aspect",
        type=float,
        default=1.0,
        help="2d shear state: the box's side along the bands over the side across them "
        "(default 1, the square box); its spectrum is reported per block along the bands",
    )
    p.add_argument("--out", default=None, help="netCDF output file (default: none, not written)")
    p.set_defaults(handler=cmd_steady)


def cmd_steady(args: argparse.Namespace) -> int:
    """``ns-granular steady``: Newton solve of the free shear state (1D model)."""
    if args.geometry == "2d":
        return _steady_2d(args)
    if args.aspect != 1:
        from ns_granular.core.validate import ParameterError

        msg = "{aspect} is a property of the 2d box: add {geometry} 2d"
        raise ParameterError(msg, "aspect", "geometry")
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


def _steady_2d(args: argparse.Namespace) -> int:
    """``steady --geometry 2d``: Newton on the 2D discretisation, with its spectrum."""
    from ns_granular.core.validate import ParameterError
    from ns_granular.navier_stokes.steady_2d import Steady2DConfig, solve_steady_2d

    if args.rheology != "newtonian" or args.scheme != "spectral":
        msg = (
            "{geometry} 2d solves Navier-Stokes on the spectral grid: leave {rheology} and {scheme}"
        )
        raise ParameterError(msg, "geometry", "rheology", "scheme")
    cfg = Steady2DConfig(
        scene_from_args(args),
        state=args.state,
        grid=15 if args.grid is None else args.grid,
        aspect=args.aspect,
    )
    return emit(solve_steady_2d(cfg), args, title=f"Steady 2D {args.state} state (Newton)")
