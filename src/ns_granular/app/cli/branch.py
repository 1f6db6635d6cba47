"""``ns-granular branch``: continuation of the shear branch in L/L_c (1D)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ns_granular.app.cli.common import (
    add_numerics,
    add_scene_args,
    emit,
    show_progress,
)


def add_parser(sub: Any) -> None:
    """Add ``branch`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("branch", help="continuation of the shear branch in L/L_c (1D)")
    add_scene_args(p, need_length=False)
    p.add_argument("--from", type=float, default=1.0, dest="R_from", help="first L/L_c recorded")
    p.add_argument("--to", type=float, default=2.0, dest="R_to", help="last L/L_c")
    add_numerics(p, "spectral")
    p.add_argument(
        "--ds-max",
        type=float,
        default=0.2,
        dest="ds_max",
        help="largest arclength step (rms field change)",
    )
    p.add_argument(
        "--out", default=None, help="netCDF file of the branch (default: none, not written)"
    )
    p.add_argument(
        "--plot",
        default=None,
        help="PNG of the branch against the theories, with its stability (Figs. 4, 6, 7; "
        "default: none)",
    )
    p.set_defaults(handler=cmd_branch)


def cmd_branch(args: argparse.Namespace) -> int:
    """``ns-granular branch``: pseudo-arclength continuation of the shear branch."""
    from ns_granular.core.scene import Scene
    from ns_granular.navier_stokes.continuation import BranchConfig, continue_branch

    cfg = BranchConfig(
        Scene(args.alpha, args.dim),
        R_from=args.R_from,
        R_to=args.R_to,
        scheme=args.scheme,
        grid=args.grid,
        ds_max=args.ds_max,
    )
    res = continue_branch(cfg, progress=show_progress(args))
    if args.plot is not None:
        from ns_granular.app.plotting import plot_branches, save_figure, stack_branches

        fig = plot_branches(stack_branches({args.alpha: res.dataset}))
        print(f"wrote {save_figure(fig, args.plot)}", file=sys.stderr)
    return emit(res, args, title="Shear branch")
