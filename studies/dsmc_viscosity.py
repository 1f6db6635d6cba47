"""DSMC discretisation study: effective shear viscosity against cell size and time step.

The HCS is blind to the cell size, so the DSMC defaults are set from the decay of a
seeded transverse velocity wave in a box below L_c (alpha = 0.95, L = 0.8 L_c, hard
disks), averaged over seeds (:mod:`dsmc.viscosity`).  The effective reduced viscosity
is fitted as eta(dx, dt) = eta_0 + a dx^2 + b dt^2 (the known scaling of DSMC errors)
and each setting's error against the extrapolated eta_0 is printed with its cost.

Expected runtime: about 6 minutes (2 cores).

Commands::

    python studies/dsmc_viscosity.py compute --out out/viscosity.nc
    python studies/dsmc_viscosity.py plot out/viscosity.nc --png out/viscosity.png
"""

from __future__ import annotations

import argparse
import itertools
import logging
import time

import numpy as np
import xarray as xr

from dsmc.core import DSMCConfig
from dsmc.viscosity import measure_viscosity
from ns_granular.io import read_dataset, write_dataset
from ns_granular.plotting import save_figure
from ns_granular.scene import Scene
from ns_granular.theory import critical_length

ALPHA = 0.95
PPC = 30


def compute(cells: list[float], dts: list[float], seeds: int, tau: float, out: str) -> None:
    L0 = 0.8 * float(critical_length(ALPHA, 2))
    rows = []
    for cell, dt in itertools.product(cells, dts):
        m = round(L0 / cell)
        cfg = DSMCConfig(Scene(ALPHA, 2, L=m * cell), PPC * m * m, cell_size=cell, dt=dt, seed=11)
        t0 = time.perf_counter()
        r = measure_viscosity(cfg, seeds=seeds, tau_end=tau)
        rows.append((cell, dt, r.eta_eff, r.eta_stderr, r.particle_steps, time.perf_counter() - t0))
        logging.info(
            "cell %.3f dt %.3f: eta_eff = %.4f +- %.4f (%.1f s)",
            cell,
            dt,
            r.eta_eff,
            r.eta_stderr,
            rows[-1][-1],
        )
    arr = np.array(rows)
    ds = xr.Dataset(
        {
            "eta_eff": ("run", arr[:, 2]),
            "eta_stderr": ("run", arr[:, 3]),
            "particle_steps": ("run", arr[:, 4]),
            "wall_s": ("run", arr[:, 5]),
        },
        coords={"cell": ("run", arr[:, 0]), "dt": ("run", arr[:, 1])},
        attrs={
            "alpha": ALPHA,
            "particles_per_cell": PPC,
            "seeds": seeds,
            "tau": tau,
            "eta_star": float(r.eta_star),
        },
    )
    write_dataset(ds, out)
    report(ds)


def fit(ds: xr.Dataset) -> np.ndarray:
    """Weighted least squares eta = eta_0 + a dx^2 + b dt^2."""
    A = np.stack([np.ones(ds.sizes["run"]), ds["cell"].values ** 2, ds["dt"].values ** 2], 1)
    w = 1 / np.maximum(ds["eta_stderr"].values, 1e-4)
    return np.linalg.lstsq(A * w[:, None], ds["eta_eff"].values * w, rcond=None)[0]


def report(ds: xr.Dataset) -> None:
    eta0, a, b = fit(ds)
    print(
        f"extrapolated eta_0 = {eta0:.4f} (Navier-Stokes eta* = {ds.attrs['eta_star']:.4f});"
        f" eta = eta_0 + {a:.3f} dx^2 + {b:.3f} dt^2"
    )
    print(
        f"{'cell/lambda':>12}{'dt/t_mf':>9}{'eta_eff':>9}{'+-':>8}{'error vs eta_0':>16}"
        f"{'particle-steps':>16}{'wall s':>8}"
    )
    for i in range(ds.sizes["run"]):
        e = float(ds["eta_eff"][i])
        print(
            f"{float(ds['cell'][i]):>12.3f}{float(ds['dt'][i]):>9.3f}{e:>9.4f}"
            f"{float(ds['eta_stderr'][i]):>8.4f}{e / eta0 - 1:>+16.2%}"
            f"{float(ds['particle_steps'][i]):>16.3g}{float(ds['wall_s'][i]):>8.1f}"
        )


def plot(path: str, png: str) -> None:
    from matplotlib.figure import Figure

    ds = read_dataset(path)
    eta0, a, _ = fit(ds)
    fig = Figure(figsize=(5, 3.5))
    ax = fig.subplots()
    for dt in np.unique(ds["dt"].values):
        sel = ds["dt"].values == dt
        ax.errorbar(
            ds["cell"].values[sel] ** 2,
            ds["eta_eff"].values[sel],
            yerr=ds["eta_stderr"].values[sel],
            fmt="o",
            label=f"dt = {dt} t_mf",
        )
    x = np.linspace(0, float(ds["cell"].max()) ** 2, 10)
    ax.plot(x, eta0 + a * x, "-", label="fit")
    ax.axhline(ds.attrs["eta_star"], ls=":", color="k", label="Navier-Stokes eta*")
    ax.set_xlabel("(cell / lambda)^2")
    ax.set_ylabel("effective eta*")
    ax.legend(fontsize=8)
    save_figure(fig, png)


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--cells", type=float, nargs="+", default=[0.5, 0.35, 0.25, 0.18])
    c.add_argument("--dts", type=float, nargs="+", default=[0.15, 0.3])
    c.add_argument("--seeds", type=int, default=6)
    c.add_argument("--tau", type=float, default=60.0)
    c.add_argument("--out", default="out/viscosity.nc")
    q = sub.add_parser("plot")
    q.add_argument("path")
    q.add_argument("--png", default="out/viscosity.png")
    args = p.parse_args(argv)
    if args.step == "compute":
        compute(args.cells, args.dts, args.seeds, args.tau, args.out)
    else:
        plot(args.path, args.png)


if __name__ == "__main__":
    main()
