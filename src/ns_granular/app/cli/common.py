"""What every sub-command of ``ns-granular`` shares: the scene options, the help
format, the one way results leave the command line (:func:`emit`) and the exit codes.

Importing this imports neither numba nor py-pde: the parser is built without them.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from ns_granular.core.interrupts import RunInterrupted
from ns_granular.core.names import (
    COLLISION_NAMES,
    DSMC_INITIAL_NAMES,
    RHEOLOGY_NAMES,
    ROUNDING_NAMES,
    SCHEME_NAMES,
    SHEAR_OBSERVABLE_NAMES,
)
from ns_granular.core.status import (
    STATUS_FAILED,
    STATUS_INTERRUPTED,
    STATUS_STOPPED,
    STATUS_SUCCESS,
    STATUS_WORDS,
)
from ns_granular.core.validate import ParameterError

if TYPE_CHECKING:
    from ns_granular.core.results import RunResult

#: Observables of the main job's table.
ERROR_OBSERVABLES = SHEAR_OBSERVABLE_NAMES
#: The paper's default scene (Fig. 1): alpha = 0.95, hard disks, L = 39 mean free paths.
DEFAULT_ALPHA = 0.95
DEFAULT_DIM = 2
DEFAULT_L = 39.0

#: Bad input, or a computation that failed.
EXIT_USAGE = 2
#: A run that stopped before converging (s_max, step or wall-time budget, a fold).
EXIT_NOT_CONVERGED = 3
#: Ctrl-C or SIGTERM.
EXIT_INTERRUPTED = 130
#: The exit status of a command by its result's status (:mod:`ns_granular.core.results`).
EXIT_STATUS = {
    STATUS_SUCCESS: 0,
    STATUS_STOPPED: EXIT_NOT_CONVERGED,
    STATUS_INTERRUPTED: EXIT_INTERRUPTED,
    STATUS_FAILED: EXIT_USAGE,
}

#: Library field names whose option is not ``--`` and the name with dashes.
FIELD_OPTIONS = {
    "R_from": "--from",
    "R_to": "--to",
    "amplitude": "--noise",
    "first_seed": "--seed",
    "tau_end": "--tau",
    "wall_budget_s": "--wall-budget",
    "alphas": "--alpha",
    "ratios": "--L-over-Lc",
    "directory": "--dir",
}
#: Library fields in words, for a command that has no option for them.
FIELD_WORDS = {"particles": "the particle number", "per_cell": "the particles per cell"}
#: Field names that open the library's plain ValueErrors (``grid = 32 is even``).
OPENING_FIELDS = ("L_over_Lc", "L", "alpha", "dim", "grid", "s_max", "wall_budget_s", "seed")


def interrupt_message(args: argparse.Namespace, exc: BaseException) -> str:
    """What a stopped command kept, and what the user can do next (only what works)."""
    if args.command == "sweep":
        return (
            f"interrupted (Ctrl-C); {exc}"
            if isinstance(exc, RunInterrupted)
            else (
                f"interrupted (Ctrl-C); finished members are kept in {args.dir}/members; "
                f"run the same command to resume"
            )
        )
    if not isinstance(exc, RunInterrupted):
        # outside the run's steps: what the last periodic checkpoint holds is kept
        last = getattr(args, "checkpoint", None)
        if last is None or not Path(last).exists():
            return "interrupted (Ctrl-C); nothing was written"
        return f"interrupted (Ctrl-C); the last checkpoint is {last}" + _resume(args, last)
    if exc.checkpoint is None:
        if not hasattr(args, "checkpoint"):  # a command without checkpoints
            return f"interrupted (Ctrl-C): {exc}; nothing was written"
        return f"interrupted (Ctrl-C): {exc}; to be able to resume, run with --checkpoint FILE"
    return f"interrupted (Ctrl-C): {exc}" + _resume(args, exc.checkpoint)


def _resume(args: argparse.Namespace, checkpoint: object) -> str:
    given = getattr(args, "checkpoint", None) is not None
    more = "" if given else f" --checkpoint {checkpoint}"
    return f"; continue with the same command and{more} --resume"


def show_progress(args: argparse.Namespace) -> bool:
    """Progress bars on stderr: by default when it is a terminal (JSON on stdout is not
    disturbed), never with ``--quiet``, and with ``--progress`` wherever it goes."""
    if getattr(args, "quiet", False):
        return False
    return bool(getattr(args, "progress", False)) or sys.stderr.isatty()


def option_for(field: str) -> str:
    """The command-line option of a library field (``tau_max`` -> ``--tau-max``)."""
    return FIELD_OPTIONS.get(field, "--" + field.replace("_", "-"))


def error_text(exc: ValueError, args: argparse.Namespace | None = None) -> str:
    """A library error as the command line says it: its parameters named by the
    command's options, and in words where the command has no such option (``sweep``
    sets the particle number through ``--per-cell``)."""
    if isinstance(exc, ParameterError):

        def spell(field: str) -> str:
            known = args is None or field in FIELD_OPTIONS or hasattr(args, field)
            return option_for(field) if known else FIELD_WORDS.get(field, field)

        return exc.render(spell)
    return as_typed(str(exc))


def jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return jsonable(value.item())
    return value


def jsonable_tree(value: Any) -> Any:
    """:func:`jsonable` applied through dictionaries and lists."""
    if isinstance(value, dict):
        return {k: jsonable_tree(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable_tree(v) for v in value]
    return jsonable(value)


def print_result(result: dict[str, Any], *, as_json: bool, title: str) -> None:
    """Print a flat dictionary as JSON or as an aligned two-column table."""
    if as_json:
        print(json.dumps({k: jsonable(v) for k, v in result.items()}, default=str))
        return
    print(title)
    width = max(len(k) for k in result)
    for key, value in result.items():
        shown = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"  {key:<{width}}  {shown}")


def emit(
    result: RunResult,
    args: argparse.Namespace,
    *,
    title: str,
    out: str | None = None,
    model: str | None = None,
) -> int:
    """The one way results leave the CLI: write ``--out``, print, return the exit status.

    ``model`` names the model that made ``result``: its model errors are attached, so
    that ``<key>_error`` is the total as in ``solve`` (None: no model error is known for
    this result, as for a normal-stress closure's), and the netCDF file carries the
    same error keys as the printed summary.  The exit status follows the result's
    ``status`` (:data:`EXIT_STATUS`); a result that is not a success says why on stderr.
    """
    path = out if out is not None else getattr(args, "out", None)
    if model is not None:
        from ns_granular.app.solve import attach_model_errors

        attach_model_errors(result, model)
    write_error = None
    if path:
        from ns_granular.core.io import write_dataset

        result.dataset.attrs.update(
            {k: v for k, v in result.error_summary().items() if v is not None}
        )
        try:
            write_dataset(result.dataset, path)
            result.extra["netcdf"] = str(path)
        except OSError as err:  # a full disk: the result is printed all the same
            write_error = f"could not write {path}: {err}"
    if args.json:
        print(json.dumps(jsonable_tree(result.summary()), default=str))
    else:
        print("\n".join(result.table(title)))
    if write_error is not None:
        print(f"ns-granular {args.command}: error: {write_error}", file=sys.stderr)
        return EXIT_USAGE
    if result.status == STATUS_INTERRUPTED:
        kept = f"; kept the state reached so far in {path}" if path else ""
        print(f"ns-granular {args.command}: interrupted (Ctrl-C){kept}", file=sys.stderr)
    elif not result.success:
        words = STATUS_WORDS[result.status]
        print(f"ns-granular {args.command}: {words}: {result.message}", file=sys.stderr)
    return EXIT_STATUS[result.status]


def add_parallel(parser: argparse.ArgumentParser) -> None:
    """``--parallel``: one DSMC run on numba's threads (see DSMCConfig.parallel)."""
    parser.add_argument(
        "--parallel",
        action="store_true",
        help="run the step on numba's threads (NUMBA_NUM_THREADS; for one large run): "
        "the same result for any thread count, another realisation than serial",
    )


def add_cells(parser: argparse.ArgumentParser, cell_size: float, dt: float) -> None:
    """``--cell-size`` and ``--dt`` of a DSMC command, with its defaults."""
    parser.add_argument(
        "--cell-size",
        type=float,
        default=cell_size,
        dest="cell_size",
        help="DSMC collision-cell side in mean free paths",
    )
    parser.add_argument("--dt", type=float, default=dt, help="DSMC time step in mean free times")


#: The DSMC's give-up point, in collisions per particle, of every command that runs it
#: (as the sweep's library default, :class:`ns_granular.app.sweep.SweepConfig`).
DSMC_TAU_MAX = 6000.0


def add_initial(parser: argparse.ArgumentParser) -> None:
    """``--initial``: the DSMC's start, the same default wherever it is an option."""
    parser.add_argument(
        "--initial",
        choices=DSMC_INITIAL_NAMES,
        default="theory",
        help="DSMC start: the paper's profiles (theory: at the shear state's plateau) or a "
        "homogeneous gas (homogeneous: give a longer --settle, the flow still grows when "
        "the shear state is first labelled)",
    )


def add_collisions(parser: argparse.ArgumentParser) -> None:
    """``--collisions``: the DSMC's collision-partner selection."""
    parser.add_argument(
        "--collisions",
        choices=COLLISION_NAMES,
        default="cell",
        help="DSMC collision partners: cell (uniform in the cell, Bird's NTC; default), "
        "nearest (nearest neighbour, no repeat) or sbt (simplified Bernoulli trials)",
    )


def add_rounding(parser: argparse.ArgumentParser) -> None:
    """``--rounding``: how a cell's fractional number of NTC candidates is rounded."""
    parser.add_argument(
        "--rounding",
        choices=ROUNDING_NAMES,
        default="carry",
        help="rounding of each cell's expected number of collision candidates: carry "
        "(Bird: the fraction kept for the next step; default: carry), random every "
        "step, or a Poisson number every step (each biased at few candidates a cell a "
        "step: see the validation record)",
    )


def add_scene_args(p: argparse.ArgumentParser, *, need_length: bool) -> None:
    p.add_argument("--alpha", type=float, default=DEFAULT_ALPHA, help="restitution coefficient")
    p.add_argument("--dim", type=int, default=DEFAULT_DIM, help="dimension, 2 or 3")
    if need_length:
        g = p.add_mutually_exclusive_group()
        g.add_argument(
            "--L",
            type=float,
            default=None,
            help=f"box side in mean free paths (default: {DEFAULT_L:g}, the paper's Fig. 1 box, "
            "unless --L-over-Lc is given)",
        )
        g.add_argument(
            "--L-over-Lc",
            type=float,
            default=None,
            dest="L_over_Lc",
            help="box side relative to the shear critical size (default: not set, --L is used)",
        )
    p.add_argument("--json", action="store_true", help="print one JSON object")


def scene_from_args(args: argparse.Namespace, *, default_L: float | None = None) -> Any:
    """The Scene of the command line's physical options (alpha, dim, L or L/L_c, noise)."""
    from ns_granular.core.scene import HCSNoise, Scene

    L = getattr(args, "L", None)
    ratio = getattr(args, "L_over_Lc", None)
    if L is None and ratio is None:
        L = default_L
    initial = HCSNoise(args.noise, args.seed) if hasattr(args, "noise") else HCSNoise()
    return Scene(args.alpha, args.dim, L=L, L_over_Lc=ratio, initial=initial)


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help that keeps the descriptions' line breaks and shows every option's default
    (unless it is unset, a switch, or already in the help text)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        unset = action.default is None or action.default is False
        if unset or action.default is argparse.SUPPRESS or not action.option_strings:
            return text
        if "default" not in text:
            text += " (default: %(default)s)"
        return text


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``ns-granular <command>: error: <message>``) and
    :class:`HelpFormatter`."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}; see {self.prog} --help\n")


class VersionAction(argparse.Action):
    """``--version``, looked up only when asked (importlib.metadata is slow to import)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        from ns_granular.core.version import version

        print(f"ns-granular {version()}")
        parser.exit()


def add_rheology(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--rheology",
        choices=RHEOLOGY_NAMES,
        default="newtonian",
        help="normal-stress closure, to first order on the Navier-Stokes state (1D)",
    )


def add_numerics(p: argparse.ArgumentParser, default_scheme: str) -> None:
    p.add_argument(
        "--scheme",
        choices=SCHEME_NAMES,
        default=default_scheme,
        help=f"spatial discretisation (default {default_scheme})",
    )
    p.add_argument(
        "--grid",
        type=int,
        default=None,
        help="points per side (default: the scheme's, 21 spectral / 64 fd2)",
    )


def as_typed(message: str) -> str:
    """Rename an API option name that opens a message to its command-line spelling
    (``grid = 32 is even`` -> ``--grid 32 is even``, ``s_max must`` -> ``--s-max must``)."""

    def repl(m: re.Match[str]) -> str:
        flag = option_for(m.group(1))
        return f"{flag} {m.group(2)}" if m.group(2) != "must" else f"{flag} must"

    names = "|".join(sorted(OPENING_FIELDS, key=len, reverse=True))
    pattern = rf"^({names}) (?:= )?(must|-?[\d.]+(?:e[+-]?\d+)?|nan|inf)(?=[\s,;:)]|$)"
    return re.sub(pattern, repl, message, count=1)


def check_outputs(args: argparse.Namespace) -> None:
    """Check every output path before any computation starts (a result is never lost)."""
    from ns_granular.core.io import check_output_path

    for option, attr, is_dir in (
        ("--out", "out", False),
        ("--plot", "plot", False),
        ("--checkpoint", "checkpoint", False),
        ("--out-dir", "out_dir", True),
        ("--dir", "dir", True),
    ):
        path = getattr(args, attr, None)
        if path:
            check_output_path(path, option, directory=is_dir)


def shown(error: float) -> str:
    """An absolute error in a 9-wide column, blank when unknown (NaN)."""
    return f"{error:>9.1e}" if math.isfinite(error) else f"{'':>9}"
