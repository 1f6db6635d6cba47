"""``ns-granular kinetic``: the free shear state of a kinetic model (1D), or its branch."""

from __future__ import annotations

import argparse
from typing import Any

from ns_granular.app.cli.common import add_scene_args, emit, scene_from_args, show_progress
from ns_granular.core.names import KINETIC_MODEL_NAMES


def add_parser(sub: Any) -> None:
    """Add ``kinetic`` to the sub-command parsers ``sub``."""
    p = sub.add_parser(
        "kinetic", help="kinetic-model (BGK, Shakhov) free shear state or branch (1D)"
    )
    add_scene_args(p, need_length=False)
    p.add_argument(
        "--L-over-Lc", type=float, required=True, dest="L_over_Lc", help="box size over L_c (> 1)"
    )
    p.add_argument(
        "--model",
        choices=KINETIC_MODEL_NAMES,
        default="shakhov",
        help="kinetic model (default shakhov: Appendix A's eta* and kappa*)",
    )
    p.add_argument("--nx", type=int, default=15, help="points in space, odd (default 15)")
    p.add_argument(
        "--nv", type=int, default=None, help="velocity points per axis (default: spacing 0.46)"
    )
    p.add_argument(
        "--c-max",
        type=float,
        default=None,
        dest="c_max",
        help="velocity cut-off in thermal speeds (default: flow + 7 thermal speeds, >= 9)",
    )
    p.add_argument(
        "--to",
        type=float,
        default=None,
        dest="R_to",
        help="continue the branch from --L-over-Lc to this L/L_c (default: one point)",
    )
    p.add_argument("--points", type=int, default=5, help="points of a branch (default 5)")
    p.add_argument("--no-errors", action="store_true", help="skip the coarser-grid error solves")
    p.add_argument("--out", default=None, help="netCDF output file (default: none, not written)")
    p.set_defaults(handler=cmd_kinetic)


def cmd_kinetic(args: argparse.Namespace) -> int:
    """``ns-granular kinetic``: one steady state, or a branch with ``--to``."""
    import numpy as np

    from ns_granular.kinetic.steady import KineticConfig, continue_kinetic, solve_kinetic

    cfg = KineticConfig(
        scene_from_args(args),
        model=args.model,
        nx=args.nx,
        nv=args.nv,
        c_max=args.c_max,
        estimate_error=not args.no_errors,
    )
    if args.R_to is None:
        return emit(
            solve_kinetic(cfg),
            args,
            title=f"Kinetic free shear state ({args.model})",
            model="kinetic",
        )
    ratios = np.linspace(args.L_over_Lc, args.R_to, args.points)
    branch = continue_kinetic(cfg, ratios, progress=show_progress(args))
    return emit(branch, args, title=f"Kinetic branch ({args.model})")
