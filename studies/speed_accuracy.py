"""The speed-accuracy figure of ``solve``: error against cost for every model and fidelity.

Three scenes (hard disks): the paper's default (alpha 0.95, L = 39 lambda), alpha 0.9 at
L/L_c = 1.3, and alpha 0.99 at L/L_c = 1.05.  For each model of
:data:`ns_granular.app.models.MODELS` and each fidelity it records the wall time, the claimed
error of A_n (numerical plus model, absolute) and the true error, measured against the
most accurate description available:

* the numerical part against Newton on 41 spectral points (the kinetic model's against
  itself on a finer grid; the Boltzmann equation's is checked by its tests);
* for the theories, the whole claim (their model error against Navier-Stokes) against
  the same Newton solution;
* the whole error against the DSMC where the DSMC measured the scene (the sweep's
  points of studies/fig4_7_dsmc.py, or the one-seed accurate run at the Fig. 1 box);
  elsewhere Navier-Stokes' model error is not checked.

A claim is honest when the true error does not exceed it.  The study prints the
fraction of honest claims and plots docs/figures/speed_accuracy.png.

    python studies/speed_accuracy.py compute --out docs/data/speed_accuracy.nc   # ~10 min
    python studies/speed_accuracy.py plot docs/data/speed_accuracy.nc \
        --png docs/figures/speed_accuracy.png
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from ns_granular.app.plotting import save_figure
from ns_granular.app.solve import FIDELITIES, MODELS, solve
from ns_granular.core.io import read_dataset, write_dataset
from ns_granular.core.scene import Scene
from ns_granular.kinetic.steady import KineticConfig, solve_kinetic
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

#: The figures this study writes into docs/figures (the documentation's gallery shows them).
FIGURE_FILES = ("speed_accuracy.png",)

SCENES = {
    "fig1": {"alpha": 0.95, "L": 39.0},
    "alpha0.9_R1.3": {"alpha": 0.9, "L_over_Lc": 1.3},
    "alpha0.99_R1.05": {"alpha": 0.99, "L_over_Lc": 1.05},
}
#: The DSMC's A_n where it was measured: the sweep corrected to the Boltzmann limit
#: (studies/fig4_7_dsmc.py correct) or the one-seed run at the Fig. 1 box (accurate
#: defaults).
SWEEP = Path(__file__).resolve().parents[1] / "docs" / "data" / "shear_sweep_corrected.nc"
FIG1_DSMC_A_N = (0.0677, 0.0010)
BUDGET_S = 120.0
REFERENCE_GRID = 41
#: The kinetic reference: x points, velocity points added per axis, cut-off added
#: (thermal speeds) to the default grid.
KINETIC_REFINEMENT = (21, 12, 1.5)


def _dsmc_reference(name: str, scene: Scene) -> tuple[float, float]:
    if name == "fig1":
        return FIG1_DSMC_A_N
    if SWEEP.exists():
        ds = read_dataset(SWEEP)
        a, r = scene.alpha, scene.ratio()
        if a in ds["alpha"].values and np.any(np.isclose(ds["L_over_Lc"].values, r)):
            p = ds.sel(alpha=a).sel(L_over_Lc=r, method="nearest")
            # half the corrected value's error bound: the check allows two
            return float(p["dsmc_A_n_corrected"]), 0.5 * float(p["dsmc_A_n_corrected_error"])
    return math.nan, math.nan


def _kinetic_reference(scene: Scene) -> float:
    """A_n of the default kinetic model on a grid finer in x and v, with a larger
    cut-off (:data:`KINETIC_REFINEMENT`)."""
    base = KineticConfig(scene, estimate_error=False)
    assert base.nv is not None and base.c_max is not None  # resolved by the config
    nx, more_v, more_c = KINETIC_REFINEMENT
    fine = replace(base, nx=nx, nv=base.nv + more_v, c_max=base.c_max + more_c)
    return float(solve_kinetic(fine).values["A_n"])


def compute(scenes=SCENES, models=tuple(MODELS), fidelities=FIDELITIES) -> xr.Dataset:
    rows = []
    for name, spec in scenes.items():
        scene = Scene(spec["alpha"], 2, L=spec.get("L"), L_over_Lc=spec.get("L_over_Lc"))
        ref = solve_steady(SteadyConfig(scene, grid=REFERENCE_GRID)).values["A_n"]
        kinetic_ref = _kinetic_reference(scene) if "kinetic" in models else math.nan
        dsmc, dsmc_err = _dsmc_reference(name, scene)
        for model in models:
            for fid in fidelities:
                t0 = time.perf_counter()
                try:
                    res = solve(
                        scene, model=model, fidelity=fid, budget_s=BUDGET_S, observables=("A_n",)
                    )
                except ValueError as err:
                    logging.info("%s %s %s: refused: %s", name, model, fid, str(err)[-150:])
                    continue
                wall = time.perf_counter() - t0
                v = float(res.values["A_n"])
                num, mod = res.errors["A_n"], res.model_errors["A_n"]
                theory = model in ("paper", "wnl")
                # each model's numerical error against its own equations' finer solution
                # (the Boltzmann solve's: tests/ns_granular/kinetic/test_boltzmann_steady.py)
                own = {"paper": math.nan, "wnl": math.nan, "boltzmann": math.nan, "dsmc": math.nan}
                true_num = abs(v - {**own, "kinetic": kinetic_ref}.get(model, ref))
                true_ns = abs(v - ref) if theory else math.nan
                true_total = abs(v - dsmc) if math.isfinite(dsmc) else math.nan
                rows.append(
                    {
                        "scene": name,
                        "model": model,
                        "fidelity": fid,
                        "wall_s": wall,
                        "A_n": v,
                        "numerical_error": num,
                        "model_error": mod,
                        "claimed": num + mod,
                        "true_numerical": true_num,
                        "true_vs_navier_stokes": true_ns,
                        "true_total": true_total,
                        "reference_dsmc_sem": dsmc_err,
                    }
                )
                logging.info(
                    "%s %s %s: %.3g s, A_n %.5g, claimed %.2g, true %.2g",
                    name,
                    model,
                    fid,
                    wall,
                    v,
                    num + mod,
                    true_total,
                )
    keys = list(rows[0])
    data = {k: ("run", np.array([r[k] for r in rows])) for k in keys}
    return xr.Dataset(
        data,
        attrs={
            "script": "studies/speed_accuracy.py compute",
            "reference_grid": REFERENCE_GRID,
            "budget_s": BUDGET_S,
        },
    )


def honesty(ds: xr.Dataset) -> tuple[int, int]:
    """(honest claims, checked claims): the numerical claim against Newton on the
    reference grid, a theory's whole claim against the same Newton solution, the total
    claim against the DSMC (allowing two DSMC errors)."""
    honest = checked = 0
    for i in range(ds.sizes["run"]):
        r = {k: ds[k].values[i] for k in ds.data_vars}
        if np.isfinite(r["true_numerical"]) and np.isfinite(r["numerical_error"]):
            checked += 1
            honest += bool(r["true_numerical"] <= r["numerical_error"] + 1e-13)
        true_ns = r.get("true_vs_navier_stokes", math.nan)
        if np.isfinite(true_ns) and np.isfinite(r["claimed"]):
            checked += 1
            honest += bool(true_ns <= r["claimed"] + 1e-13)
        if np.isfinite(r["true_total"]) and np.isfinite(r["claimed"]):
            checked += 1
            honest += bool(r["true_total"] <= r["claimed"] + 2 * r["reference_dsmc_sem"])
    return honest, checked


def plot(ds: xr.Dataset, png: Path) -> Path:
    fig = Figure(figsize=(9, 3.4), layout="constrained")
    # one time axis for all scenes: comparable panels, and decade ticks even where a
    # scene's times span less than a decade
    axes = fig.subplots(1, 3, sharex=True, sharey=True)
    markers = dict(zip(MODELS, "osD^v*XP", strict=True))
    for ax, name in zip(axes, SCENES, strict=True):
        sel = ds["scene"].values == name
        for model in MODELS:
            m = sel & (ds["model"].values == model)
            if not m.any():
                continue
            rel = ds["claimed"].values[m] / np.abs(ds["A_n"].values[m])
            ax.loglog(ds["wall_s"].values[m], np.maximum(rel, 1e-16), markers[model], label=model)
        ax.set_title(name, fontsize=8)
        ax.set_xlabel("wall time (s)")
    axes[0].set_ylabel("claimed relative error of $A_n$")
    axes[0].legend(fontsize=6)
    return save_figure(fig, png)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--out", type=Path, required=True)
    c.add_argument("--quick", action="store_true", help="the theories and Newton, one scene")
    pl = sub.add_parser("plot")
    pl.add_argument("data", type=Path)
    pl.add_argument("--png", type=Path, required=True)
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    if args.step == "compute":
        if args.quick:
            ds = compute({"fig1": SCENES["fig1"]}, ("paper", "wnl", "newton"))
        else:
            ds = compute()
        write_dataset(ds, args.out)
        h, n = honesty(ds)
        print(f"wrote {args.out}; honest claims: {h} of {n}")
    else:
        print(f"wrote {plot(read_dataset(args.data), args.png)}")


if __name__ == "__main__":
    main()
