"""The kinetic descriptions beside Navier-Stokes and the DSMC: Figs. 4-7 and the tables.

The Shakhov and BGK models (:mod:`ns_granular.kinetic`) and the Boltzmann equation itself
(:mod:`ns_granular.kinetic.boltzmann_steady`) at points in L/L_c at alpha 0.9, 0.95 and
0.97 (hard disks), and the Boltzmann equation at the held-out point (0.9, 1.3), each
point with its numerical error; Figs. 4-7
with the DSMC's points corrected to the Boltzmann limit
(``docs/data/shear_sweep_corrected.nc``, ``studies/fig4_7_dsmc.py correct``) and
Navier-Stokes; the table of the kinetic models against the corrected DSMC at the 15
sweep points (A_n, A_T, omega~, the cooling ratio; a_xx from
``docs/data/normal_stress_dsmc.nc``), in percent and in the DSMC's error bounds; and
``solve``'s model error of the kinetic model
(``src/ns_granular/data/kinetic_vs_dsmc.json``).

Steps (``compute`` writes one file per point and skips those that exist)::

    python studies/kinetic_vs_dsmc.py compute        # 1-3 CPU hours (1.5: 10-30 min)
    python studies/kinetic_vs_dsmc.py compute --models boltzmann   # 22 points, 30 min
    python studies/kinetic_vs_dsmc.py plot --out docs/figures     # fig4_7_kinetic.png
    python studies/kinetic_vs_dsmc.py table                       # Markdown, to stdout
    python studies/kinetic_vs_dsmc.py model-error                 # solve's data file
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from ns_granular.app.plotting import (
    LABELS,
    add_legends,
    alpha_colour,
    draw_dsmc_points,
    save_figure,
    style,
)
from ns_granular.core.io import provenance, read_dataset, write_dataset, write_json
from ns_granular.core.scene import Scene
from ns_granular.kinetic.boltzmann_steady import BoltzmannConfig, solve_boltzmann
from ns_granular.kinetic.steady import VALUE_KEYS, KineticConfig, KineticResult, solve_kinetic

#: The figures this study writes into docs/figures (the documentation's gallery shows them).
FIGURE_FILES = ("fig4_7_kinetic.png",)

logger = logging.getLogger(__name__)
ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data"
OUT_DIR = DATA / "kinetic"
SWEEP = DATA / "shear_sweep_corrected.nc"
NORMAL_STRESS = DATA / "normal_stress_dsmc.nc"
MODEL_ERROR = ROOT / "src" / "ns_granular" / "data" / "kinetic_vs_dsmc.json"
ALPHAS = (0.9, 0.95, 0.97)
MODELS = ("shakhov", "bgk", "boltzmann")
RATIOS = (1.05, 1.1, 1.15, 1.2, 1.275, 1.35, 1.5)
#: Points of one model outside the grid of ratios: the held-out check of issue 37.
EXTRA_POINTS = {"boltzmann": ((0.9, 1.3),)}
SWEEP_RATIOS = (1.05, 1.1, 1.2, 1.35, 1.5)
KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio")
LIMITS = DATA / "boltzmann_limits.json"


def point_path(model: str, alpha: float, ratio: float, out_dir: Path = OUT_DIR) -> Path:
    return out_dir / "points" / f"{model}_alpha{alpha:g}_R{ratio:g}.nc"


def compute(models=MODELS, alphas=ALPHAS, ratios=RATIOS, out_dir: Path = OUT_DIR) -> None:
    """Every (model, alpha, L/L_c) point not yet on disk, each with its numerical error.

    One file per point, written when the point is done, so that a stopped run loses at
    most the point in progress; the sweep's own ratios first, the ones between after.
    Each point starts from the theory (measured: as fast as the branch's secant
    predictor, see the validation record).
    """
    order = sorted(ratios, key=lambda R: (R not in SWEEP_RATIOS, R))
    for model in models:
        points = [(a, R) for R in order for a in alphas] + list(EXTRA_POINTS.get(model, ()))
        for alpha, R in points:
            path = point_path(model, alpha, R, out_dir)
            if path.exists():
                continue
            res = solve_point(model, alpha, R)
            logger.info("%s alpha %g L/L_c %g: %s", model, alpha, R, res.message)
            row = {k: ("L_over_Lc", [res.values[k]]) for k in VALUE_KEYS}
            row.update({f"{k}_error": ("L_over_Lc", [res.errors[k]]) for k in VALUE_KEYS})
            row["success"] = ("L_over_Lc", [int(res.success)])
            row["wall_s"] = ("L_over_Lc", [res.wall_s])
            ds = xr.Dataset(row, coords={"L_over_Lc": [R]}, attrs=res.dataset.attrs)
            write_dataset(ds.assign_attrs(alpha=alpha, kinetic_model=model), path)


def solve_point(model: str, alpha: float, ratio: float) -> KineticResult:
    """One point of ``model`` on its default grid, with its numerical error."""
    scene = Scene(alpha, 2, L_over_Lc=ratio)
    if model == "boltzmann":
        return solve_boltzmann(BoltzmannConfig(scene))
    return solve_kinetic(KineticConfig(scene, model=model))


def load(out_dir: Path = OUT_DIR) -> dict[tuple[str, float], xr.Dataset]:
    """The computed points by (model, alpha), concatenated along L/L_c."""
    out = {}
    for m in MODELS:
        for a in ALPHAS:
            files = sorted((out_dir / "points").glob(f"{m}_alpha{a:g}_R*.nc"))
            if files:
                parts = [read_dataset(f) for f in files]
                out[(m, a)] = xr.concat(parts, dim="L_over_Lc").sortby("L_over_Lc")
    return out


def dsmc_a_xx() -> dict[tuple[float, float], tuple[float, float]]:
    """The DSMC's a_xx by (alpha, L/L_c): mean over seeds and its standard error."""
    if not NORMAL_STRESS.exists():
        return {}
    ds = read_dataset(NORMAL_STRESS)
    out = {}
    for a in np.unique(ds["alpha"].values):
        for r in np.unique(ds["L_over_Lc"].values):
            m = (ds["alpha"].values == a) & (ds["L_over_Lc"].values == r)
            x = ds["a_xx"].values[m]
            if x.size:
                sem = float(np.std(x, ddof=1) / math.sqrt(x.size)) if x.size > 1 else math.nan
                out[(round(float(a), 4), round(float(r), 4))] = (float(np.mean(x)), sem)
    return out


def comparison(branches: dict, model: str) -> list[dict]:
    """Kinetic against the corrected DSMC at the sweep points: relative differences and
    differences in units of the DSMC's error bound (a_xx: of its standard error)."""
    sweep = read_dataset(SWEEP)
    axx = dsmc_a_xx()
    rows = []
    for alpha in ALPHAS:
        kin = branches.get((model, alpha))
        if kin is None or alpha not in sweep["alpha"].values:
            continue
        for R in SWEEP_RATIOS:
            if not np.any(np.isclose(kin["L_over_Lc"].values, R)):
                continue
            p = sweep.sel(alpha=alpha, L_over_Lc=R)
            k = kin.sel(L_over_Lc=R)
            row: dict = {"alpha": alpha, "L_over_Lc": R, "seeds": int(p["dsmc_A_n_count"])}
            pairs = {
                key: (float(p[f"dsmc_{key}_corrected"]), float(p[f"dsmc_{key}_corrected_error"]))
                for key in KEYS
            }
            if (round(alpha, 4), round(R, 4)) in axx:
                pairs["a_xx"] = axx[(round(alpha, 4), round(R, 4))]
            for key, (mean, error) in pairs.items():
                value = float(k[key])
                row[key] = {
                    "kinetic": value,
                    "kinetic_error": float(k[f"{key}_error"]),
                    "dsmc": mean,
                    "dsmc_error": error,
                    "percent": 100 * (value / mean - 1),
                    "in_errors": (value - mean) / error if error > 0 else math.nan,
                }
            rows.append(row)
    return rows


def table(branches: dict) -> list[str]:
    """Markdown: each model against the DSMC, in percent and in the DSMC's errors."""
    lines = []
    for model in MODELS:
        rows = comparison(branches, model)
        if not rows:
            continue
        lines += [
            f"\n{model} against the DSMC at the Boltzmann limit (kinetic / DSMC - 1 in "
            "percent; in the DSMC's error bounds; a_xx: production DSMC, in its standard "
            "errors)\n",
            "| alpha | L/L_c | " + " | ".join(KEYS) + " | a_xx |",
            "|---|---|" + "---|" * (len(KEYS) + 1),
        ]
        for r in rows:
            cells = []
            for key in (*KEYS, "a_xx"):
                c = r.get(key)
                cells.append("" if c is None else f"{c['percent']:+.1f}% ({c['in_errors']:+.1f})")
            lines.append(f"| {r['alpha']:g} | {r['L_over_Lc']:g} | " + " | ".join(cells) + " |")
    return lines


def boltzmann_limits() -> dict[tuple[float, float], dict[str, dict[str, float]]]:
    """The DSMC's Boltzmann-limit values where its design is complete, from
    :data:`LIMITS` (``studies/dsmc_boltzmann_limit.py limits``): {(alpha, L/L_c): {key:
    fit}}, each fit's ``error`` the one that covers the check setting where it ran; empty
    without the file."""
    if not LIMITS.exists():
        return {}
    points = json.loads(LIMITS.read_text())["points"]
    out = {}
    for p in points:
        fits = {k: dict(p[k]) for k in (*KEYS, "a_xx")}
        for f in fits.values():  # the error that covers the check, where one ran
            f["error"] = f.get("checked_error", f["limit_error"])
        out[(p["alpha"], p["L_over_Lc"])] = fits
    return out


def limit_table(branches: dict) -> list[str]:
    """Markdown: each model against the DSMC's Boltzmann limits (percent; sigma of the
    limit's total error)."""
    limits = boltzmann_limits()
    lines = [
        "\nagainst the DSMC's Boltzmann limits (kinetic / limit - 1; in the limit's errors)\n",
        "| model | alpha | L/L_c | " + " | ".join((*KEYS, "a_xx")) + " |",
        "|---|---|---|" + "---|" * (len(KEYS) + 1),
    ]
    for model in MODELS:
        for (alpha, ratio), fits in sorted(limits.items()):
            kin = branches.get((model, alpha))
            if kin is None or not np.any(np.isclose(kin["L_over_Lc"].values, ratio)):
                continue
            k = kin.sel(L_over_Lc=ratio)
            cells = []
            for key in (*KEYS, "a_xx"):
                f, v = fits[key], float(k[key])
                pct = 100 * (v / f["limit"] - 1)
                cells.append(f"{pct:+.1f}% ({(v - f['limit']) / f['error']:+.1f})")
            lines.append(f"| {model} | {alpha:g} | {ratio:g} | " + " | ".join(cells) + " |")
    return lines


def model_error(branches: dict, out: Path = MODEL_ERROR, model: str = "shakhov") -> dict:
    """``solve``'s model error of the kinetic model: |kinetic/DSMC - 1| + the corrected
    DSMC's relative error bound, per sweep point; for a_xx, whose DSMC bias is not
    bounded, |kinetic/limit - 1| + 2 error/|limit| where the Boltzmann limit is known."""
    limits = boltzmann_limits()
    points = []
    for r in comparison(branches, model):
        rel = {
            key: abs(r[key]["percent"]) / 100 + r[key]["dsmc_error"] / abs(r[key]["dsmc"])
            for key in KEYS
        }
        diff = {key: r[key]["percent"] / 100 for key in KEYS}
        fits = limits.get((r["alpha"], r["L_over_Lc"]))
        if fits is not None:
            # a_xx has no bias bound at the production setting: only its limit bounds it
            f = fits["a_xx"]
            value = float(branches[(model, r["alpha"])]["a_xx"].sel(L_over_Lc=r["L_over_Lc"]))
            diff["a_xx"] = value / f["limit"] - 1
            rel["a_xx"] = abs(diff["a_xx"]) + 2 * f["error"] / abs(f["limit"])
        points.append(
            {
                "alpha": r["alpha"],
                "dim": 2,
                "L_over_Lc": r["L_over_Lc"],
                "L_over_Lc_tolerance": 0.005,
                "relative_error": rel,
                "relative_difference": diff,
                "seeds": r["seeds"],
                "source": "studies/kinetic_vs_dsmc.py model-error",
            }
        )
    payload = {
        "description": (
            f"Model error of the kinetic model ({model}, default grid) against the DSMC "
            "free shear state of the sweep (cells lambda/4, dt 0.1, 10 per cell) corrected "
            "to its Boltzmann limit (studies/fig4_7_dsmc.py correct): relative_error = "
            "|kinetic/DSMC - 1| + the DSMC's relative error bound; a_xx, where the DSMC's "
            "Boltzmann limit is known: "
            "|kinetic/limit - 1| + 2 error/|limit| (the limit's error covering its check "
            "setting where it ran); relative_difference = "
            "kinetic/DSMC - 1 (a_xx: kinetic/limit - 1)."
        ),
        **provenance("python studies/kinetic_vs_dsmc.py model-error"),
        "points": points,
    }
    write_json(out, payload)
    return payload


def plot(branches: dict, out: Path) -> Path:
    """Figs. 4-7 with the kinetic models' branches, Navier-Stokes, the DSMC's points and
    its Boltzmann limits (stars), in the project's styles (ns_granular.app.plotting)."""
    sweep = read_dataset(SWEEP)
    fig = Figure(figsize=(9, 7), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True).ravel()
    limits = boltzmann_limits()
    for ax, key in zip(axes, KEYS, strict=True):
        labelled = False
        for alpha in ALPHAS:
            colour = alpha_colour(alpha)
            for model in MODELS:
                b = branches.get((model, alpha))
                if b is not None:
                    ax.plot(b["L_over_Lc"], b[key], **style(model, alpha))
            if alpha in sweep["alpha"].values:
                s = sweep.sel(alpha=alpha)
                ax.plot(s["L_over_Lc"], s[f"newton_{key}"], **style("navier_stokes", alpha))
                draw_dsmc_points(ax, s, key, alpha, ms=4)
            for (a, ratio), fits in limits.items():
                if a == alpha:
                    f = fits[key]
                    ax.errorbar(
                        ratio, f["limit"], yerr=f["error"], marker="*", ms=10,
                        color=colour, mec="k", ls="none", zorder=5,
                        label="DSMC, Boltzmann limit" if not labelled else None,
                    )  # fmt: skip
                    labelled = True
        ax.set_ylabel(LABELS[key])
        ax.grid(alpha=0.3)
    for ax in axes[2:]:
        ax.set_xlabel(LABELS["L_over_Lc"])
    add_legends(axes[0], ALPHAS, ("dsmc", "navier_stokes", *MODELS), loc="upper left")
    fig.suptitle("Hard disks; stars: the DSMC's Boltzmann limits", fontsize=9)
    return save_figure(fig, out / "fig4_7_kinetic.png")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute", help="the points not yet computed")
    c.add_argument("--out-dir", type=Path, default=OUT_DIR, help="where the points go")
    c.add_argument("--alpha", type=float, nargs="+", default=list(ALPHAS), help="alphas")
    c.add_argument("--models", nargs="+", default=list(MODELS), help="kinetic models")
    c.add_argument("--ratios", type=float, nargs="+", default=list(RATIOS), help="L/L_c")
    pl = sub.add_parser("plot", help="Figs. 4-7 with the kinetic branches")
    pl.add_argument("--out", type=Path, default=ROOT / "docs" / "figures", help="folder")
    tb = sub.add_parser("table", help="the 15-point table, Markdown")
    me = sub.add_parser("model-error", help="write solve's kinetic-vs-DSMC data")
    me.add_argument("--out", type=Path, default=MODEL_ERROR, help="the JSON file")
    for q in (pl, tb, me):
        q.add_argument("--data", type=Path, default=OUT_DIR, help="the points' folder")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    if args.step == "compute":
        compute(args.models, args.alpha, args.ratios, args.out_dir)
    elif args.step == "plot":
        logger.info("wrote %s", plot(load(args.data), args.out))
    elif args.step == "table":
        branches = load(args.data)
        print("\n".join([*table(branches), *limit_table(branches)]))
    else:
        payload = model_error(load(args.data), args.out)
        logger.info("wrote %d points to %s", len(payload["points"]), args.out)


if __name__ == "__main__":
    main()
