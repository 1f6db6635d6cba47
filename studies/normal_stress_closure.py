"""Beyond Navier-Stokes: the normal-stress closure against the DSMC.

Three evaluations of the closures of :mod:`ns_granular.navier_stokes.closures` (``maxwell``: the
shear term; ``burnett``: plus the thermal Burnett terms, Maxwell-molecule coefficients):

* ``branch``: the first-order corrected branch (Newton, spectral, 21 points) for
  alpha = 0.97, 0.95, 0.9 and L/L_c from 1.02 to 1.6: A_n, A_T, omega~, cooling and
  energy ratios, a_xx, and the pressure-only A_T (Navier-Stokes n and u kept, T from
  the uniform P_xx);
* ``dsmc``: the constitutive test.  On each DSMC run's own mean profiles (n, T, u,
  from docs/data/shear_sweep/members), the closure predicts T_xx/T; its 2 k_m amplitude
  a_xx is compared with the measured one, and with the DSMC's A_T - A_n (which its
  momentum balance makes equal to -a_xx to first order);
* ``plot`` and ``table``: docs/figures/normal_stress_*.png (with the Shakhov kinetic
  model's points of ``studies/kinetic_vs_dsmc.py`` where they exist) and the tables.

Commands (seconds each)::

    python studies/normal_stress_closure.py branch
    python studies/normal_stress_closure.py dsmc
    python studies/normal_stress_closure.py plot
    python studies/normal_stress_closure.py table
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from ns_granular.app.plotting import LABELS, add_legends, draw_dsmc_points, save_figure, style
from ns_granular.core.io import read_dataset, write_dataset
from ns_granular.core.scene import Scene
from ns_granular.core.transport import eta_star
from ns_granular.core.units import l_per_lambda
from ns_granular.navier_stokes.closures import get_rheology
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

#: The figures this study writes into docs/figures (the documentation's gallery shows them).
FIGURE_FILES = (
    "normal_stress_A_n.png",
    "normal_stress_A_T.png",
    "normal_stress_omega_tilde.png",
    "normal_stress_cooling_ratio.png",
    "normal_stress_energy_ratio.png",
)

DATA = Path(__file__).resolve().parents[1] / "docs" / "data"
BRANCH = DATA / "normal_stress_branch.nc"
DSMC_OUT = DATA / "normal_stress_dsmc.nc"
MEMBERS = DATA / "shear_sweep" / "members"
ALPHAS = (0.97, 0.95, 0.9)
#: The DSMC points of studies/fig4_7_dsmc.py are on the grid, so the tables need no
#: interpolation.
RATIOS = tuple(sorted({*np.round(np.linspace(1.02, 1.6, 30), 4), 1.05, 1.1, 1.2, 1.35, 1.5}))
RHEOLOGIES = ("newtonian", "maxwell", "burnett")
KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio", "a_xx", "A_T_pressure_only")
#: Fourier modes kept when differentiating the DSMC's mean profiles (n and T carry
#: even harmonics, u odd ones; higher ones are below the noise).
PROFILE_MODES = 4


def branch(alphas=ALPHAS, ratios=RATIOS, dim: int = 2) -> xr.Dataset:
    shape = (len(RHEOLOGIES), len(alphas), len(ratios))
    data = {k: np.full(shape, np.nan) for k in KEYS}
    for i, rh in enumerate(RHEOLOGIES):
        for j, a in enumerate(alphas):
            for k, r in enumerate(ratios):
                try:
                    res = solve_steady(
                        SteadyConfig(
                            Scene(a, dim, L_over_Lc=float(r)), rheology=rh, error_estimate=False
                        )
                    )
                except ValueError as err:
                    logging.warning("alpha %g L/L_c %g %s: %s", a, r, rh, err)
                    continue
                if not res.success:
                    logging.warning("alpha %g L/L_c %g %s: %s", a, r, rh, res.message)
                    continue
                vals = dict(res.values)  # Navier-Stokes: no normal-stress difference
                vals.setdefault("a_xx", 0.0)
                vals.setdefault("A_T_pressure_only", vals["A_T"])
                for key in KEYS:
                    data[key][i, j, k] = vals[key]
    ds = xr.Dataset(
        {k: (("rheology", "alpha", "L_over_Lc"), v) for k, v in data.items()},
        coords={"rheology": list(RHEOLOGIES), "alpha": list(alphas), "L_over_Lc": list(ratios)},
        attrs={
            "script": "studies/normal_stress_closure.py branch",
            "dim": dim,
            "model": "1D Navier-Stokes, Newton, spectral 21 points, closure to first order",
        },
    )
    return ds


def _smooth(profile: np.ndarray, modes: int) -> np.ndarray:
    c = np.fft.rfft(profile)
    c[modes + 1 :] = 0
    return np.fft.irfft(c, profile.size)


def _derivative(profile: np.ndarray, length: float, order: int = 1) -> np.ndarray:
    c = np.fft.rfft(profile)
    k = 2 * math.pi * np.fft.rfftfreq(profile.size, length / profile.size)
    return np.fft.irfft(c * (1j * k) ** order, profile.size)


def closure_on_profiles(attrs: dict, ds: xr.Dataset) -> dict[str, float]:
    """a_xx predicted by each closure on one DSMC run's own mean aligned profiles."""
    alpha, dim, L = float(attrs["alpha"]), int(attrs["dim"]), float(attrs["L"])
    lx = L * l_per_lambda(dim)
    slabs = ds["x_slab"].size
    x = (np.arange(slabs) + 0.5) * lx / slabs
    prof = {k: _smooth(ds[f"profile_{k}"].values, PROFILE_MODES) for k in ("n", "T", "u")}
    n, T = prof["n"], prof["T"]
    profiles = {
        "n": n,
        "T": T,
        "dudx": _derivative(prof["u"], lx),
        "dTdx": _derivative(T, lx),
        "d2Tdx2": _derivative(T, lx, 2),
    }
    cos2 = np.cos(4 * math.pi * x / lx)  # the profiles are aligned: u ~ sin(k_m x)
    out = {}
    es = float(eta_star(alpha, dim))
    for name in ("maxwell", "burnett"):
        txx, _ = get_rheology(name).normal_stresses(profiles, es, dim)
        out[f"a_xx_{name}"] = 2 * float(np.mean((txx - 1) * cos2))
    measured = ds["profile_Txx_over_T"].values
    out["a_xx_profile"] = 2 * float(np.mean((measured - 1) * cos2))
    return out


def dsmc(members: Path = MEMBERS) -> xr.Dataset:
    rows = []
    for path in sorted(members.glob("dsmc_*.nc")):
        ds = read_dataset(path)
        a = ds.attrs
        if not int(a.get("success", 0)):
            continue
        row = {
            k: float(a[k]) for k in ("alpha", "L_over_Lc", "A_n", "A_T", "a_xx", "A_T_minus_A_n")
        }
        row.update(
            {
                f"{k}_stderr": float(a[f"{k}_stderr"])
                for k in ("A_n", "A_T", "a_xx", "A_T_minus_A_n")
            }
        )
        row["seed"] = int(a["seed"])
        row.update(closure_on_profiles(a, ds))
        rows.append(row)
    if not rows:
        msg = f"no DSMC members in {members}; run studies/fig4_7_dsmc.py compute first"
        raise SystemExit(msg)
    keys = list(rows[0])
    return xr.Dataset(
        {k: ("run", np.array([r[k] for r in rows])) for k in keys},
        attrs={"script": "studies/normal_stress_closure.py dsmc"},
    )


def table(branch_ds: xr.Dataset, dsmc_ds: xr.Dataset) -> list[str]:
    """Per DSMC point (seeds combined): the DSMC's A_T - A_n and -a_xx, and what each
    closure gives, on the NS state (pressure-only) and on the DSMC profiles."""
    from dsmc.statistics import ensemble_estimate

    lines = [
        "| alpha | L/L_c | DSMC A_T - A_n | DSMC -a_xx | maxwell on DSMC profiles "
        "| burnett on DSMC profiles | NS A_T - A_n | pressure-only maxwell / burnett "
        "| consistent maxwell A_n / A_T | DSMC A_n / A_T |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    pts = sorted(
        {
            (float(a), float(r))
            for a, r in zip(dsmc_ds["alpha"].values, dsmc_ds["L_over_Lc"].values, strict=True)
        }
    )
    for a, r in pts:
        sel = (dsmc_ds["alpha"].values == a) & (dsmc_ds["L_over_Lc"].values == r)

        def ens(key: str, sel=sel) -> tuple[float, float]:
            return ensemble_estimate(dsmc_ds[key].values[sel], dsmc_ds[f"{key}_stderr"].values[sel])

        gap, gap_e = ens("A_T_minus_A_n")
        axx, axx_e = ens("a_xx")
        an, _an_e = ens("A_n")
        at, _at_e = ens("A_T")
        pm = float(np.mean(dsmc_ds["a_xx_maxwell"].values[sel]))
        pb = float(np.mean(dsmc_ds["a_xx_burnett"].values[sel]))
        on_grid = a in branch_ds["alpha"].values and r in branch_ds["L_over_Lc"].values
        b = branch_ds.sel(alpha=a, L_over_Lc=r) if on_grid else None
        if b is None:
            ns_cells = " | | "
        else:
            nsb = b.sel(rheology="newtonian")
            po_m = float(b.sel(rheology="maxwell")["A_T_pressure_only"] - nsb["A_n"])
            po_b = float(b.sel(rheology="burnett")["A_T_pressure_only"] - nsb["A_n"])
            cm = b.sel(rheology="maxwell")
            ns_cells = (
                f" {float(nsb['A_T'] - nsb['A_n']):+.4f} | {po_m:.4f} ({po_m / gap:.0%}) / "
                f"{po_b:.4f} ({po_b / gap:.0%}) | {float(cm['A_n']):.4f} / {float(cm['A_T']):.4f} |"
            )
        lines.append(
            f"| {a:g} | {r:g} | {gap:.4f} +- {gap_e:.4f} | {-axx:.4f} +- {axx_e:.4f} | "
            f"{-pm:.4f} ({pm / axx:.0%}) | {-pb:.4f} ({pb / axx:.0%}) |{ns_cells}"
            f" {an:.4f} / {at:.4f} |"
        )
    return lines


def kinetic_points(directory: Path, model: str = "shakhov") -> dict[float, xr.Dataset]:
    """The kinetic model's points of ``studies/kinetic_vs_dsmc.py`` by alpha (none if
    the study has not run)."""
    out = {}
    for a in ALPHAS:
        files = sorted((directory / "points").glob(f"{model}_alpha{a:g}_R*.nc"))
        if files:
            parts = [read_dataset(f) for f in files]
            out[a] = xr.concat(parts, dim="L_over_Lc").sortby("L_over_Lc")
    return out


def plot(
    branch_ds: xr.Dataset, dsmc_path: Path, out: Path, kinetic_dir: Path | None = None
) -> list[Path]:
    sweep = read_dataset(dsmc_path) if dsmc_path.exists() else None
    kinetic = kinetic_points(kinetic_dir) if kinetic_dir is not None else {}
    paths = []
    # the closures' styles, as in every figure (ns_granular.app.plotting.STYLES)
    described = {"newtonian": "navier_stokes", "maxwell": "maxwell", "burnett": "burnett"}
    alphas = branch_ds["alpha"].values
    for key in ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio"):
        fig = Figure(figsize=(5.5, 4), layout="constrained")
        ax = fig.subplots()
        drawn = [described[rh] for rh in RHEOLOGIES]
        for a in alphas:
            for rh in RHEOLOGIES:
                p = branch_ds.sel(rheology=rh, alpha=a)
                ax.plot(p["L_over_Lc"], p[key], **style(described[rh], a))
            if key == "A_T":
                p = branch_ds.sel(rheology="maxwell", alpha=a)
                ax.plot(p["L_over_Lc"], p["A_T_pressure_only"], **style("maxwell_pressure_only", a))
            k = kinetic.get(round(float(a), 4))
            if k is not None:
                ax.plot(k["L_over_Lc"], k[key], **style("shakhov", a))
            if sweep is not None and a in sweep["alpha"].values:
                draw_dsmc_points(ax, sweep.sel(alpha=a), key, a, ms=4)
        if key == "A_T":
            drawn.append("maxwell_pressure_only")
        if kinetic:
            drawn.append("shakhov")
        if sweep is not None:
            drawn.append("dsmc")
        ax.set_xlabel(LABELS["L_over_Lc"])
        ax.set_ylabel(LABELS[key])
        ax.grid(alpha=0.3)
        add_legends(ax, alphas, drawn, loc="upper left")
        paths.append(save_figure(fig, out / f"normal_stress_{key}.png"))
    return paths


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="step", required=True)
    b = sub.add_parser("branch")
    b.add_argument("--out", type=Path, default=BRANCH)
    b.add_argument("--quick", action="store_true", help="one alpha, three L/L_c")
    d = sub.add_parser("dsmc")
    d.add_argument("--members", type=Path, default=MEMBERS)
    d.add_argument("--out", type=Path, default=DSMC_OUT)
    pl = sub.add_parser("plot")
    pl.add_argument("--branch", type=Path, default=BRANCH)
    pl.add_argument("--sweep", type=Path, default=DATA / "shear_sweep.nc")
    pl.add_argument("--out", type=Path, default=Path("docs/figures"))
    pl.add_argument(
        "--kinetic", type=Path, default=DATA / "kinetic", help="kinetic points (if computed)"
    )
    t = sub.add_parser("table")
    t.add_argument("--branch", type=Path, default=BRANCH)
    t.add_argument("--dsmc", type=Path, default=DSMC_OUT)
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    if args.step == "branch":
        ds = branch((0.7,), (1.3, 1.4)) if args.quick else branch()
        write_dataset(ds, args.out)
        print(f"wrote {args.out}")
    elif args.step == "dsmc":
        write_dataset(dsmc(args.members), args.out)
        print(f"wrote {args.out}")
    elif args.step == "plot":
        for path in plot(read_dataset(args.branch), args.sweep, args.out, args.kinetic):
            print(f"wrote {path}")
    else:
        print("\n".join(table(read_dataset(args.branch), read_dataset(args.dsmc))))


if __name__ == "__main__":
    main()
