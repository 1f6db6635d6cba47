"""Command-line interface ``ns-granular``.

Every sub-command prints a readable table by default and one JSON object with
``--json``.  Exit status: 0 done, 2 bad input or a failed computation, 3 a run that
stopped before converging, 130 interrupted.  One module per sub-command, each with
``add_parser(sub)``; :func:`main` is the only place that turns exceptions into exit
codes.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from collections.abc import Sequence

from ns_granular.app.cli import (
    branch,
    dsmc,
    evolve,
    kinetic,
    run,
    solve,
    steady,
    sweep,
    theory,
)
from ns_granular.app.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    HelpFormatter,
    Parser,
    VersionAction,
    check_outputs,
    error_text,
    interrupt_message,
)
from ns_granular.app.cluster import SweepError
from ns_granular.core.interrupts import RunInterrupted

__all__ = ["build_parser", "main"]

#: Environment variable that makes the CLI re-raise errors with their traceback.
TRACEBACK_ENV = "NS_GRANULAR_TRACEBACK"
#: The sub-command modules, in the order of the help.
COMMANDS = (run, theory, solve, steady, branch, evolve, kinetic, dsmc, sweep)


def build_parser() -> Parser:
    """The argument parser of ``ns-granular`` (imports neither numba nor py-pde)."""
    parser = Parser(
        prog="ns-granular",
        description="The free shear state of freely cooling granular gases: analytic "
        "theory, granular Navier-Stokes (Newton, time integration) and DSMC.",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action=VersionAction)
    parser.add_argument(
        "-v", "--verbose", action="count", default=0, help="more logging (-v info, -vv debug)"
    )
    parser.add_argument(
        "--traceback", action="store_true", help="show the full traceback of an error"
    )
    parser.add_argument(
        "-q", "--quiet", action="store_true", help="no progress bars (warnings and errors only)"
    )
    sub = parser.add_subparsers(
        dest="command", required=True, parser_class=Parser, metavar="COMMAND"
    )
    for command in COMMANDS:
        command.add_parser(sub)
    for leaf in _leaf_parsers(sub):
        _add_output_flags(leaf)
    return parser


def _leaf_parsers(sub: argparse._SubParsersAction) -> list[argparse.ArgumentParser]:
    """The parsers of every (sub-)sub-command."""
    leaves: list[argparse.ArgumentParser] = []
    for parser in sub.choices.values():
        nested = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        leaves.extend(_leaf_parsers(nested[0]) if nested else [parser])
    return leaves


def _add_output_flags(parser: argparse.ArgumentParser) -> None:
    """``-q``, ``-v`` and ``--traceback`` after the sub-command too (``ns-granular dsmc
    shear ... -q``); SUPPRESS keeps the value given before it."""
    group = parser.add_argument_group("output (also before the command)")
    group.add_argument(
        "-v", "--verbose", action="count", default=argparse.SUPPRESS, help="more logging"
    )
    group.add_argument(
        "-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help="no progress bars"
    )
    group.add_argument(
        "--traceback", action="store_true", default=argparse.SUPPRESS, help="full tracebacks"
    )


#: Libraries whose loggers talk below WARNING (dask's scheduler, nanny and workers at
#: INFO, in this process and in the worker processes it starts).
LIBRARY_LOGGERS = ("distributed", "bokeh", "tornado", "numba", "h5py")


def quiet_libraries(verbose: int) -> None:
    """Silence the libraries' loggers below WARNING unless ``-v`` is given.

    distributed sets its loggers' levels from dask's configuration when it is first
    imported, in this process and in every worker process, so the configuration is
    set in the environment (inherited by the workers) as well as on the loggers.
    """
    if verbose >= 1:
        return
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")
    for name in LIBRARY_LOGGERS:
        logging.getLogger(name).setLevel(logging.WARNING)


class Terminated(KeyboardInterrupt):
    """SIGTERM outside a run's steps (inside them a run stops itself, as on Ctrl-C)."""

    signum = signal.SIGTERM


def _terminate(signum: int, frame: object) -> None:
    raise Terminated


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script.

    Every failure is one line on stderr: exit status 2 for bad input and failed runs
    (with the error's class for a failed computation), 3 for a run that stopped before
    converging, 130 for Ctrl-C.  ``--traceback`` (or ``NS_GRANULAR_TRACEBACK=1``)
    re-raises with the full traceback, for developers.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    quiet_libraries(args.verbose)
    debug = args.traceback or os.environ.get(TRACEBACK_ENV, "") not in ("", "0")
    name = f"ns-granular {args.command}"
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    try:
        check_outputs(args)
        return int(args.handler(args))
    except (KeyboardInterrupt, RunInterrupted) as exc:
        if debug:
            raise
        text = interrupt_message(args, exc)
        if isinstance(exc, Terminated) or getattr(exc, "signum", None) == signal.SIGTERM:
            text = text.replace("(Ctrl-C)", "(SIGTERM)")
        print(f"{name}: {text}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except ValueError as exc:
        if debug:
            raise
        print(f"{name}: error: {error_text(exc, args)}", file=sys.stderr)
        return EXIT_USAGE
    except SweepError as exc:  # its message says what is kept and how to resume
        if debug:
            raise
        print(f"{name}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        if debug:
            raise
        print(
            f"{name}: error: out of memory; use a smaller grid or fewer particles", file=sys.stderr
        )
        return EXIT_USAGE
    except Exception as exc:  # NewtonError, SimulationBlowUp, file errors, solver errors
        if debug:
            raise
        text = " ".join(str(exc).split()) or repr(exc)
        print(f"{name}: {type(exc).__name__}: {text}", file=sys.stderr)
        return EXIT_USAGE
