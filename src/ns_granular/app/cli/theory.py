"""``ns-granular theory``: the analytic predictions of section III."""

from __future__ import annotations

import argparse
from typing import Any

from ns_granular.app.cli.common import (
    DEFAULT_L,
    add_scene_args,
    print_result,
)


def add_parser(sub: Any) -> None:
    """Add ``theory`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("theory", help="analytic free-shear-state predictions")
    add_scene_args(p, need_length=True)
    p.set_defaults(handler=cmd_theory)


def cmd_theory(args: argparse.Namespace) -> int:
    """``ns-granular theory``: the analytic predictions of section III."""
    from ns_granular.core.theory import free_shear_state

    if args.L_over_Lc is not None:
        state = free_shear_state(args.alpha, args.dim, L_over_Lc=args.L_over_Lc)
    else:
        state = free_shear_state(args.alpha, args.dim, DEFAULT_L if args.L is None else args.L)
    print_result(
        state.as_dict(),
        as_json=args.json,
        title=f"Free shear state theory (alpha={state.alpha}, d={state.dim})",
    )
    return 0
