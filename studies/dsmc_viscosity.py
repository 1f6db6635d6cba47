"""DSMC discretisation study: effective shear viscosity against cell size and time step.

The HCS is blind to the cell size, so the DSMC defaults are set from the decay of a
seeded transverse velocity wave in a box below L_c (alpha = 0.95, L = 0.8 L_c, hard
disks), averaged over seeds (:mod:`dsmc.viscosity`).  The effective reduced viscosity
is fitted as eta(dx, dt) = eta_0 + a dx^2 + b dt^2 (the known scaling of DSMC errors)
and each setting's error against the extrapolated eta_0 is printed with its cost.

The defaults themselves rest on precise points: ``ns-granular dsmc viscosity --json``
runs with many seeds at a few settings (about 30 core-minutes each), kept with their
commands in ``docs/data/viscosity_per_cell.json``.  ``add`` files one run there;
``precise`` pools the runs of each setting, fits
eta = eta_0 + a dx^2 + b dt^2 + c [30 per cell] and prints the cheapest setting at a
given bias with its work relative to the defaults (``--write`` stores pools and fit).

Expected runtime: about 6 minutes (2 cores) for ``compute``; seconds for the rest.

Commands::

    python studies/dsmc_viscosity.py compute --out out/viscosity.nc
    python studies/dsmc_viscosity.py plot out/viscosity.nc --png out/viscosity.png
    ns-granular dsmc viscosity --alpha 0.95 --dim 2 --cell-size 0.16 --dt 0.09 \
        --particles-per-cell 10 --seeds 144 --seed 1000 --json > run.json
    python studies/dsmc_viscosity.py add docs/data/viscosity_per_cell.json run.json \
        --command "ns-granular dsmc viscosity ... (as run)"
    python studies/dsmc_viscosity.py precise docs/data/viscosity_per_cell.json --write
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from dsmc.core import DEFAULT_CELL, DEFAULT_DT, DEFAULT_ROUNDING, DSMCConfig
from dsmc.viscosity import measure_viscosity
from ns_granular.app.plotting import save_figure
from ns_granular.core.io import atomic_write_bytes, read_dataset, write_dataset
from ns_granular.core.scene import Scene
from ns_granular.core.theory import critical_length

#: Rounding of the stored rows that name none (they were run before the choice existed).
UNLABELLED_ROUNDING = "carry"

ALPHA = 0.95
PPC = 30
#: Viscosity bias, relative to the converged value, that the defaults are chosen for.
BUDGET = 0.005
#: Particles per cell of the converged value the precise fit reports (the offset
#: term ``c`` is the difference at 30 per cell).
FIT_PER_CELL = 10
#: The rounding of the candidate numbers whose points the precise fit takes (the
#: default): random rounding raises the viscosity at small dt (about +1% at dt 0.03).
FIT_ROUNDING = DEFAULT_ROUNDING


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


@dataclass(frozen=True)
class Precise:
    """The pooled precise runs of one setting (inverse-variance mean)."""

    cell: float
    dt: float
    per_cell: float
    eta: float
    stderr: float
    seeds: int
    particle_steps: float
    #: Rounding of the cells' candidate numbers (runs filed before it was recorded
    #: carried the fraction).  Only the default's (:data:`FIT_ROUNDING`) are fitted.
    rounding: str = UNLABELLED_ROUNDING


@dataclass(frozen=True)
class PreciseFit:
    """``eta = eta_0 + a dx^2 + b dt^2 + c [per_cell != FIT_PER_CELL]``, weighted."""

    coef: np.ndarray
    cov: np.ndarray
    chi2: float
    dof: int

    def predict(self, cell: float, dt: float, per_cell: float) -> float:
        """The fitted eta_eff at a setting."""
        return float(_design_row(cell, dt, per_cell) @ self.coef)

    def bias(self, cell: float, dt: float) -> tuple[float, float]:
        """Relative bias at ``FIT_PER_CELL`` and its standard error from the fit."""
        eta0, a, b = self.coef[:3]
        value = (a * cell**2 + b * dt**2) / eta0
        grad = np.array([-value, cell**2, dt**2, 0.0]) / eta0
        return float(value), float(math.sqrt(grad @ self.cov @ grad))


def _design_row(cell: float, dt: float, per_cell: float) -> np.ndarray:
    """The fit's regressors at a setting: 1, dx^2, dt^2 and the 30-per-cell indicator."""
    return np.array([1.0, cell**2, dt**2, float(per_cell != FIT_PER_CELL)])


def _key(result: dict) -> tuple[float, float, float, str]:
    return (round(result["cell_size"], 6), round(result["dt"], 6), round(
        result["particles"] / (round(result["L"] / result["cell_size"]) ** result["dim"]), 3
    ), result.get("rounding", UNLABELLED_ROUNDING))  # fmt: skip


def add(path: str, result_file: str, command: str) -> None:
    """File one ``dsmc viscosity --json`` result with its command (atomic rewrite)."""
    data = json.loads(Path(path).read_text())
    result = json.loads(Path(result_file).read_text())
    if any(run["result"] == result for run in data["runs"]):
        msg = f"{result_file} is already filed in {path}: each run counts once in the pools"
        raise ValueError(msg)
    cell, dt, per_cell, rounding = _key(result)
    data["runs"].append(
        {
            "setting": f"{cell:g} lambda, dt {dt:g}, {rounding} rounding",
            "particles_per_cell": per_cell,
            "command": command,
            "result": result,
        }
    )
    atomic_write_bytes(path, json.dumps(data, indent=1).encode())


def pooled(data: dict) -> list[Precise]:
    """The runs of each (cell, dt, per cell, rounding), pooled by inverse variance."""
    groups: dict[tuple[float, float, float, str], list[dict]] = {}
    for run in data["runs"]:
        groups.setdefault(_key(run["result"]), []).append(run["result"])
    out = []
    for (cell, dt, per_cell, rounding), runs in sorted(groups.items()):
        w = np.array([1 / r["eta_eff_stderr"] ** 2 for r in runs])
        eta = float(np.sum(w * [r["eta_eff"] for r in runs]) / w.sum())
        out.append(
            Precise(
                cell, dt, per_cell, eta, float(1 / math.sqrt(w.sum())),
                sum(r["seeds"] for r in runs), float(sum(r["particle_steps"] for r in runs)),
                rounding,
            )
        )  # fmt: skip
    return out


def fit_precise(points: list[Precise]) -> PreciseFit:
    """Weighted least squares over the pooled points (needs more than four)."""
    A = np.array([_design_row(p.cell, p.dt, p.per_cell) for p in points])
    y = np.array([p.eta for p in points])
    w = 1 / np.array([p.stderr for p in points])
    if len(points) <= A.shape[1]:
        msg = f"the precise fit needs more than {A.shape[1]} settings, got {len(points)}"
        raise ValueError(msg)
    coef = np.linalg.lstsq(A * w[:, None], y * w, rcond=None)[0]
    cov = np.linalg.inv((A * w[:, None]).T @ (A * w[:, None]))
    chi2 = float(np.sum(((A @ coef - y) * w) ** 2))
    return PreciseFit(coef, cov, chi2, len(points) - A.shape[1])


def cheapest(fit: PreciseFit, budget: float = BUDGET, dim: int = 2) -> tuple[float, float]:
    """Cell size and time step of least work ``dx^-dim / dt`` at bias ``budget``.

    On ``a dx^2 + b dt^2 = budget eta_0`` the work is least where the cells take
    ``dim / (dim + 1)`` of the bias and the time step the rest (Lagrange).
    """
    eta0, a, b = fit.coef[:3]
    if a <= 0 or b <= 0:
        msg = f"the fitted coefficients a = {a:.3g}, b = {b:.3g} must be positive"
        raise ValueError(msg)
    total = budget * eta0
    return math.sqrt(dim * total / ((dim + 1) * a)), math.sqrt(total / ((dim + 1) * b))


def work(cell: float, dt: float, per_cell: float, dim: int = 2) -> float:
    """Particle-steps per unit time and box volume (mean free paths and times)."""
    return per_cell / (cell**dim * dt)


def _rounding(point: Precise) -> str:
    """The table's rounding column: points of another rounding are not fitted."""
    return point.rounding if point.rounding == FIT_ROUNDING else f"{point.rounding} (not fitted)"


def precise(path: str, write: bool = False) -> PreciseFit:
    data = json.loads(Path(path).read_text())
    points = pooled(data)
    fit = fit_precise([p for p in points if p.rounding == FIT_ROUNDING])
    (eta0, a, b, c), err = fit.coef, np.sqrt(np.diag(fit.cov))
    print(
        f"eta = eta_0 + a dx^2 + b dt^2 + c [30 per cell]: eta_0 = {eta0:.4f} +- {err[0]:.4f}"
        f" ({FIT_PER_CELL} per cell), a = {a:.3f} +- {err[1]:.3f}, b = {b:.3f} +- "
        f"{err[2]:.3f}, c = {c / eta0:+.2%} +- {err[3] / eta0:.2%}; chi2 {fit.chi2:.2f} for "
        f"{fit.dof} degrees of freedom"
    )
    print("| cell / lambda | dt / t_mf | per cell | rounding | seeds | eta_eff | vs eta_0 | fit |")
    print("|---|---|---|---|---|---|---|---|")
    for p in points:
        model = fit.predict(p.cell, p.dt, p.per_cell)
        print(
            f"| {p.cell:g} | {p.dt:g} | {p.per_cell:g} | {_rounding(p)} | {p.seeds} | "
            f"{p.eta:.4f} +- "
            f"{p.stderr:.4f} | {p.eta / eta0 - 1:+.2%} | {model / eta0 - 1:+.2%} |"
        )
    bias, bias_err = fit.bias(DEFAULT_CELL, DEFAULT_DT)
    cell, dt = cheapest(fit)
    print(
        f"defaults ({DEFAULT_CELL:g} lambda, dt {DEFAULT_DT:g}): {bias:+.2%} +- {bias_err:.2%};"
        f" cheapest at {BUDGET:.1%}: {cell:.3f} lambda, dt {dt:.3f}, "
        f"{work(DEFAULT_CELL, DEFAULT_DT, 1) / work(cell, dt, 1):.2f}x less work"
    )
    if write:
        data["combined"] = [p.__dict__ for p in points]
        data["fit"] = {
            "model": "eta_eff = eta_0 + a dx^2 + b dt^2 + c [30 per cell], weighted least "
            f"squares over the pooled settings of {FIT_ROUNDING} rounding (dx in lambda, "
            "dt in t_mf); "
            "python studies/dsmc_viscosity.py precise docs/data/viscosity_per_cell.json",
            "eta_0_10_per_cell": [eta0, err[0]],
            "a": [a, err[1]],
            "b": [b, err[2]],
            "c_30_vs_10_per_cell": [c, err[3]],
            "chi2": fit.chi2,
            "dof": fit.dof,
            "defaults": {"cell": DEFAULT_CELL, "dt": DEFAULT_DT, "bias": [bias, bias_err]},
            "cheapest_at_budget": {"budget": BUDGET, "cell": cell, "dt": dt},
        }
        atomic_write_bytes(path, json.dumps(data, indent=1).encode())
    return fit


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
    a = sub.add_parser("add", help="file one `dsmc viscosity --json` result")
    a.add_argument("path")
    a.add_argument("result")
    a.add_argument("--command", required=True, help="the command that made it")
    f = sub.add_parser("precise", help="pool and fit the precise runs")
    f.add_argument("path")
    f.add_argument("--write", action="store_true", help="store pools and fit in the file")
    args = p.parse_args(argv)
    if args.step == "compute":
        compute(args.cells, args.dts, args.seeds, args.tau, args.out)
    elif args.step == "plot":
        plot(args.path, args.png)
    elif args.step == "add":
        add(args.path, args.result, args.command)
    else:
        precise(args.path, args.write)


if __name__ == "__main__":
    main()
