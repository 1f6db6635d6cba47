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
from typing import Any, NoReturn

from ns_granular._names import (
    COLLISION_NAMES,
    GEOMETRY_NAMES,
    RHEOLOGY_NAMES,
    ROUNDING_NAMES,
    SCHEME_NAMES,
    SOLVER_NAMES,
)

#: Observables of the main job's table.
ERROR_OBSERVABLES = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio")
#: The paper's default scene (Fig. 1): alpha = 0.95, hard disks, L = 39 mean free paths.
DEFAULT_ALPHA = 0.95
DEFAULT_DIM = 2
DEFAULT_L = 39.0

EXIT_USAGE = 2
#: A run that stopped before converging (s_max, step or wall-time budget, a fold).
EXIT_NOT_CONVERGED = 3
EXIT_INTERRUPTED = 130


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return _jsonable(value.item())
    return value


def _jsonable_tree(value: Any) -> Any:
    """:func:`_jsonable` applied through dictionaries and lists."""
    if isinstance(value, dict):
        return {k: _jsonable_tree(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable_tree(v) for v in value]
    return _jsonable(value)


def print_result(result: dict[str, Any], *, as_json: bool, title: str) -> None:
    """Print a flat dictionary as JSON or as an aligned two-column table."""
    if as_json:
        print(json.dumps({k: _jsonable(v) for k, v in result.items()}, default=str))
        return
    print(title)
    width = max(len(k) for k in result)
    for key, value in result.items():
        shown = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"  {key:<{width}}  {shown}")


def emit(result: Any, args: argparse.Namespace, *, title: str, out: str | None = None) -> int:
    """The one way results leave the CLI: write ``--out``, print, return the exit status.

    A result that did not converge (``success`` false) is printed in full and exits
    with :data:`EXIT_NOT_CONVERGED`, saying why on stderr.
    """
    path = out if out is not None else getattr(args, "out", None)
    summary = result.summary()
    write_error = None
    if path:
        from ns_granular.io import write_dataset

        try:
            write_dataset(result.dataset, path)
            summary["netcdf"] = str(path)
        except OSError as err:  # a full disk: the result is printed all the same
            write_error = f"could not write {path}: {err}"
    if args.json:
        print(json.dumps(_jsonable_tree(summary), default=str))
    elif callable(getattr(result, "table", None)):
        print("\n".join(result.table()))
    else:
        print_result(summary, as_json=False, title=title)
    if write_error is not None:
        print(f"ns-granular {args.command}: error: {write_error}", file=sys.stderr)
        return EXIT_USAGE
    if getattr(result, "stop_reason", None) == "interrupted":
        kept = f"; kept the state reached so far in {path}" if path and not write_error else ""
        print(f"ns-granular {args.command}: interrupted (Ctrl-C){kept}", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not getattr(result, "success", True):
        print(f"ns-granular {args.command}: not converged: {result.message}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return 0


def _add_parallel_arg(parser: argparse.ArgumentParser) -> None:
    """``--parallel``: one DSMC run on numba's threads (see DSMCConfig.parallel)."""
    parser.add_argument(
        "--parallel",
        action="store_true",
        help="run the step on numba's threads (NUMBA_NUM_THREADS): 1.3-1.7x on two "
        "cores; the same result for any thread count, another realisation than serial",
    )


def _add_rounding_arg(parser: argparse.ArgumentParser) -> None:
    """``--rounding``: how a cell's fractional number of NTC candidates is rounded."""
    parser.add_argument(
        "--rounding",
        choices=ROUNDING_NAMES,
        default="carry",
        help="rounding of each cell's expected number of collision candidates: carry "
        "(Bird: the fraction kept for the next step; default), random every step, or a "
        "Poisson number every step; at 10 per cell and small dt, carry cools the HCS "
        "0.2%% too fast, random raises the viscosity about 1%%, poisson 2.9%%",
    )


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


def _scene(args: argparse.Namespace, *, default_L: float | None = None) -> Any:
    """The Scene of the command line's physical options (alpha, dim, L or L/L_c, noise)."""
    from ns_granular.scene import HCSNoise, Scene

    L = getattr(args, "L", None)
    ratio = getattr(args, "L_over_Lc", None)
    if L is None and ratio is None:
        L = default_L
    initial = HCSNoise(args.noise, args.seed) if hasattr(args, "noise") else HCSNoise()
    return Scene(args.alpha, args.dim, L=L, L_over_Lc=ratio, initial=initial)


def cmd_theory(args: argparse.Namespace) -> int:
    """``ns-granular theory``: the analytic predictions of section III."""
    from ns_granular.theory import free_shear_state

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


def _evolve_config(args: argparse.Namespace) -> Any:
    from ns_granular.evolve import EvolveConfig

    return EvolveConfig(
        _scene(args),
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
    from ns_granular.evolve import evolve

    result = evolve(_evolve_config(args), progress=args.progress)
    return emit(result, args, title="Navier-Stokes time integration")


def cmd_run(args: argparse.Namespace) -> int:
    """``ns-granular run``: the main job on the default scene (theory vs 1D Navier-Stokes).

    Both columns come from :func:`ns_granular.solve.solve`: Navier-Stokes is its
    ``evolve-1d`` model with the given scheme and grid (its numerical error, and its
    model error against the DSMC where the DSMC measured the scene), the DSMC its
    ``dsmc`` model at the ``fast`` fidelity.
    """
    from pathlib import Path

    import numpy as np

    from ns_granular.evolve import EvolveResult
    from ns_granular.io import write_dataset
    from ns_granular.plotting import plot_profiles, save_figure
    from ns_granular.solve import SolveRefused, solve
    from ns_granular.theory import free_shear_state

    scene = _scene(args, default_L=DEFAULT_L)
    th = free_shear_state(scene.alpha, scene.dim, L_over_Lc=scene.require_shear_box())
    options = {"scheme": args.scheme} | ({} if args.grid is None else {"grid": args.grid})
    try:
        ns = solve(
            scene,
            model="evolve-1d",
            observables=ERROR_OBSERVABLES,
            options=options,
            progress=not args.json,
        )
    except SolveRefused as err:
        print(f"ns-granular run: {err}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    res = ns.inner
    assert isinstance(res, EvolveResult)  # time integration always keeps its run
    out = Path(args.out_dir)
    nc = write_dataset(ns.dataset, out / "run.nc")
    x = np.asarray(res.state.grid.axes_coords[0])
    n, _, uy, T = res.state.data
    fig = plot_profiles(
        x,
        {"n": n, "T": T, "uy": uy},
        scene.l_M,
        th,
        phase=res.observables.phase,
        title=f"alpha = {scene.alpha}, d = {scene.dim}, L = {th.L:.4g} lambda, "
        f"L/L_c = {th.L_over_Lc:.4g}",
    )
    png = save_figure(fig, out / "profiles.png")
    o = res.observables
    rows = [
        ("A_n", o.A_n, th.A),
        ("A_T", o.A_T, th.A),
        ("omega_tilde", o.omega_tilde, th.omega_tilde),
        ("cooling_ratio", o.cooling_ratio, th.cooling_ratio),
        ("energy_ratio", o.energy_ratio, th.energy_ratio),
    ]
    dsmc = None if args.no_dsmc else _run_dsmc_column(scene, args, out)
    ok = dsmc is None or dsmc.success
    if args.json:
        payload = {
            **res.summary(),
            **ns.summary(),
            "theory": th.as_dict(),
            "netcdf": str(nc),
            "png": str(png),
        }
        if dsmc is not None:
            payload["dsmc"] = {**dsmc.summary(), "fidelity": DSMC_RUN_FIDELITY}
        print(json.dumps(_jsonable_tree(payload), default=float))
        return 0 if ok else EXIT_NOT_CONVERGED
    grid = res.config.grid
    print(
        f"Free shear state: {scene.describe()}, 1D Navier-Stokes, {args.scheme} scheme on "
        f"{grid} points"
    )
    head = (
        f"  {'quantity':<14} {'Navier-Stokes':>14} {'numerical':>9} {'model':>9} "
        f"{'theory':>10} {'NS/theory':>10}"
    )
    if dsmc is not None:
        head += f" {'DSMC (fast)':>12} {'+-':>8}"
    print(head)
    for name, value, theory_value in rows:
        line = (
            f"  {name:<14} {value:>14.8g} {_shown(ns.numerical_errors[name])} "
            f"{_shown(ns.model_errors[name])} {theory_value:>10.6g} "
            f"{value / theory_value:>10.4f}"
        )
        if dsmc is not None:
            line += f" {dsmc.values[name]:>12.5g} {dsmc.errors[name]:>8.1e}"
        print(line)
    print(
        f"  state {o.state!r}, steady at s = {res.s_final:.6g} (residual {res.residual:.2g}), "
        f"{res.steps} steps, {res.wall_s:.2f} s (+ {res.compile_s:.2f} s compilation)"
    )
    print(
        "  numerical: the estimated error of the discretised equations; model: "
        "Navier-Stokes against the DSMC where the DSMC measured this scene (blank: unknown)"
    )
    if dsmc is not None:
        print(
            f"  DSMC ({DSMC_RUN_FIDELITY}): {dsmc.message}; {dsmc.wall_s:.0f} s; +- is the "
            f"standard error; the discretisation bias (about 2-3% on the amplitudes, see the "
            f"README) is not included"
        )
    print(f"  wrote {nc} and {png}" + ("" if dsmc is None else f" and {out / 'dsmc.nc'}"))
    return 0 if ok else EXIT_NOT_CONVERGED


def _shown(error: float) -> str:
    """An absolute error in a 9-wide column, blank when unknown (NaN)."""
    return f"{error:>9.1e}" if math.isfinite(error) else f"{'':>9}"


#: What the main job's DSMC column is: ``solve``'s DSMC at the ``fast`` fidelity.
DSMC_RUN_FIDELITY = "fast: cells lambda/4, dt 0.1 t_mf, 10 per cell, theory start, one seed"


def _run_dsmc_column(scene: Any, args: argparse.Namespace, out: Any) -> Any:
    """The main job's DSMC column: ``solve``'s DSMC model at the fast fidelity."""
    from ns_granular.io import write_dataset
    from ns_granular.solve import solve

    inner = solve(scene, model="dsmc", fidelity="fast", observables=ERROR_OBSERVABLES).inner
    assert inner is not None  # the DSMC model always keeps its run
    write_dataset(inner.dataset, out / "dsmc.nc")
    return inner


def cmd_dsmc(args: argparse.Namespace) -> int:
    """``ns-granular dsmc hcs|viscosity|shear``: the DSMC measurements."""
    if args.scene == "viscosity":
        return cmd_dsmc_viscosity(args)
    if args.scene == "shear":
        return cmd_dsmc_shear(args)
    return cmd_dsmc_hcs(args)


def cmd_dsmc_shear(args: argparse.Namespace) -> int:
    """``ns-granular dsmc shear``: the free shear state measured by DSMC, with errors."""
    from dsmc.core import DSMCConfig
    from dsmc.run import RunInterrupted
    from dsmc.shear import ShearConfig, measure_shear
    from ns_granular._validate import check_integer, check_positive

    check_integer(args.seeds, "--seeds", minimum=1)
    check_positive(args.cell_size, "--cell-size")
    if args.resume and args.checkpoint is None:
        msg = "--resume needs --checkpoint FILE (the file written by the interrupted run)"
        raise ValueError(msg)
    scene = _scene(args, default_L=DEFAULT_L)
    scene.require_shear_box()
    options = {
        "cell_size": args.cell_size,
        "dt": args.dt,
        "seed": args.seed,
        "parallel": args.parallel,
    }
    if args.particles is None:
        dsmc = DSMCConfig.from_per_cell(scene, args.per_cell, **options)
    else:
        dsmc = DSMCConfig(scene, args.particles, **options)
    cfg = ShearConfig(
        dsmc,
        tau_max=args.tau_max,
        window=args.window,
        settle=args.settle,
        initial=args.initial,
        slabs=args.slabs,
    )
    try:
        res = measure_shear(
            cfg,
            seeds=args.seeds,
            checkpoint=args.checkpoint,
            checkpoint_every=args.checkpoint_every,
            resume=args.resume,
            progress=args.progress or sys.stderr.isatty(),
        )
    except RunInterrupted as err:
        print(f"ns-granular dsmc shear: {err}; resume with --resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    return emit(res, args, title="DSMC free shear state")


def cmd_sweep(args: argparse.Namespace) -> int:
    """``ns-granular sweep``: a model over (alpha, L/L_c, seed), members resumable."""
    from ns_granular.sweep import SweepConfig, run_sweep

    cfg = SweepConfig(
        args.model,
        tuple(args.alpha),
        tuple(args.L_over_Lc),
        dim=args.dim,
        seeds=args.seeds,
        first_seed=args.seed,
        cell_size=args.cell_size,
        dt=args.dt,
        per_cell=args.per_cell,
        initial=args.initial,
        tau_max=args.tau_max,
        window=args.window,
        settle=args.settle,
    )
    from dsmc.run import RunInterrupted

    try:
        ds = run_sweep(
            cfg, args.dir, scheduler=args.scheduler, workers=args.workers, progress=not args.json
        )
    except (KeyboardInterrupt, RunInterrupted):
        print(
            f"ns-granular sweep: interrupted (Ctrl-C); finished members are kept in "
            f"{args.dir}/members; run the same command to resume",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if args.out:
        from ns_granular.io import write_dataset

        write_dataset(ds, args.out)
    rows = []
    for a in ds["alpha"].values:
        for r in ds["L_over_Lc"].values:
            p = ds.sel(alpha=a, L_over_Lc=r)
            row: dict[str, Any] = {"alpha": float(a), "L_over_Lc": float(r)}
            for k in ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio"):
                row[k] = float(p[f"{k}_mean"])
                row[f"{k}_sem"] = float(p[f"{k}_sem"])
            row["seeds"] = int(p["A_n_count"])
            rows.append(row)
    if args.json:
        payload = {"model": args.model, "dir": str(args.dir), "points": rows}
        print(json.dumps(_jsonable_tree(payload)))
        return 0
    print(f"Sweep of {args.model} in {args.dir} (mean +- sem over seeds)")
    for row in rows:
        vals = "  ".join(
            f"{k} {row[k]:.5g} +- {row[k + '_sem']:.2g}"
            for k in ("A_n", "A_T", "omega_tilde", "cooling_ratio")
        )
        print(f"  alpha {row['alpha']:g}  L/L_c {row['L_over_Lc']:g}  ({row['seeds']})  {vals}")
    return 0


def cmd_dsmc_hcs(args: argparse.Namespace) -> int:
    """``ns-granular dsmc hcs``: DSMC of the homogeneous cooling state against theory."""
    from dsmc.core import DSMCConfig  # lazy: dsmc may import ns_granular, not the reverse
    from dsmc.run import RunInterrupted, run_hcs
    from ns_granular.scene import Scene

    if args.L is None:
        scene = Scene.hcs_box(args.alpha, args.dim, args.cell_size)
    else:
        scene = Scene(args.alpha, args.dim, L=args.L)
    cfg = DSMCConfig(
        scene,
        args.particles,
        cell_size=args.cell_size,
        dt=args.dt,
        seed=args.seed,
        collisions=args.collisions,
        rounding=args.rounding,
        parallel=args.parallel,
    )
    try:
        res = run_hcs(
            cfg,
            args.tau,
            checkpoint=args.checkpoint,
            checkpoint_every=args.checkpoint_every,
            resume=args.resume,
            progress=args.progress or sys.stderr.isatty(),
        )
    except RunInterrupted as err:
        print(f"ns-granular dsmc: {err}", file=sys.stderr)
        return EXIT_INTERRUPTED
    res.extra.update(
        particles=cfg.particles, particles_per_cell=cfg.particles_per_cell, seed=cfg.seed
    )
    return emit(res, args, title="DSMC homogeneous cooling state")


def cmd_dsmc_viscosity(args: argparse.Namespace) -> int:
    """``ns-granular dsmc viscosity``: effective shear viscosity from shear-wave decay."""
    from dsmc.core import DEFAULT_CELL, DEFAULT_DT, DSMCConfig
    from dsmc.viscosity import measure_viscosity
    from ns_granular._validate import check_integer, check_positive
    from ns_granular.scene import Scene

    check_positive(args.particles_per_cell, "--particles-per-cell")
    check_integer(args.seeds, "--seeds", minimum=1)
    check_positive(args.tau, "--tau")
    cell = DEFAULT_CELL if args.cell_size is None else args.cell_size
    if args.L is None:
        scene = Scene.hcs_box(args.alpha, args.dim, cell)
    else:
        scene = Scene(args.alpha, args.dim, L=args.L)
    cfg = DSMCConfig.from_per_cell(
        scene,
        args.particles_per_cell,
        cell_size=cell,
        dt=DEFAULT_DT if args.dt is None else args.dt,
        seed=args.seed,
        collisions=args.collisions,
        rounding=args.rounding,
        parallel=args.parallel,
    )
    res = measure_viscosity(cfg, seeds=args.seeds, tau_end=args.tau)
    res.extra.update(particles=cfg.particles, cell_size=cfg.cell_length, dt=cfg.dt)
    return emit(res, args, title="DSMC effective shear viscosity")


def cmd_solve(args: argparse.Namespace) -> int:
    """``ns-granular solve``: the cheapest model whose error meets ``--rtol``."""
    from ns_granular.solve import solve

    res = solve(
        _scene(args, default_L=DEFAULT_L),
        ask=args.ask,
        rtol=args.rtol,
        model=args.model,
        fidelity=args.fidelity,
        budget_s=args.budget,
        observables=tuple(args.observables),
    )
    return emit(res, args, title=f"Free shear state by {res.model}")


def cmd_steady(args: argparse.Namespace) -> int:
    """``ns-granular steady``: Newton solve of the free shear state (1D model)."""
    from ns_granular.steady import SteadyConfig, solve_steady

    cfg = SteadyConfig(_scene(args), scheme=args.scheme, grid=args.grid, rheology=args.rheology)
    return emit(solve_steady(cfg), args, title="Steady free shear state (Newton)")


def cmd_branch(args: argparse.Namespace) -> int:
    """``ns-granular branch``: pseudo-arclength continuation of the shear branch."""
    from ns_granular.scene import Scene
    from ns_granular.steady import BranchConfig, continue_branch

    cfg = BranchConfig(
        Scene(args.alpha, args.dim),
        R_from=args.R_from,
        R_to=args.R_to,
        scheme=args.scheme,
        grid=args.grid,
        ds_max=args.ds_max,
    )
    res = continue_branch(cfg, progress=not args.json)
    return emit(res, args, title="Shear branch")


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "solve": cmd_solve,
    "steady": cmd_steady,
    "branch": cmd_branch,
    "dsmc": cmd_dsmc,
    "sweep": cmd_sweep,
    "theory": cmd_theory,
    "evolve": cmd_evolve,
    "run": cmd_run,
}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``ns-granular <command>: error: <message>``."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}; see {self.prog} --help\n")


class _VersionAction(argparse.Action):
    """``--version``, looked up only when asked (importlib.metadata is slow to import)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        from ns_granular import __version__

        print(f"ns-granular {__version__}")
        parser.exit()


def _add_rheology(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--rheology",
        choices=RHEOLOGY_NAMES,
        default="newtonian",
        help="normal-stress closure, to first order on the Navier-Stokes state (1D)",
    )


def _add_numerics(p: argparse.ArgumentParser, default_scheme: str) -> None:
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ns-granular`` (imports neither numba nor py-pde)."""
    parser = _Parser(prog="ns-granular", description=__doc__)
    parser.add_argument("--version", action=_VersionAction)
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    parser.add_argument(
        "--traceback", action="store_true", help="show the full traceback of an error"
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("theory", help="analytic free-shear-state predictions")
    _add_scene_args(p, need_length=True)

    p = sub.add_parser("evolve", help="integrate the rescaled Navier-Stokes equations")
    _add_scene_args(p, need_length=False)
    p.add_argument("--L-over-Lc", type=float, required=True, dest="L_over_Lc")
    p.add_argument("--geometry", choices=GEOMETRY_NAMES, default="1d")
    _add_numerics(p, "spectral")
    _add_rheology(p)
    p.add_argument("--noise", type=float, default=1e-3, help="rms of the initial noise")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--s-max", type=float, default=5000.0, dest="s_max")
    p.add_argument("--solver", choices=SOLVER_NAMES, default="euler")
    p.add_argument(
        "--wall-budget",
        type=float,
        default=600.0,
        dest="wall_budget",
        help="wall-time budget in seconds",
    )
    p.add_argument("--out", default=None, help="netCDF output file")
    p.add_argument("--progress", action="store_true", help="show a progress bar")

    p = sub.add_parser("solve", help="the cheapest model whose error meets --rtol")
    _add_scene_args(p, need_length=True)
    p.add_argument("--ask", choices=("final", "transient", "field"), default="final")
    p.add_argument("--rtol", type=float, default=None, help="relative total error wanted")
    p.add_argument(
        "--model",
        choices=("auto", "paper", "wnl", "newton", "evolve-1d", "evolve-2d", "dsmc"),
        default="auto",
    )
    p.add_argument("--fidelity", choices=("fast", "default", "accurate"), default=None)
    p.add_argument("--budget", type=float, default=None, help="wall-time budget in seconds")
    p.add_argument(
        "--observables",
        nargs="+",
        default=["A_n", "omega_tilde", "cooling_ratio"],
        choices=("A_n", "A_T", "omega_tilde", "cooling_ratio"),
    )
    p.add_argument("--out", default=None, help="netCDF output file (the model's data)")

    p = sub.add_parser("steady", help="Newton solve of the steady free shear state (1D)")
    _add_scene_args(p, need_length=False)
    p.add_argument("--L-over-Lc", type=float, required=True, dest="L_over_Lc")
    _add_numerics(p, "spectral")
    _add_rheology(p)
    p.add_argument("--out", default=None, help="netCDF output file")

    p = sub.add_parser("branch", help="continuation of the shear branch in L/L_c (1D)")
    _add_scene_args(p, need_length=False)
    p.add_argument("--from", type=float, default=1.0, dest="R_from", help="first L/L_c recorded")
    p.add_argument("--to", type=float, default=2.0, dest="R_to", help="last L/L_c")
    _add_numerics(p, "spectral")
    p.add_argument(
        "--ds-max",
        type=float,
        default=0.2,
        dest="ds_max",
        help="largest arclength step (rms field change)",
    )
    p.add_argument("--out", default=None)

    p = sub.add_parser("dsmc", help="particle simulations (DSMC)")
    dsub = p.add_subparsers(dest="scene", required=True, parser_class=_Parser)
    h = dsub.add_parser("hcs", help="homogeneous cooling state: cooling rate and a2")
    _add_scene_args(h, need_length=False)
    h.add_argument("--particles", type=int, required=True)
    h.add_argument("--tau", type=float, required=True, help="collisions per particle")
    h.add_argument(
        "--L",
        type=float,
        default=None,
        help="box side in lambda (default: 0.8 L_c, below the shear instability)",
    )
    h.add_argument("--cell-size", type=float, default=0.5, dest="cell_size")
    h.add_argument("--dt", type=float, default=0.15, help="time step in mean free times")
    h.add_argument("--seed", type=int, default=0)
    h.add_argument("--out", default=None)
    h.add_argument("--checkpoint", default=None, help="checkpoint file (.npz)")
    h.add_argument(
        "--checkpoint-every",
        type=float,
        default=50.0,
        dest="checkpoint_every",
        help="checkpoint interval in tau (a final checkpoint is always written)",
    )
    h.add_argument("--resume", default=None, help="continue from this checkpoint")
    h.add_argument("--progress", action="store_true")
    h.add_argument(
        "--collisions",
        choices=COLLISION_NAMES,
        default="cell",
        help="collision-partner selection (nearest: nearest neighbour, no repeat)",
    )
    _add_rounding_arg(h)
    _add_parallel_arg(h)

    v = dsub.add_parser("viscosity", help="effective shear viscosity from shear-wave decay")
    _add_scene_args(v, need_length=False)
    v.add_argument("--L", type=float, default=None, help="box side (default: 0.8 L_c)")
    v.add_argument(
        "--cell-size",
        type=float,
        default=None,
        dest="cell_size",
        help="cell side in lambda (default: the DSMC default, dsmc.core.DEFAULT_CELL)",
    )
    v.add_argument(
        "--dt",
        type=float,
        default=None,
        help="time step in mean free times (default: the DSMC default, dsmc.core.DEFAULT_DT)",
    )
    v.add_argument("--collisions", choices=COLLISION_NAMES, default="cell")
    v.add_argument("--particles-per-cell", type=float, default=30.0, dest="particles_per_cell")
    v.add_argument("--seeds", type=int, default=4)
    v.add_argument("--seed", type=int, default=11, help="first seed")
    v.add_argument("--tau", type=float, default=40.0, help="collisions per particle per seed")
    v.add_argument("--out", default=None)
    _add_rounding_arg(v)
    _add_parallel_arg(v)

    sh = dsub.add_parser("shear", help="the free shear state, with standard errors")
    _add_scene_args(sh, need_length=True)
    n = sh.add_mutually_exclusive_group()
    n.add_argument("--particles", type=int, default=None)
    n.add_argument(
        "--per-cell",
        type=float,
        default=10.0,
        dest="per_cell",
        help="particles per collision cell (default 10; or give --particles)",
    )
    sh.add_argument("--cell-size", type=float, default=0.25, dest="cell_size")
    sh.add_argument("--dt", type=float, default=0.1, help="time step in mean free times")
    sh.add_argument("--seed", type=int, default=0)
    sh.add_argument("--seeds", type=int, default=1, help="seeds seed, seed+1, ...")
    sh.add_argument(
        "--tau-max", type=float, default=5000.0, dest="tau_max", help="give up after this tau"
    )
    sh.add_argument(
        "--window", type=float, default=None, help="tau averaged (default: 8 relaxations)"
    )
    sh.add_argument(
        "--settle",
        type=float,
        default=None,
        help="tau of shear before the window (default: 4-6 relaxations)",
    )
    sh.add_argument("--initial", choices=("homogeneous", "theory"), default="homogeneous")
    sh.add_argument("--slabs", type=int, default=128, help="slabs across the gradient")
    sh.add_argument("--out", default=None)
    sh.add_argument("--checkpoint", default=None, help="checkpoint file (.npz)")
    sh.add_argument("--checkpoint-every", type=float, default=50.0, dest="checkpoint_every")
    sh.add_argument("--resume", action="store_true", help="continue from --checkpoint")
    sh.add_argument("--progress", action="store_true")
    _add_parallel_arg(sh)

    p = sub.add_parser("sweep", help="a model over (alpha, L/L_c, seed) on dask.distributed")
    p.add_argument("--model", choices=("dsmc", "newton", "paper", "wnl"), default="dsmc")
    p.add_argument("--alpha", type=float, nargs="+", required=True)
    p.add_argument("--L-over-Lc", type=float, nargs="+", required=True, dest="L_over_Lc")
    p.add_argument("--dim", type=int, default=DEFAULT_DIM)
    p.add_argument("--seeds", type=int, default=1)
    p.add_argument("--seed", type=int, default=0, help="first seed")
    p.add_argument("--cell-size", type=float, default=0.25, dest="cell_size")
    p.add_argument("--dt", type=float, default=0.1)
    p.add_argument("--per-cell", type=float, default=10.0, dest="per_cell")
    p.add_argument("--initial", choices=("homogeneous", "theory"), default="theory")
    p.add_argument("--tau-max", type=float, default=6000.0, dest="tau_max")
    p.add_argument("--window", type=float, default=None)
    p.add_argument("--settle", type=float, default=None)
    p.add_argument("--dir", required=True, help="folder of the members (resumable)")
    p.add_argument(
        "--scheduler",
        default="local",
        help="'local' (a dask LocalCluster), 'serial', or a dask scheduler address",
    )
    p.add_argument("--workers", type=int, default=2, help="worker processes of 'local'")
    p.add_argument("--out", default=None, help="netCDF file of the merged sweep")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("run", help="main job: theory vs 1D Navier-Stokes on the default scene")
    _add_scene_args(p, need_length=False)
    p.add_argument("--L", type=float, default=DEFAULT_L, help="box side in mean free paths")
    _add_numerics(p, "spectral")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--noise", type=float, default=1e-3, help="rms of the initial noise")
    p.add_argument("--out-dir", default="ns-granular-run", dest="out_dir")
    p.add_argument(
        "--no-dsmc",
        action="store_true",
        dest="no_dsmc",
        help="skip the DSMC column (a short shear-state run, 1-2 minutes)",
    )
    return parser


#: API names of options as the command line spells them, for error messages.
CLI_OPTION_NAMES = {
    "L_over_Lc": "--L-over-Lc",
    "L": "--L",
    "alpha": "--alpha",
    "dim": "--dim",
    "grid": "--grid",
    "s_max": "--s-max",
    "wall_budget_s": "--wall-budget",
    "seed": "--seed",
    "particles": "--particles",
}


def _as_typed(message: str) -> str:
    """Rename an API option name that opens a message to its command-line spelling
    (``grid = 32 is even`` -> ``--grid 32 is even``, ``s_max must`` -> ``--s-max must``)."""
    import re

    def repl(m: re.Match[str]) -> str:
        flag = CLI_OPTION_NAMES[m.group(1)]
        return f"{flag} {m.group(2)}" if m.group(2) != "must" else f"{flag} must"

    names = "|".join(sorted(CLI_OPTION_NAMES, key=len, reverse=True))
    pattern = rf"^({names}) (?:= )?(must|-?[\d.]+(?:e[+-]?\d+)?|nan|inf)(?=[\s,;:)]|$)"
    return re.sub(pattern, repl, message, count=1)


#: Environment variable that makes the CLI re-raise errors with their traceback.
TRACEBACK_ENV = "NS_GRANULAR_TRACEBACK"


def _check_outputs(args: argparse.Namespace) -> None:
    """Check every output path before any computation starts (a result is never lost)."""
    from ns_granular.io import check_output_path

    for option, attr, is_dir in (
        ("--out", "out", False),
        ("--checkpoint", "checkpoint", False),
        ("--out-dir", "out_dir", True),
        ("--dir", "dir", True),
    ):
        path = getattr(args, attr, None)
        if path:
            check_output_path(path, option, directory=is_dir)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script.

    Every failure is one line on stderr: exit status 2 for bad input and failed runs
    (with the error's class for a failed computation), 3 for a run that stopped before
    converging, 130 for Ctrl-C.  ``--traceback`` (or ``NS_GRANULAR_TRACEBACK=1``)
    re-raises with the full traceback, for developers.
    """
    import os

    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    debug = args.traceback or os.environ.get(TRACEBACK_ENV, "") not in ("", "0")
    name = f"ns-granular {args.command}"
    try:
        _check_outputs(args)
        return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        if debug:
            raise
        print(f"{name}: interrupted (Ctrl-C); nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except ValueError as exc:
        if debug:
            raise
        print(f"{name}: error: {_as_typed(str(exc))}", file=sys.stderr)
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
