"""Figs. 2, 3 and the DSMC points of Figs. 4-6: the free shear state of hard disks.

Runs the DSMC from a homogeneous state in the paper's Fig. 1 box (alpha = 0.95,
L = 39 lambda, L/L_c ~ 1.205), records theta / T_H (Fig. 2), the density modes
rho_(2k_m,0), rho_(0,2k_m) and rho_(k_m,k_m) (Fig. 3) and the binned fields, and
averages A_n, A_T and omega~ over the late, steady part of the run, next to the
Navier-Stokes Newton solution and the paper's theory.

Cells and time step default to the accurate DSMC defaults (0.16 lambda, 0.09 mean
free times; about 1.8e6 particles, 11 minutes for tau = 1500).  ``--coarse`` uses
lambda/2 and 0.15 (1.8e5 particles, about 1 minute), whose viscosity is 6.6% high,
which shifts L_c and so the amplitudes by tens of percent.

Commands::

    python studies/dsmc_shear_state.py compute --coarse --tau 1500 --out out/dsmc_shear.nc
    python studies/dsmc_shear_state.py plot out/dsmc_shear.nc --png out/dsmc_shear.png

With the accurate defaults the shear state forms later (tau ~ 1200); average it with
``plot ... --steady-from 1300``.
"""

from __future__ import annotations

import argparse
import logging

import numpy as np
from matplotlib.figure import Figure

from dsmc.core import DEFAULT_CELL, DEFAULT_DT, DSMCConfig, DSMCSimulation
from dsmc.run import Runner
from dsmc.samplers import FieldSampler, HCSSampler, ModeSampler
from ns_granular.app.plotting import save_figure
from ns_granular.core.io import read_dataset, write_dataset
from ns_granular.core.scene import Scene
from ns_granular.core.theory import free_shear_state
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

ALPHA = 0.95
PAPER_L = 39.0
PPC = 30
#: Fraction of the run (at its end) averaged as the steady shear state.
STEADY_FRACTION = 0.4


def compute(
    tau: float,
    coarse: bool,
    seed: int,
    bins: int,
    out: str,
    checkpoint: str | None,
    L: float = PAPER_L,
) -> None:
    cell, dt = (0.5, 0.15) if coarse else (DEFAULT_CELL, DEFAULT_DT)
    m = round(L / cell)
    cfg = DSMCConfig(Scene(ALPHA, 2, L=m * cell), PPC * m * m, cell_size=cell, dt=dt, seed=seed)
    logging.info(
        "%d particles, %d^2 cells of %.3f lambda, dt = %.3f", cfg.particles, m, cfg.cell_length, dt
    )
    runner = Runner(
        DSMCSimulation(cfg),
        [HCSSampler(), ModeSampler(), FieldSampler(bins)],
        sample_every=5.0,
        checkpoint=checkpoint,
        checkpoint_every=100.0,
    )
    runner.run(tau, progress=True)
    write_dataset(runner.dataset(coarse=int(coarse)), out)
    logging.info("wrote %s after %.0f s", out, runner.wall_s)


def summary(ds, steady_from: float | None = None) -> dict[str, float]:
    """Late-time averages of the binned shear observables (flow direction chosen per
    sample by the observables module) and their spread, over tau >= ``steady_from``
    (default: the last STEADY_FRACTION of the run)."""
    tau = ds["tau"].values
    start = tau[-1] * (1 - STEADY_FRACTION) if steady_from is None else steady_from
    late = tau >= start
    out = {"steady_from": float(start)}
    rho = np.maximum(ds["rho_2km_0"].values, ds["rho_0_2km"].values)[late]
    out["particle_A_n"] = float(2 * np.mean(rho))
    out["particle_A_n_sd"] = float(2 * np.std(rho))
    for key in ("binned_A_n", "binned_A_T", "binned_omega_tilde"):
        v = ds[key].values[late]
        out[key] = float(np.mean(v))
        out[key + "_sd"] = float(np.std(v))
    out["shear_fraction"] = float(np.mean(ds["state"].values[late] == "shear"))
    return out


def plot(path: str, png: str, steady_from: float | None = None) -> None:
    ds = read_dataset(path)
    L = float(ds.attrs["L"])
    s = summary(ds, steady_from)
    print(
        f"L = {L:.4g} lambda; DSMC averages over tau >= {s['steady_from']:.0f} (shear "
        f"labelled in {s['shear_fraction']:.0%} of samples); A_n from the particle "
        f"modes: {s['particle_A_n']:.4f} +-{s['particle_A_n_sd']:.3f}"
    )
    try:
        th = free_shear_state(ALPHA, 2, L)
    except ValueError as err:  # below threshold: no shear state to compare with
        th = None
        print(f"  (no theory: {err})")
    ns = (
        None
        if th is None
        else solve_steady(SteadyConfig(Scene(ALPHA, 2, L_over_Lc=th.L_over_Lc))).observables
    )
    print(f"{'':>12}{'DSMC':>16}{'NS (Newton)':>14}{'paper':>10}")
    for key, theory_key in (("A_n", "A"), ("A_T", "A"), ("omega_tilde", "omega_tilde")):
        d, sd = s[f"binned_{key}"], s[f"binned_{key}_sd"]
        nsv = float("nan") if ns is None else getattr(ns, key)
        pv = float("nan") if th is None else getattr(th, theory_key)
        print(f"{key:>12}{d:>10.4f} +-{sd:.3f}{nsv:>14.4f}{pv:>10.4f}")
    fig = Figure(figsize=(9, 3.5), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    tau = ds["tau"].values
    ax1.plot(tau, ds["theta_over_TH"].values)
    ax1.set_xlabel("tau (collisions per particle)")
    ax1.set_ylabel("theta / T_H (Fig. 2)")
    rho2 = np.maximum(ds["rho_2km_0"].values, ds["rho_0_2km"].values)
    ax2.plot(tau, rho2, label="rho_2km (max of both axes)")
    ax2.plot(tau, ds["rho_km_km"].values, "--", label="rho_(km,km)")
    if th is not None:
        ax2.axhline(th.A / 2, color="k", lw=0.5, label="paper A/2")
    ax2.set_xlabel("tau")
    ax2.set_ylabel("density modes (Fig. 3)")
    ax2.legend(fontsize=7)
    save_figure(fig, png)


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--tau", type=float, default=1500.0)
    c.add_argument("--coarse", action="store_true")
    c.add_argument("--seed", type=int, default=1)
    c.add_argument("--bins", type=int, default=26)
    c.add_argument("--L", type=float, default=PAPER_L, help="box side in lambda")
    c.add_argument("--out", default="out/dsmc_shear.nc")
    c.add_argument("--checkpoint", default=None)
    q = sub.add_parser("plot")
    q.add_argument("path")
    q.add_argument("--png", default="out/dsmc_shear.png")
    q.add_argument(
        "--steady-from",
        type=float,
        default=None,
        dest="steady_from",
        help="average over tau >= this (default: the last 40%% of the run)",
    )
    args = p.parse_args(argv)
    if args.step == "compute":
        compute(args.tau, args.coarse, args.seed, args.bins, args.out, args.checkpoint, args.L)
    else:
        plot(args.path, args.png, args.steady_from)


if __name__ == "__main__":
    main()
