"""Command-line interface ``ns-granular``.

Every sub-command prints a readable table by default and one JSON object with
``--json``.  Invalid input exits with status 2 and the reason on stderr.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any

from ns_granular import __version__

#: The paper's default scene (Fig. 1): alpha = 0.95, hard disks, L = 39 mean free paths.
DEFAULT_ALPHA = 0.95
DEFAULT_DIM = 2
DEFAULT_L = 39.0

EXIT_USAGE = 2


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def print_result(result: dict[str, Any], *, as_json: bool, title: str) -> None:
    """Print a flat dictionary as JSON or as an aligned two-column table."""
    if as_json:
        print(json.dumps({k: _jsonable(v) for k, v in result.items()}))
        return
    print(title)
    width = max(len(k) for k in result)
    for key, value in result.items():
        shown = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"  {key:<{width}}  {shown}")


def _add_scene_args(p: argparse.ArgumentParser, *, need_length: bool) -> None:
    p.add_argument("--alpha", type=float, default=DEFAULT_ALPHA, help="restitution coefficient")
    p.add_argument("--dim", type=int, default=DEFAULT_DIM, help="dimension, 2 or 3")
    if need_length:
        g = p.add_mutually_exclusive_group()
        g.add_argument("--L", type=float, default=None, help="box side in mean free paths")
        g.add_argument(
            "--L-over-Lc",
            type=float,
            default=None,
            dest="L_over_Lc",
            help="box side relative to the shear critical size",
        )
    p.add_argument("--json", action="store_true", help="print one JSON object")


def cmd_theory(args: argparse.Namespace) -> int:
    """``ns-granular theory``: the analytic predictions of section III."""
    from ns_granular.theory import free_shear_state

    if args.L_over_Lc is not None:
        state = free_shear_state(args.alpha, args.dim, L_over_Lc=args.L_over_Lc)
    else:
        state = free_shear_state(args.alpha, args.dim, DEFAULT_L if args.L is None else args.L)
    result = state.as_dict()
    print_result(
        result,
        as_json=args.json,
        title=f"Free shear state theory (alpha={state.alpha}, d={state.dim})",
    )
    return 0


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {"theory": cmd_theory}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ns-granular``."""
    parser = argparse.ArgumentParser(prog="ns-granular", description=__doc__)
    parser.add_argument("--version", action="version", version=f"ns-granular {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("theory", help="analytic free-shear-state predictions")
    _add_scene_args(p, need_length=True)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return COMMANDS[args.command](args)
    except ValueError as exc:
        print(f"ns-granular {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
