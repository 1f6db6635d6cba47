"""``ns-granular dsmc hcs|viscosity|shear``: the DSMC measurements."""

from __future__ import annotations

import argparse
from typing import Any

from ns_granular.app.cli.common import (
    DEFAULT_L,
    DSMC_TAU_MAX,
    Parser,
    add_cells,
    add_collisions,
    add_initial,
    add_parallel,
    add_rounding,
    add_scene_args,
    emit,
    scene_from_args,
    show_progress,
)

#: The DSMC's default cell side (mean free paths) and time step (mean free times), as
#: dsmc.core's DEFAULT_CELL and DEFAULT_DT (the parser imports no numba code; a test
#: checks they agree).
DSMC_DEFAULT_CELL = 0.16
DSMC_DEFAULT_DT = 0.09


def add_parser(sub: Any) -> None:
    """Add ``dsmc`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("dsmc", help="particle simulations (DSMC)")
    dsub = p.add_subparsers(dest="scene", required=True, parser_class=Parser)
    for add in (_add_hcs, _add_viscosity, _add_shear):
        add(dsub)


def _add_hcs(dsub: Any) -> None:
    """``dsmc hcs``: the homogeneous cooling state."""
    h = dsub.add_parser("hcs", help="homogeneous cooling state: cooling rate and a2")
    add_scene_args(h, need_length=False)
    h.add_argument("--particles", type=int, required=True, help="number of particles")
    h.add_argument("--tau", type=float, required=True, help="collisions per particle")
    h.add_argument(
        "--L",
        type=float,
        default=None,
        help="box side in lambda (default: 0.8 L_c, below the shear instability)",
    )
    add_cells(h, 0.5, 0.15)
    h.add_argument("--seed", type=int, default=0, help="seed of the (first) run")
    h.add_argument(
        "--out", default=None, help="netCDF file of the run (default: none, not written)"
    )
    h.add_argument(
        "--checkpoint", default=None, help="checkpoint file (.npz; default: none, no checkpoint)"
    )
    h.add_argument(
        "--checkpoint-every",
        type=float,
        default=50.0,
        dest="checkpoint_every",
        help="checkpoint interval in tau (a final checkpoint is always written)",
    )
    h.add_argument("--resume", action="store_true", help="continue from --checkpoint")
    h.add_argument("--progress", action="store_true", help="show a progress bar")
    add_collisions(h)
    add_rounding(h)
    add_parallel(h)

    h.set_defaults(handler=cmd_dsmc_hcs)


def _add_viscosity(dsub: Any) -> None:
    """``dsmc viscosity``: the shear-wave viscosity."""
    v = dsub.add_parser("viscosity", help="effective shear viscosity from shear-wave decay")
    add_scene_args(v, need_length=False)
    v.add_argument(
        "--L", type=float, default=None, help="box side in mean free paths (default: 0.8 L_c)"
    )
    v.add_argument(
        "--cell-size",
        type=float,
        default=None,
        dest="cell_size",
        help=f"collision-cell side in mean free paths (default: {DSMC_DEFAULT_CELL:g})",
    )
    v.add_argument(
        "--dt",
        type=float,
        default=None,
        help=f"time step in mean free times (default: {DSMC_DEFAULT_DT:g})",
    )
    add_collisions(v)
    v.add_argument(
        "--particles-per-cell",
        type=float,
        default=30.0,
        dest="particles_per_cell",
        help="particles per collision cell",
    )
    v.add_argument("--seeds", type=int, default=4, help="independent runs averaged")
    v.add_argument("--seed", type=int, default=11, help="first seed")
    v.add_argument("--tau", type=float, default=40.0, help="collisions per particle per seed")
    v.add_argument(
        "--out", default=None, help="netCDF file of the measurement (default: none, not written)"
    )
    add_rounding(v)
    add_parallel(v)

    v.set_defaults(handler=cmd_dsmc_viscosity)


def _add_shear(dsub: Any) -> None:
    """``dsmc shear``: the free shear state."""
    sh = dsub.add_parser("shear", help="the free shear state, with standard errors")
    add_scene_args(sh, need_length=True)
    n = sh.add_mutually_exclusive_group()
    n.add_argument(
        "--particles", type=int, default=None, help="number of particles (default: from --per-cell)"
    )
    n.add_argument(
        "--per-cell",
        type=float,
        default=10.0,
        dest="per_cell",
        help="particles per collision cell (default 10; or give --particles)",
    )
    add_cells(sh, 0.25, 0.1)
    add_collisions(sh)
    sh.add_argument("--seed", type=int, default=0, help="seed of the (first) run")
    sh.add_argument("--seeds", type=int, default=1, help="seeds seed, seed+1, ...")
    sh.add_argument(
        "--tau-max",
        type=float,
        default=DSMC_TAU_MAX,
        dest="tau_max",
        help="give up after this many collisions per particle",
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
    add_initial(sh)
    sh.add_argument("--slabs", type=int, default=128, help="slabs across the gradient")
    sh.add_argument(
        "--out", default=None, help="netCDF file of the run (default: none, not written)"
    )
    sh.add_argument(
        "--checkpoint", default=None, help="checkpoint file (.npz; default: none, no checkpoint)"
    )
    sh.add_argument(
        "--checkpoint-every",
        type=float,
        default=50.0,
        dest="checkpoint_every",
        help="collisions per particle between checkpoints",
    )
    sh.add_argument("--resume", action="store_true", help="continue from --checkpoint")
    sh.add_argument("--progress", action="store_true", help="show a progress bar")
    add_parallel(sh)
    sh.set_defaults(handler=cmd_dsmc_shear)


def _resume_file(args: argparse.Namespace) -> str | None:
    """The checkpoint ``--resume`` continues from (``--checkpoint``), or None."""
    if not args.resume:
        return None
    if args.checkpoint is None:
        msg = "--resume needs --checkpoint FILE (the file written by the interrupted run)"
        raise ValueError(msg)
    return str(args.checkpoint)


def cmd_dsmc_hcs(args: argparse.Namespace) -> int:
    """``ns-granular dsmc hcs``: DSMC of the homogeneous cooling state against theory."""
    from dsmc.core import DSMCConfig  # lazy: dsmc may import ns_granular, not the reverse
    from dsmc.run import run_hcs
    from ns_granular.core.scene import Scene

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
    res = run_hcs(
        cfg,
        args.tau,
        checkpoint=args.checkpoint,
        checkpoint_every=args.checkpoint_every,
        resume=_resume_file(args),
        progress=show_progress(args),
    )
    res.extra.update(
        particles=cfg.particles, particles_per_cell=cfg.particles_per_cell, seed=cfg.seed
    )
    return emit(res, args, title="DSMC homogeneous cooling state")


def cmd_dsmc_viscosity(args: argparse.Namespace) -> int:
    """``ns-granular dsmc viscosity``: effective shear viscosity from shear-wave decay."""
    from dsmc.core import DEFAULT_CELL, DEFAULT_DT, DSMCConfig
    from dsmc.viscosity import measure_viscosity
    from ns_granular.core.scene import Scene
    from ns_granular.core.validate import check_integer, check_positive

    check_positive(args.particles_per_cell, "particles_per_cell")
    check_integer(args.seeds, "seeds", minimum=1)
    check_positive(args.tau, "tau")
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


def cmd_dsmc_shear(args: argparse.Namespace) -> int:
    """``ns-granular dsmc shear``: the free shear state measured by DSMC, with errors."""
    from dsmc.core import DSMCConfig
    from dsmc.shear import ShearConfig, measure_shear
    from ns_granular.core.validate import check_integer, check_positive

    check_integer(args.seeds, "seeds", minimum=1)
    check_positive(args.cell_size, "cell_size")
    _resume_file(args)
    scene = scene_from_args(args, default_L=DEFAULT_L)
    scene.require_shear_box()
    options = {
        "cell_size": args.cell_size,
        "dt": args.dt,
        "seed": args.seed,
        "collisions": args.collisions,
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
    res = measure_shear(
        cfg,
        seeds=args.seeds,
        checkpoint=args.checkpoint,
        checkpoint_every=args.checkpoint_every,
        resume=args.resume,
        progress=show_progress(args),
    )
    return emit(res, args, title="DSMC free shear state")
