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

import numpy as np

from ns_granular import __version__

#: The paper's default scene (Fig. 1): alpha = 0.95, hard disks, L = 39 mean free paths.
DEFAULT_ALPHA = 0.95
DEFAULT_DIM = 2
DEFAULT_L = 39.0

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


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


def _evolve_config(args: argparse.Namespace) -> Any:
    from ns_granular.evolve import EvolveConfig

    return EvolveConfig(
        args.alpha,
        args.dim,
        args.L_over_Lc,
        model=args.model,
        grid=args.grid,
        noise=args.noise,
        seed=args.seed,
        s_max=args.s_max,
        solver=args.solver,
        wall_budget_s=args.wall_budget,
    )


def cmd_evolve(args: argparse.Namespace) -> int:
    """``ns-granular evolve``: integrate the rescaled Navier-Stokes equations."""
    from ns_granular.evolve import evolve
    from ns_granular.io import write_dataset

    result = evolve(_evolve_config(args), progress=args.progress)
    if args.out:
        write_dataset(result.dataset, args.out)
    print_result(result.summary(), as_json=args.json, title="Navier-Stokes time integration")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """``ns-granular run``: the main job on the default scene (theory vs 1D Navier-Stokes)."""
    from pathlib import Path

    from ns_granular.evolve import EvolveConfig, evolve
    from ns_granular.io import write_dataset
    from ns_granular.plotting import plot_profiles, save_figure
    from ns_granular.theory import free_shear_state

    th = free_shear_state(args.alpha, args.dim, args.L)
    cfg = EvolveConfig(args.alpha, args.dim, th.L_over_Lc, grid=args.grid, seed=args.seed)
    res = evolve(cfg, progress=not args.json)
    out = Path(args.out_dir)
    nc = write_dataset(res.dataset, out / "run.nc")
    x = np.asarray(res.state.grid.axes_coords[0])
    n, _, uy, T = res.state.data
    fig = plot_profiles(
        x,
        {"n": n, "T": T, "uy": uy},
        cfg.l_M,
        th,
        phase=res.observables.phase,
        title=f"alpha = {cfg.alpha}, d = {cfg.dim}, L = {th.L:.4g} lambda, "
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
    if args.json:
        payload = {**res.summary(), "theory": th.as_dict(), "netcdf": str(nc), "png": str(png)}
        print(json.dumps({k: _jsonable(v) for k, v in payload.items()}, default=float))
        return 0
    print(
        f"Free shear state: alpha = {cfg.alpha}, d = {cfg.dim}, L = {th.L:.4g} lambda "
        f"(L/L_c = {th.L_over_Lc:.4f}), 1D Navier-Stokes on {cfg.grid} cells"
    )
    print(f"  {'quantity':<14} {'Navier-Stokes':>14} {'theory':>10} {'NS/theory':>10}")
    for name, ns, theory_value in rows:
        print(f"  {name:<14} {ns:>14.6g} {theory_value:>10.6g} {ns / theory_value:>10.4f}")
    print(
        f"  state {o.state!r}, steady: {res.converged} at s = {res.s_final:.6g} "
        f"(residual {res.residual:.2g}), {res.steps} steps, {res.wall_s:.2f} s "
        f"(+ {res.compile_s:.2f} s compilation)"
    )
    print(f"  wrote {nc} and {png}")
    return 0


def cmd_dsmc(args: argparse.Namespace) -> int:
    """``ns-granular dsmc hcs``: DSMC of the homogeneous cooling state against theory."""
    from dsmc.core import DSMCConfig  # lazy: dsmc may import ns_granular, not the reverse
    from dsmc.run import RunInterrupted, run_hcs
    from ns_granular.io import write_dataset

    L = args.L
    if L is None:
        from ns_granular.theory import critical_length

        L = 0.8 * float(critical_length(args.alpha, args.dim)) if args.alpha < 1 else 20.0
        cells = max(1, round(L / args.cell_size))
        L = cells * args.cell_size
    cfg = DSMCConfig(
        args.alpha,
        args.dim,
        L,
        args.particles,
        cell_size=args.cell_size,
        dt=args.dt,
        seed=args.seed,
    )
    try:
        res = run_hcs(
            cfg, args.tau, checkpoint=args.checkpoint, resume=args.resume, progress=args.progress
        )
    except RunInterrupted as err:
        print(f"ns-granular dsmc: {err}", file=sys.stderr)
        return EXIT_INTERRUPTED
    if args.out:
        write_dataset(res.dataset, args.out)
    print_result(
        {
            "L": cfg.L,
            "particles": cfg.particles,
            "particles_per_cell": cfg.particles_per_cell,
            **res.summary(),
        },
        as_json=args.json,
        title="DSMC homogeneous cooling state",
    )
    return 0


def cmd_steady(args: argparse.Namespace) -> int:
    """``ns-granular steady``: Newton solve of the free shear state (1D model)."""
    from ns_granular.steady import SteadyConfig, solve_steady

    res = solve_steady(SteadyConfig(args.alpha, args.dim, args.L_over_Lc, grid=args.grid))
    print_result(res.summary(), as_json=args.json, title="Steady free shear state (Newton)")
    return 0


def cmd_branch(args: argparse.Namespace) -> int:
    """``ns-granular branch``: pseudo-arclength continuation of the shear branch."""
    from ns_granular.io import write_dataset
    from ns_granular.steady import BranchConfig, continue_branch

    cfg = BranchConfig(
        args.alpha, args.dim, R_from=args.R_from, R_to=args.R_to, grid=args.grid, ds_max=args.ds_max
    )
    ds = continue_branch(cfg, progress=not args.json)
    if args.out:
        write_dataset(ds, args.out)
    keys = [
        "L_over_Lc",
        "A_n",
        "A_T",
        "omega_tilde",
        "cooling_ratio",
        "energy_ratio",
        "beta",
        "residual",
        "stable",
    ]
    rows = [
        {k: ds[k].values[i].item() for k in keys}
        | {"leading_eigenvalue": float(ds["eig_real"].values[i, 0])}
        for i in range(ds.sizes["point"])
    ]
    if args.json:
        print(json.dumps(rows))
        return 0
    print(
        f"Shear branch, alpha = {cfg.alpha}, d = {cfg.dim}, {cfg.grid} cells; "
        f"bifurcation at L/L_c = {ds.attrs['critical_ratio']:.8f} (discrete)"
    )
    print(
        "  "
        + "".join(
            f"{k:>14}"
            for k in ["L/L_c", "A_n", "A_T", "omega~", "zeta_S/zeta*", "lead eig", "stable"]
        )
    )
    for r in rows:
        print(
            "  "
            + "".join(
                f"{r[k]:>14.6g}"
                for k in [
                    "L_over_Lc",
                    "A_n",
                    "A_T",
                    "omega_tilde",
                    "cooling_ratio",
                    "leading_eigenvalue",
                ]
            )
            + f"{r['stable']!s:>14}"
        )
    return 0


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "steady": cmd_steady,
    "branch": cmd_branch,
    "dsmc": cmd_dsmc,
    "theory": cmd_theory,
    "evolve": cmd_evolve,
    "run": cmd_run,
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ns-granular``."""
    parser = argparse.ArgumentParser(prog="ns-granular", description=__doc__)
    parser.add_argument("--version", action="version", version=f"ns-granular {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("theory", help="analytic free-shear-state predictions")
    _add_scene_args(p, need_length=True)

    from ns_granular.evolve import SOLVERS

    p = sub.add_parser("evolve", help="integrate the rescaled Navier-Stokes equations")
    _add_scene_args(p, need_length=False)
    p.add_argument("--L-over-Lc", type=float, required=True, dest="L_over_Lc")
    p.add_argument("--model", choices=["1d", "2d"], default="1d")
    p.add_argument("--grid", type=int, default=64, help="cells per side")
    p.add_argument("--noise", type=float, default=1e-3, help="rms of the initial noise")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--s-max", type=float, default=5000.0, dest="s_max")
    p.add_argument("--solver", choices=sorted(SOLVERS), default="euler")
    p.add_argument(
        "--wall-budget",
        type=float,
        default=600.0,
        dest="wall_budget",
        help="wall-time budget in seconds",
    )
    p.add_argument("--out", default=None, help="netCDF output file")
    p.add_argument("--progress", action="store_true", help="show a progress bar")

    p = sub.add_parser("steady", help="Newton solve of the steady free shear state (1D)")
    _add_scene_args(p, need_length=False)
    p.add_argument("--L-over-Lc", type=float, required=True, dest="L_over_Lc")
    p.add_argument("--grid", type=int, default=64)

    p = sub.add_parser("branch", help="continuation of the shear branch in L/L_c (1D)")
    _add_scene_args(p, need_length=False)
    p.add_argument("--from", type=float, default=1.0, dest="R_from")
    p.add_argument("--to", type=float, default=2.0, dest="R_to")
    p.add_argument("--grid", type=int, default=64)
    p.add_argument(
        "--ds-max",
        type=float,
        default=0.2,
        dest="ds_max",
        help="largest arclength step (rms field change)",
    )
    p.add_argument("--out", default=None)

    p = sub.add_parser("dsmc", help="particle simulations (DSMC)")
    dsub = p.add_subparsers(dest="scene", required=True)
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
    h.add_argument("--resume", default=None, help="continue from this checkpoint")
    h.add_argument("--progress", action="store_true")

    p = sub.add_parser("run", help="main job: theory vs 1D Navier-Stokes on the default scene")
    _add_scene_args(p, need_length=False)
    p.add_argument("--L", type=float, default=DEFAULT_L, help="box side in mean free paths")
    p.add_argument("--grid", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out-dir", default="ns-granular-run", dest="out_dir")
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
