"""``ns-granular run``: the main job on the default scene."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ns_granular.app.cli.common import (
    DEFAULT_L,
    ERROR_OBSERVABLES,
    EXIT_NOT_CONVERGED,
    add_numerics,
    add_scene_args,
    jsonable_tree,
    scene_from_args,
    show_progress,
    shown,
)


def add_parser(sub: Any) -> None:
    """Add ``run`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("run", help="main job: theory vs 1D Navier-Stokes on the default scene")
    add_scene_args(p, need_length=False)
    p.add_argument("--L", type=float, default=DEFAULT_L, help="box side in mean free paths")
    add_numerics(p, "spectral")
    p.add_argument("--seed", type=int, default=0, help="seed of the initial noise and the DSMC")
    p.add_argument("--noise", type=float, default=1e-3, help="rms of the initial noise")
    p.add_argument(
        "--out-dir", default="ns-granular-run", dest="out_dir", help="folder of the outputs"
    )
    p.add_argument(
        "--no-dsmc",
        action="store_true",
        dest="no_dsmc",
        help="skip the DSMC column (a short shear-state run: about 26 s on 2 cores, more "
        "the first time, when numba compiles its kernels)",
    )
    p.set_defaults(handler=cmd_run)


def cmd_run(args: argparse.Namespace) -> int:
    """``ns-granular run``: the main job on the default scene (theory vs 1D Navier-Stokes).

    Both columns come from :func:`ns_granular.app.solve.solve`: Navier-Stokes is its
    ``evolve-1d`` model with the given scheme and grid (its numerical error, and its
    model error against the DSMC where the DSMC measured the scene), the DSMC its
    ``dsmc`` model at the ``fast`` fidelity.
    """
    from pathlib import Path

    import numpy as np

    from dsmc.interface import dsmc_fidelity_description
    from ns_granular.app.plotting import plot_profiles, save_figure
    from ns_granular.app.solve import SolveRefused, solve
    from ns_granular.core.io import write_dataset
    from ns_granular.navier_stokes.evolve import EvolveResult
    from ns_granular.navier_stokes.schemes import get_scheme

    scene = scene_from_args(args, default_L=DEFAULT_L)
    scene.require_shear_box()
    th = scene.theory("paper")
    # the grid --grid's help names (the scheme's default), not solve's fidelity preset
    grid = get_scheme(args.scheme).default_grid if args.grid is None else args.grid
    options = {"scheme": args.scheme, "grid": grid}
    try:
        ns = solve(
            scene,
            model="evolve-1d",
            observables=ERROR_OBSERVABLES,
            options=options,
            progress=show_progress(args),
        )
    except SolveRefused as err:
        print(f"ns-granular run: {err}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    res = ns.inner
    assert isinstance(res, EvolveResult)  # time integration always keeps its run
    out = Path(args.out_dir)
    nc = write_dataset(ns.dataset, out / "run.nc")
    dsmc = None if args.no_dsmc else dsmc_column(scene, args, out)
    x = np.asarray(res.state.grid.axes_coords[0])
    n, _, uy, T = res.state.data
    fig = plot_profiles(
        x,
        {"n": n, "T": T, "uy": uy},
        scene.l_M,
        th,
        phase=res.observables.phase,
        title=rf"$\alpha = {scene.alpha:g}$, $d = {scene.dim}$, $L = {th.L:.4g}\,\lambda$, "
        rf"$L/L_c = {th.L_over_Lc:.4g}$",
        others=None if dsmc is None else {"DSMC, one short run": dsmc_profiles(dsmc, scene, res)},
    )
    png = save_figure(fig, out / "profiles.png")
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
            payload["dsmc"] = {**dsmc.summary(), "fidelity": dsmc_fidelity_description("fast")}
        print(json.dumps(jsonable_tree(payload), default=float))
    else:
        print_run_table(scene, ns, th, dsmc)
        print(f"  wrote {nc} and {png}" + ("" if dsmc is None else f" and {out / 'dsmc.nc'}"))
    return 0 if ok else EXIT_NOT_CONVERGED


def print_run_table(scene: Any, ns: Any, th: Any, dsmc: Any) -> None:
    """The main job's text table: Navier-Stokes (``solve``'s answer ``ns``) with its
    numerical and model errors, the theory ``th`` and the DSMC column, if any."""
    from dsmc.interface import dsmc_fidelity_description

    res = ns.inner
    o = res.observables
    rows = [
        ("A_n", o.A_n, th.A),
        ("A_T", o.A_T, th.A),
        ("omega_tilde", o.omega_tilde, th.omega_tilde),
        ("cooling_ratio", o.cooling_ratio, th.cooling_ratio),
        ("energy_ratio", o.energy_ratio, th.energy_ratio),
    ]
    print(
        f"Free shear state: {scene.describe()}, 1D Navier-Stokes, {res.config.scheme} scheme "
        f"on {res.config.grid} points"
    )
    head = (
        f"  {'quantity':<14} {'Navier-Stokes':>14} {'numerical':>9} {'model':>9} "
        f"{'theory':>10} {'NS/theory':>10}"
    )
    if dsmc is not None:
        head += f" {'DSMC':>12} {'+-':>8}"
    print(head)
    for name, value, theory_value in rows:
        line = (
            f"  {name:<14} {value:>14.8g} {shown(ns.errors[name])} "
            f"{shown(ns.model_errors[name])} {theory_value:>10.6g} "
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
        "  absolute error bounds: numerical, of the discretised equations; model, "
        "Navier-Stokes against the DSMC where the DSMC measured this scene (blank: unknown)"
    )
    if dsmc is not None:
        print(
            f"  DSMC ({dsmc_fidelity_description('fast')}), not included in +-, the standard "
            f"error; {dsmc.message}; {dsmc.wall_s:.0f} s"
        )


def dsmc_profiles(dsmc: Any, scene: Any, ns: Any) -> tuple[Any, dict[str, Any]]:
    """The DSMC's aligned mean profiles in the PDE's scaled length, at its phase."""
    import numpy as np

    from ns_granular.core.units import l_per_lambda

    ds = dsmc.dataset
    x = (ds["x_slab"].values * l_per_lambda(scene.dim) + ns.observables.phase) % scene.l_M
    order = np.argsort(x)  # the shift wraps around the periodic box
    names = {"n": "profile_n", "T": "profile_T", "uy": "profile_u"}
    fields = {k: ds[v].values[order] for k, v in names.items()}
    fields.update(
        {
            f"{k}_stderr": ds[f"{v}_stderr"].values[order]
            for k, v in names.items()
            if f"{v}_stderr" in ds
        }
    )
    return x[order], fields


def dsmc_column(scene: Any, args: argparse.Namespace, out: Any) -> Any:
    """The main job's DSMC column: ``solve``'s DSMC model at the fast fidelity, the
    measurement uncorrected (its standard errors)."""
    from ns_granular.app.solve import solve
    from ns_granular.core.io import write_dataset

    # the run itself, with its standard errors: the column shows the measurement
    inner = solve(
        scene,
        model="dsmc",
        fidelity="fast",
        observables=ERROR_OBSERVABLES,
        options={"correct": False},
        progress=show_progress(args),
    ).inner
    assert inner is not None  # the DSMC model always keeps its run
    write_dataset(inner.dataset, out / "dsmc.nc")
    return inner
