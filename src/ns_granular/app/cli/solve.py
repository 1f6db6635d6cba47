"""``ns-granular solve``: the cheapest model whose error meets ``--rtol``."""

from __future__ import annotations

import argparse
from typing import Any

from ns_granular.app.cli.common import (
    DEFAULT_L,
    add_scene_args,
    emit,
    scene_from_args,
    show_progress,
)
from ns_granular.core.names import (
    SOLVE_DEFAULT_OBSERVABLES,
    SOLVE_MODEL_NAMES,
    SOLVE_OBSERVABLE_NAMES,
)


def add_parser(sub: Any) -> None:
    """Add ``solve`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("solve", help="the cheapest model whose error meets --rtol")
    add_scene_args(p, need_length=True)
    p.add_argument(
        "--ask",
        choices=("final", "transient", "field"),
        default="final",
        help="the steady observables, their time series, or the 2D fields",
    )
    p.add_argument(
        "--rtol",
        type=float,
        default=None,
        help="relative total error wanted (default: none, the default model answers)",
    )
    p.add_argument(
        "--model",
        choices=("auto", *SOLVE_MODEL_NAMES),
        default="auto",
        help="the description to use; auto: the cheapest that meets --rtol",
    )
    p.add_argument(
        "--fidelity",
        choices=("fast", "default", "accurate"),
        default=None,
        help="grid or particle resolution of the model (default: default)",
    )
    p.add_argument(
        "--budget",
        type=float,
        default=None,
        help="wall-time budget in seconds (default: none; a DSMC run gets 600 s)",
    )
    p.add_argument(
        "--observables",
        nargs="+",
        default=list(SOLVE_DEFAULT_OBSERVABLES),
        choices=SOLVE_OBSERVABLE_NAMES,
        help="the observables whose error must meet --rtol (a_xx: kinetic, boltzmann and dsmc "
        "only; "
        f"default: {' '.join(SOLVE_DEFAULT_OBSERVABLES)})",
    )
    p.add_argument(
        "--out",
        default=None,
        help="netCDF output file (the model's data) (default: none, not written)",
    )
    p.set_defaults(handler=cmd_solve)


def cmd_solve(args: argparse.Namespace) -> int:
    """``ns-granular solve``: the cheapest model whose error meets ``--rtol``."""
    from ns_granular.app.solve import solve

    res = solve(
        scene_from_args(args, default_L=DEFAULT_L),
        ask=args.ask,
        rtol=args.rtol,
        model=args.model,
        fidelity=args.fidelity,
        budget_s=args.budget,
        observables=tuple(args.observables),
        progress=show_progress(args),
    )
    return emit(res, args, title=f"Free shear state by {res.model}")
