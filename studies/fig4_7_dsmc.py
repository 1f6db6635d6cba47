"""Figs. 4-7 with DSMC points: A_n, A_T, omega~ and the cooling ratio against L/L_c.

The DSMC free shear state (:mod:`dsmc.shear`, the theory start, cells lambda/4,
dt 0.1 mean free times, 10 particles per cell, 4 seeds per point) for alpha = 0.9,
0.95 and 0.97, hard disks, corrected to the Boltzmann limit (``correct``), beside
1D Navier-Stokes (Newton), the paper's theory and the weakly nonlinear theory.

Steps (each resumable; ``compute`` skips finished members and resumes started ones):

    python studies/fig4_7_dsmc.py compute --alpha 0.9 0.95 0.97 --seeds 4   # ~7 CPU hours
    python studies/fig4_7_dsmc.py merge                                     # seconds
    python studies/fig4_7_dsmc.py correct     # to the Boltzmann limit (~10 s)
    python studies/fig4_7_dsmc.py plot --out docs/figures                   # seconds
    python studies/fig4_7_dsmc.py table                                     # the README table
    python studies/fig4_7_dsmc.py lc                                        # effective L_c
    python studies/fig4_7_dsmc.py model-error       # src/ns_granular/data/ns_vs_dsmc.json
    python studies/fig4_7_dsmc.py calibrate         # src/ns_granular/data/dsmc_shear.json
    python studies/fig4_7_dsmc.py speed             # its speeds only, re-measured (~1.5 min)

Data: ``docs/data/shear_sweep/members/*.nc`` (one small file per DSMC run, committed),
merged into ``docs/data/shear_sweep.nc`` and corrected to the Boltzmann limit of
``docs/data/boltzmann_limits.json`` (``studies/dsmc_boltzmann_limit.py limits``) in
``docs/data/shear_sweep_corrected.nc``, which ``plot``, ``table``, ``lc``,
``model-error`` and ``calibrate`` read; checkpoints of unfinished runs lie in
``docs/data/shear_sweep/checkpoints`` (not committed).  Runtime per member on one
core of the development machine: 1-6 minutes at alpha 0.9, 4-20 at 0.95.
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

from ns_granular.app.plotting import LABELS, add_legends, draw_dsmc_points, save_figure, style
from ns_granular.app.sweep import SweepConfig, merge, run_sweep
from ns_granular.core.io import provenance, read_dataset, write_dataset, write_json

#: The figures this study writes into docs/figures (the documentation's gallery shows them).
FIGURE_FILES = (
    "fig4_7_panels.png",
    "fig4_A_n.png",
    "fig5_A_T.png",
    "fig6_omega.png",
    "fig7_cooling.png",
)

logger = logging.getLogger(__name__)
DATA = Path(__file__).resolve().parents[1] / "docs" / "data"
SWEEP_DIR = DATA / "shear_sweep"
MERGED = DATA / "shear_sweep.nc"
RATIOS = (1.05, 1.1, 1.2, 1.35, 1.5)
ALPHAS = (0.9, 0.95)
SEEDS = 2
#: (DSMC key, figure, axis label) of Figs. 4-7.
FIGURES = (
    ("A_n", "fig4_A_n", "Fig. 4"),
    ("A_T", "fig5_A_T", "Fig. 5"),
    ("omega_tilde", "fig6_omega", "Fig. 6"),
    ("cooling_ratio", "fig7_cooling", "Fig. 7"),
)
#: The descriptions drawn, by their style in every figure (ns_granular.app.plotting).
DESCRIPTIONS_DRAWN = ("dsmc", "navier_stokes", "paper", "wnl")
KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio")


#: ``--quick``: a cheap box (alpha 0.7, L_c about 15 lambda), coarse cells, short runs.
QUICK = {"cell_size": 0.5, "window": 60.0, "settle": 10.0}


def sweep_config(model: str, alphas, ratios, seeds: int = SEEDS, **options) -> SweepConfig:
    return SweepConfig(model, tuple(alphas), tuple(ratios), seeds=seeds, **options)


def compute(
    alphas, ratios, seeds: int, workers: int, scheduler: str, directory: Path, **options
) -> None:
    config = sweep_config("dsmc", alphas, ratios, seeds, **options)
    run_sweep(config, directory, scheduler=scheduler, workers=workers, progress=True)


def merge_all(directory: Path, out: Path) -> xr.Dataset:
    """The DSMC members and the three Navier-Stokes/theory models at the same points."""
    dsmc = merge(directory)
    alphas, ratios = dsmc["alpha"].values, dsmc["L_over_Lc"].values
    parts = [
        dsmc[[f"{k}_{s}" for k in KEYS for s in ("mean", "sem", "count")]].rename(
            {f"{k}_{s}": f"dsmc_{k}_{s}" for k in KEYS for s in ("mean", "sem", "count")}
        )
    ]
    for model in ("newton", "paper", "wnl"):
        ds = run_sweep(sweep_config(model, alphas, ratios), directory / model, scheduler="serial")
        parts.append(
            ds[[f"{k}_mean" for k in KEYS]].rename({f"{k}_mean": f"{model}_{k}" for k in KEYS})
        )
    out_ds = xr.merge(parts)
    out_ds.attrs.update(dsmc.attrs)
    out_ds.attrs["script"] = "studies/fig4_7_dsmc.py merge"
    write_dataset(out_ds, out)
    return out_ds


#: Points with L/L_c up to this enter the omega~^2 fit of the effective L_c (the
#: weakly nonlinear range, where omega~^2 is linear in (L/L_c)^2).
LC_FIT_MAX = 1.21


def effective_lc(ds: xr.Dataset, fit_max: float = LC_FIT_MAX) -> list[str]:
    """The corrected DSMC's effective L_c from omega~^2 = s ((L/L_c)^2 - R_c^2) near
    threshold (weighted by half the error bounds, about one standard error), and
    Navier-Stokes at the shifted L/L_c against the corrected DSMC."""
    from ns_granular.core.scene import Scene
    from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

    _require_corrected(ds)
    obs = ("A_n", "omega_tilde", "cooling_ratio")
    lines = [
        "| alpha | L_c,eff / L_c (omega~^2 fit) | omega~^2 slope DSMC / NS | L/L_c | "
        + " | ".join(f"{k}: DSMC - NS (at L/L_c,eff)" for k in obs)
        + " |",
        "|---|---|---|---|" + "---|" * len(obs),
    ]
    for a in ds["alpha"].values:
        p = ds.sel(alpha=a)
        R = p["L_over_Lc"].values
        w = p["dsmc_omega_tilde_corrected"].values
        w2, e2 = w**2, w * p["dsmc_omega_tilde_corrected_error"].values
        keep = np.isfinite(w2) & (R <= fit_max)
        if keep.sum() < 2:
            continue
        X = np.stack([R[keep] ** 2, np.ones(keep.sum())], axis=1)
        W = 1 / e2[keep] ** 2
        cov = np.linalg.inv(X.T @ (X * W[:, None]))
        slope, icpt = cov @ (X.T @ (W * w2[keep]))
        rc2 = -icpt / slope
        # error of rc2 = -b/a by propagation
        g = np.array([icpt / slope**2, -1 / slope])
        rc = math.sqrt(rc2)
        rc_err = math.sqrt(g @ cov @ g) / (2 * rc)
        ns_at = {
            float(r): solve_steady(SteadyConfig(Scene(float(a), 2, L_over_Lc=float(r)))).values
            for r in R[np.isfinite(w2)]
        }
        ns_w2 = [ns_at[float(r)]["omega_tilde"] ** 2 for r in R[keep]]
        ns_slope = float(np.polyfit(R[keep] ** 2, ns_w2, 1)[0])
        for r in R[np.isfinite(w2)]:
            ns = ns_at[float(r)]
            shifted = solve_steady(SteadyConfig(Scene(float(a), 2, L_over_Lc=float(r / rc))))
            cells = []
            for k in obs:
                d = float(p.sel(L_over_Lc=r)[f"dsmc_{k}_corrected"])
                cells.append(
                    f"{100 * (d / ns[k] - 1):+.1f}% ({100 * (d / shifted.values[k] - 1):+.1f}%)"
                )
            lines.append(
                f"| {a:g} | {rc:.4f} +- {rc_err:.4f} | {slope / ns_slope:.3f} | {r:g} | "
                + " | ".join(cells)
                + " |"
            )
    return lines


#: DSMC discretisation bias assumed (relative, per observable) where the convergence
#: study (studies/dsmc_shear_convergence.py) has not run.
DEFAULT_BIAS = {
    "A_n": 0.03,
    "A_T": 0.03,
    "omega_tilde": 0.015,
    "cooling_ratio": 0.01,
    "energy_ratio": 0.01,
}
CONVERGENCE_DIR = DATA / "shear_convergence"
#: Convergence variants of studies/dsmc_shear_convergence.py and the factor that turns
#: a variant's difference from production into the production setting's whole bias:
#: cells and time step extrapolated in their squares, particles per cell in 1/N.
VARIANT_FACTORS = {
    "cells_0.167": 0.25**2 / (0.25**2 - (1 / 6) ** 2),
    "dt_0.05": 0.1**2 / (0.1**2 - 0.05**2),
    "per_cell_20": 2.0,
}


def measured_bias(production: Path = SWEEP_DIR, root: Path = CONVERGENCE_DIR) -> dict | None:
    """The production setting's relative bias bound per observable from the convergence
    runs, at the (alpha, L/L_c) point(s) they share with production.

    To leading order the discretisation errors of the cells, the time step and the
    particles per cell add: each variant's signed difference from production, times its
    extrapolation factor, is that parameter's part of the bias.  The bound is
    ``|sum of the parts| + 2 sqrt(sum of their variances)``, the largest over the points.
    None when no variant has run.
    """
    base = merge(production)
    parts: dict[tuple[float, float], dict[str, list[tuple[float, float]]]] = {}
    for name, factor in VARIANT_FACTORS.items():
        try:
            var = merge(root / name)
        except ValueError:  # not run yet
            continue
        for a in var["alpha"].values:
            for r in var["L_over_Lc"].values:
                if a not in base["alpha"].values or r not in base["L_over_Lc"].values:
                    continue
                b, v = base.sel(alpha=a, L_over_Lc=r), var.sel(alpha=a, L_over_Lc=r)
                point = parts.setdefault((float(a), float(r)), {k: [] for k in KEYS})
                for k in KEYS:
                    bm, be = float(b[f"{k}_mean"]), float(b[f"{k}_sem"])
                    vm, ve = float(v[f"{k}_mean"]), float(v[f"{k}_sem"])
                    if np.isfinite(bm) and np.isfinite(vm):
                        rel, err = (vm - bm) / abs(bm), math.hypot(be, ve) / abs(bm)
                        point[k].append((factor * rel, factor * err))
    if not parts:
        return None
    bias = dict.fromkeys(KEYS, 0.0)
    for point in parts.values():
        for k, terms in point.items():
            total = abs(sum(t for t, _ in terms))
            spread = 2 * math.sqrt(sum(e * e for _, e in terms))
            bias[k] = max(bias[k], total + spread)
    return bias


LIMITS = DATA / "boltzmann_limits.json"
CORRECTED = DATA / "shear_sweep_corrected.nc"
#: Observables with a Boltzmann limit (the energy ratio has none: it keeps the bound).
LIMIT_KEYS = KEYS[:4]
#: Relative step in L/L_c of the central difference of d ln Q / d ln(L/L_c) along NS.
LOG_SLOPE_STEP = 0.01


def ns_log_slopes(alpha: float, ratio: float) -> dict[str, float]:
    """d ln Q / d ln(L/L_c) of Navier-Stokes (Newton) at one point, per observable."""
    from ns_granular.core.scene import Scene
    from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

    lo, hi = (
        solve_steady(
            SteadyConfig(Scene(alpha, 2, L_over_Lc=ratio * (1 + h)), error_estimate=False)
        ).values
        for h in (-LOG_SLOPE_STEP, LOG_SLOPE_STEP)
    )
    step = math.log((1 + LOG_SLOPE_STEP) / (1 - LOG_SLOPE_STEP))
    return {k: math.log(hi[k] / lo[k]) / step for k in LIMIT_KEYS}


#: The observable whose biases measure the L_c shift (the largest d ln Q / d ln R).
SHIFT_KEY = "A_n"


def _measured_biases(limits: list[dict], slopes: dict, key: str) -> list[tuple]:
    """(alpha, L/L_c, b, error, w) of each Boltzmann-limit point for ``key``.

    ``b = Q_prod / Q_0 - 1`` is the production setting's bias from the limit fit; its
    error is scaled by the factor by which the check setting found the fit's error too
    small (the largest ``checked_error / limit_error``, at least one)."""
    ratios = [p[key]["checked_error"] / p[key]["limit_error"] for p in limits if "check" in p]
    inflation = max([1.0, *ratios])
    return [
        (
            float(p["alpha"]),
            float(p["L_over_Lc"]),
            p[key]["production_bias"] / p[key]["limit"],
            inflation * p[key]["production_bias_error"] / abs(p[key]["limit"]),
            slopes[(p["alpha"], p["L_over_Lc"])][key],
        )
        for p in limits
    ]


def _group_means(rows: list[tuple]) -> dict[float, tuple[float, float, float]]:
    """Per alpha, the weighted means of b and w and the variance of the mean of b."""
    out = {}
    for a in sorted({r[0] for r in rows}):
        b, e, w = (np.array([r[i] for r in rows if r[0] == a]) for i in (2, 3, 4))
        weight = 1 / e**2
        out[a] = (
            float(np.sum(weight * b) / weight.sum()),
            float(np.sum(weight * w) / weight.sum()),
            float(1 / weight.sum()),
        )
    return out


def lc_shift(limits: list[dict], slopes: dict) -> tuple[float, float]:
    r"""The slope :math:`\sigma` of the production bias against
    :math:`w = \partial \ln Q / \partial \ln R` and its variance, from
    :data:`SHIFT_KEY`'s biases (one :math:`m` per alpha, one :math:`\sigma` for all, by
    weighted least squares).  :math:`-\sigma` is the production setting's relative
    shift of :math:`L_c`.  Raises ValueError where no alpha has two L/L_c."""
    rows = _measured_biases(limits, slopes, SHIFT_KEY)
    means = _group_means(rows)
    num = den = 0.0
    for a, _, b, e, w in rows:
        b_mean, w_mean, _ = means[a]
        num += (w - w_mean) * (b - b_mean) / e**2
        den += (w - w_mean) ** 2 / e**2
    if den == 0:
        msg = "the Boltzmann-limit points have one L/L_c per alpha: the L_c shift is unknown"
        raise ValueError(msg)
    return num / den, 1 / den


def fit_correction(limits: list[dict], slopes: dict, key: str, shift: tuple[float, float]) -> dict:
    r"""The production setting's relative bias of ``key`` as a function of (alpha, L/L_c).

    At each Boltzmann-limit point the fit of ``studies/dsmc_boltzmann_limit.py`` gives
    the production setting's bias :math:`b = Q_{prod}/Q_0 - 1` with its error
    (:func:`_measured_biases`).  To leading order a discretisation changes the
    transport coefficients, which shifts :math:`L_c` by a relative :math:`-\sigma`, and
    the saturation, a factor :math:`1 + m`:

    .. math::

        b(\alpha, R) = m_Q(\alpha) + \sigma\, w_Q(\alpha, R), \qquad
        w_Q = \frac{\partial \ln Q}{\partial \ln R}

    with :math:`w_Q` from Navier-Stokes (:func:`ns_log_slopes`), one :math:`m_Q` per
    alpha and one :math:`\sigma` for every observable (``shift``, from
    :func:`lc_shift`).  Returns, per alpha, :math:`m_Q`, the weighted mean of
    :math:`w_Q` over the measured points and the variance of the mean bias, with the
    shift, the measured points and the chi-square of the points about the model.
    """
    sigma, _ = shift
    rows = _measured_biases(limits, slopes, key)
    means = _group_means(rows)
    chi2 = sum((b - means[a][0] - sigma * (w - means[a][1])) ** 2 / e**2 for a, _, b, e, w in rows)
    return {
        "key": key,
        "alphas": {a: (b - sigma * w, w, var) for a, (b, w, var) in means.items()},
        "shift": shift,
        "measured": [(a, r) for a, r, *_ in rows],
        "chi2": float(chi2),
        # the shift is fitted to SHIFT_KEY's points, given to the others'
        "dof": len(rows) - len(means) - int(key == SHIFT_KEY),
    }


def correction_at(model: dict, alpha: float, ratio: float, slopes: dict) -> tuple[float, float]:
    """The relative bias of :func:`fit_correction`'s model at (alpha, L/L_c) and its
    bound: two standard errors (of the mean bias at that alpha and of the shift) plus
    the whole L/L_c-dependent part from the nearest measured L/L_c of that alpha (the
    leading-order form taken as uncertain by its full size)."""
    m, w_mean, var_mean = model["alphas"][alpha]
    sigma, var_sigma = model["shift"]
    w = slopes[(alpha, ratio)][model["key"]]
    b = m + sigma * w
    sd = math.sqrt(var_mean + (w - w_mean) ** 2 * var_sigma)
    near = min((r for a, r in model["measured"] if a == alpha), key=lambda r: abs(r - ratio))
    shape = abs(sigma * (w - slopes[(alpha, near)][model["key"]]))
    return b, 2 * sd + shape


def correct(ds: xr.Dataset, limits_path: Path = LIMITS, bias: dict | None = None) -> xr.Dataset:
    """The sweep with each DSMC value corrected to the Boltzmann limit where the limits
    cover its alpha and L/L_c (:func:`fit_correction`): ``dsmc_<key>_corrected`` is the
    production mean divided by ``1 + b``, ``dsmc_<key>_corrected_error`` its bound
    (two standard errors of mean and correction, plus the shape term of
    :func:`correction_at`), ``dsmc_<key>_to_limit`` 1 there.  Elsewhere the mean stays,
    and its bound is two standard errors plus the production setting's bias bound."""
    limits = json.loads(limits_path.read_text())["points"] if limits_path.exists() else []
    alphas = [float(a) for a in ds["alpha"].values]
    ratios = [float(r) for r in ds["L_over_Lc"].values]
    covered = [a for a in alphas if any(p["alpha"] == a for p in limits)]
    lo, hi = min(RATIOS), max(RATIOS)
    need = {(p["alpha"], p["L_over_Lc"]) for p in limits} if covered else set()
    need |= {(a, r) for a in covered for r in ratios if lo <= r <= hi}
    slopes = {point: ns_log_slopes(*point) for point in sorted(need)}
    bias = (measured_bias() or DEFAULT_BIAS) if bias is None else bias
    shift = lc_shift(limits, slopes) if covered else None
    out = ds.copy()
    shape = (len(alphas), len(ratios))
    for k in KEYS:
        model = (
            fit_correction(limits, slopes, k, shift)
            if k in LIMIT_KEYS and shift is not None
            else None
        )
        value, error, b_rel, b_err, flag = (np.full(shape, np.nan) for _ in range(5))
        for i, a in enumerate(alphas):
            for j, r in enumerate(ratios):
                mean = float(ds[f"dsmc_{k}_mean"][i, j])
                rel_sem = float(ds[f"dsmc_{k}_sem"][i, j]) / abs(mean)
                if model is not None and a in model["alphas"] and lo <= r <= hi:
                    b, bound = correction_at(model, a, r, slopes)
                    # two standard errors of the mean beside the correction's bound
                    rel = 2 * rel_sem + bound / (1 + b)
                    value[i, j], b_rel[i, j], b_err[i, j], flag[i, j] = mean / (1 + b), b, bound, 1
                else:
                    rel = 2 * rel_sem + bias[k]
                    value[i, j], flag[i, j] = mean, 0
                error[i, j] = rel * abs(value[i, j])
        _attach_correction(out, k, value, error, b_rel, b_err, flag)
    out.attrs.update(
        **provenance("python studies/fig4_7_dsmc.py correct"),
        correction=(
            "b = m(alpha) + sigma d ln Q/d ln(L/L_c) fitted to the production bias at the "
            f"Boltzmann-limit points of {limits_path.name}; errors are bounds"
        ),
        bias_bound_uncorrected=json.dumps(bias),
    )
    if shift is not None:  # -sigma: the production setting's relative shift of L_c
        out.attrs["lc_shift"] = f"{-shift[0]:+.5f} +- {math.sqrt(shift[1]):.5f}"
    return out


def _attach_correction(out: xr.Dataset, key: str, *arrays: np.ndarray) -> None:
    """The corrected value, its bound, the bias, its bound and the flag of ``key``."""
    dims = ("alpha", "L_over_Lc")
    names = {
        f"dsmc_{key}_corrected": (f"DSMC {key}, Boltzmann limit", {}),
        f"dsmc_{key}_corrected_error": (f"bound of the error of dsmc_{key}_corrected", {}),
        f"dsmc_{key}_bias": (f"production setting's relative bias of {key}", {"units": "1"}),
        f"dsmc_{key}_bias_error": (f"bound of the error of dsmc_{key}_bias", {"units": "1"}),
        f"dsmc_{key}_to_limit": (f"1: dsmc_{key}_corrected is corrected to the limit", {}),
    }
    for (name, (long_name, extra)), data in zip(names.items(), arrays, strict=True):
        out[name] = (dims, data, {"long_name": long_name, **extra})


MODEL_ERROR_JSON = (
    Path(__file__).resolve().parents[1] / "src" / "ns_granular" / "data" / ("ns_vs_dsmc.json")
)
#: The one-seed point at the Fig. 1 box (accurate defaults: cells 0.15 lambda, dt 0.075,
#: 2e6 particles, one seed): listed first, so it answers for L/L_c within 0.004 of 1.205.
FIG1_POINT = {
    "alpha": 0.95,
    "dim": 2,
    "L_over_Lc": 1.205,
    "L_over_Lc_tolerance": 0.01,
    "relative_error": {"A_n": 0.0044, "A_T": 0.338, "omega_tilde": 0.048},
    "source": "studies/dsmc_shear_state.py: one seed, 2.0e6 particles, accurate defaults",
}


def model_error(ds: xr.Dataset, out: Path) -> dict:
    """Write Navier-Stokes' model error against the DSMC, per sweep point, for
    ``ns_granular.app.solve``: the relative difference from the corrected DSMC
    (:func:`correct`) plus the corrected value's relative error bound."""

    _require_corrected(ds)
    points = []
    for a in ds["alpha"].values:
        for r in ds["L_over_Lc"].values:
            p = ds.sel(alpha=a, L_over_Lc=r)
            if int(p["dsmc_A_n_count"]) == 0:
                continue
            rel, diff = {}, {}
            for k in KEYS:
                m, e = float(p[f"dsmc_{k}_corrected"]), float(p[f"dsmc_{k}_corrected_error"])
                diff[k] = float(p[f"newton_{k}"]) / m - 1
                rel[k] = abs(diff[k]) + e / abs(m)
            points.append(
                {
                    "alpha": float(a),
                    "dim": int(ds.attrs.get("dim", 2)),
                    "L_over_Lc": float(r),
                    "L_over_Lc_tolerance": 0.005,
                    "relative_error": rel,
                    "relative_difference": diff,
                    "to_limit": {k: bool(p[f"dsmc_{k}_to_limit"]) for k in KEYS},
                    "seeds": int(p["dsmc_A_n_count"]),
                    "source": "studies/fig4_7_dsmc.py model-error",
                }
            )
    payload = {
        "description": (
            "Model error of Navier-Stokes (Newton, spectral 21 points) against the DSMC "
            "free shear state (cells lambda/4, dt 0.1 t_mf, 10 per cell, theory start, "
            "seeds as given) corrected to its Boltzmann limit where to_limit (elsewhere "
            "the production value with its bias bound): relative_error = |NS/DSMC - 1| + "
            "the DSMC's relative error bound; relative_difference = NS/DSMC - 1.  Between "
            "two points of one alpha, solve takes the larger; elsewhere the error is "
            "unknown."
        ),
        "bias_bound_uncorrected": json.loads(ds.attrs["bias_bound_uncorrected"]),
        **provenance("python studies/fig4_7_dsmc.py model-error"),
        "points": [FIG1_POINT, *points],
    }
    write_json(out, payload)
    return payload


def _require_corrected(ds: xr.Dataset) -> None:
    if "dsmc_A_n_corrected" not in ds:
        msg = "the dataset has no corrected DSMC values: run `fig4_7_dsmc.py correct` first"
        raise SystemExit(msg)


CALIBRATION_JSON = MODEL_ERROR_JSON.with_name("dsmc_shear.json")
#: Fidelities of the DSMC model of ns_granular.app.solve: the production discretisation
#: (default), the same with short windows and one seed (fast, the main job's column),
#: and a finer one whose bias is not calibrated (accurate: no rtol answers).
FIDELITIES = {
    "fast": {
        "cell_size": 0.25,
        "dt": 0.1,
        "per_cell": 10.0,
        "window_relaxations": 3.0,
        "min_window": 200.0,
        "settle_relaxations": 2.0,
        "seeds": 1,
    },
    "default": {
        "cell_size": 0.25,
        "dt": 0.1,
        "per_cell": 10.0,
        "window_relaxations": 8.0,
        "min_window": 200.0,
        "settle_relaxations": 4.0,
        "seeds": 2,
    },
    "accurate": {
        "cell_size": 1 / 6,
        "dt": 0.05,
        "per_cell": 20.0,
        "window_relaxations": 8.0,
        "min_window": 200.0,
        "settle_relaxations": 4.0,
        "seeds": 4,
    },
}


CALIBRATION_DESCRIPTION = (
    "DSMC free-shear-state model of ns_granular.app.solve: each fidelity's particle-steps "
    "per second on this machine (serial shear runs, speed_measured), each observable's "
    "largest per-seed relative standard error over the sweep's members (production "
    "setting, 8-relaxation windows), the discretisation-bias bound per fidelity "
    "(relative; missing = not calibrated) where no correction applies, and the "
    "production discretisation's correction to the Boltzmann limit (correction)."
)
#: The scene of the timed shear runs behind solve's planned DSMC cost (a point of the
#: sweep: alpha 0.9, hard disks, L/L_c 1.5; 1.96e5 particles at the default cells).
SPEED_SCENE = {"alpha": 0.9, "dim": 2, "L_over_Lc": 1.5}
#: Collisions per particle of each timed run (at least the shear protocol's 10 samples),
#: and the runs per setting (their median).
SPEED_TAU = 30.0
SPEED_REPEATS = 3


def measure_speed(tau: float = SPEED_TAU, repeats: int = SPEED_REPEATS) -> dict[str, float]:
    """Particle-steps per second of a serial shear run (the theory start, all of the
    run's sampling) at each fidelity's discretisation on this machine: the median of
    ``repeats`` runs of ``tau`` collisions per particle, after one untimed run that
    compiles the kernels.  Fidelities with the same discretisation share one figure."""
    import statistics

    from dsmc.core import DSMCConfig
    from dsmc.shear import ShearConfig, run_shear
    from ns_granular.core.scene import Scene

    scene = Scene(SPEED_SCENE["alpha"], SPEED_SCENE["dim"], L_over_Lc=SPEED_SCENE["L_over_Lc"])
    measured: dict[tuple[float, float, float], float] = {}
    speeds = {}
    for name, f in FIDELITIES.items():
        key = (f["cell_size"], f["dt"], f["per_cell"])
        if key not in measured:
            dsmc = DSMCConfig.from_per_cell(
                scene, f["per_cell"], cell_size=f["cell_size"], dt=f["dt"]
            )
            cfg = ShearConfig(dsmc, initial="theory", window=tau, settle=0.0, tau_max=tau)
            runs = [run_shear(cfg) for _ in range(repeats + 1)][1:]
            measured[key] = statistics.median(r.cost["particle_steps"] / r.wall_s for r in runs)
            logger.info("%s: %.3g particle-steps/s", name, measured[key])
        speeds[name] = measured[key]
    return speeds


def _with_speeds(payload: dict, speeds: dict[str, float], tau: float, repeats: int) -> dict:
    """The calibration with each fidelity's ``particle_steps_per_s`` and how they were
    measured."""

    for name, f in payload["fidelities"].items():
        f["particle_steps_per_s"] = speeds[name]
    payload["description"] = CALIBRATION_DESCRIPTION
    payload["speed_measured"] = {
        "scene": SPEED_SCENE,
        "tau": tau,
        "repeats": repeats,
        **provenance("python studies/fig4_7_dsmc.py speed"),
    }
    return payload


def correction_table(ds: xr.Dataset) -> dict:
    """The corrected sweep's production biases as the grid that ``solve`` interpolates:
    per observable, ``bias[alpha][L/L_c]`` and its bound (null where not corrected)."""
    _require_corrected(ds)

    def grid(name: str) -> list[list[float | None]]:
        v = ds[name].values
        return [[float(x) if np.isfinite(x) else None for x in row] for row in v]

    return {
        "description": (
            "Relative bias b = Q_production / Q_Boltzmann-limit - 1 of the production "
            "discretisation and its bound, on the sweep's grid (hard disks); the answer "
            "is Q / (1 + b).  Built by `studies/fig4_7_dsmc.py correct`."
        ),
        "discretisation": {"cell_size": 0.25, "dt": 0.1, "per_cell": 10.0},
        "dim": int(ds.attrs.get("dim", 2)),
        "alpha": [float(a) for a in ds["alpha"].values],
        "L_over_Lc": [float(r) for r in ds["L_over_Lc"].values],
        "bias": {k: grid(f"dsmc_{k}_bias") for k in LIMIT_KEYS},
        "bias_error": {k: grid(f"dsmc_{k}_bias_error") for k in LIMIT_KEYS},
    }


def calibrate(
    members: Path,
    out: Path,
    corrected: xr.Dataset,
    *,
    speed_tau: float = SPEED_TAU,
    repeats: int = SPEED_REPEATS,
) -> dict:
    """Per-seed relative errors (from the sweep's members), the bias bound where no
    correction applies, the correction table (:func:`correction_table`) and the speed
    (:func:`measure_speed`, on this machine) of the DSMC for ns_granular.app.solve."""

    bias = json.loads(corrected.attrs["bias_bound_uncorrected"])
    rows = [read_dataset(p).attrs for p in sorted(members.glob("dsmc_*.nc"))]
    rows = [r for r in rows if int(r.get("success", 0))]
    if not rows:
        msg = f"no finished DSMC members in {members}"
        raise SystemExit(msg)
    per_seed = {
        k: float(max(float(r[f"{k}_stderr"]) / abs(float(r[k])) for r in rows)) for k in KEYS
    }
    fidelities = {name: dict(f) for name, f in FIDELITIES.items()}
    for name, f in fidelities.items():
        f["bias"] = dict(bias) if name != "accurate" else {}
    payload = {
        "per_seed_relative_stderr": per_seed,
        "fidelities": fidelities,
        "correction": correction_table(corrected),
        "members": len(rows),
        **provenance("python studies/fig4_7_dsmc.py calibrate"),
    }
    payload = _with_speeds(payload, measure_speed(speed_tau, repeats), speed_tau, repeats)
    write_json(out, payload)
    return payload


def update_speed(out: Path, *, speed_tau: float = SPEED_TAU, repeats: int = SPEED_REPEATS) -> dict:
    """Re-measure the speeds of an existing calibration (the rest unchanged): the
    planned cost of ``solve``'s DSMC follows the machine and the kernels."""

    payload = json.loads(out.read_text())
    payload.pop("particle_steps_per_s", None)  # the single figure of older files
    payload = _with_speeds(payload, measure_speed(speed_tau, repeats), speed_tau, repeats)
    write_json(out, payload)
    return payload


def table(ds: xr.Dataset) -> list[str]:
    """Markdown rows: the corrected DSMC (+- its error bound), Navier-Stokes, their
    difference in percent and in units of the bound, and the correction applied."""
    _require_corrected(ds)
    rows = [
        "| alpha | L/L_c | seeds | "
        + " | ".join(f"{k}: DSMC (NS), NS - DSMC, correction" for k in LIMIT_KEYS)
        + " |",
        "|---|---|---|" + "---|" * len(LIMIT_KEYS),
    ]
    for a in ds["alpha"].values:
        for r in ds["L_over_Lc"].values:
            p = ds.sel(alpha=a, L_over_Lc=r)
            count = int(p["dsmc_A_n_count"])
            if count == 0:
                continue
            cells = []
            for k in LIMIT_KEYS:
                m, e, ns = (
                    float(p[f"dsmc_{k}_corrected"]),
                    float(p[f"dsmc_{k}_corrected_error"]),
                    float(p[f"newton_{k}"]),
                )
                corr = (
                    f"{-100 * float(p[f'dsmc_{k}_bias']):+.1f}% +- "
                    f"{100 * float(p[f'dsmc_{k}_bias_error']):.1f}%"
                    if int(p[f"dsmc_{k}_to_limit"])
                    else "none (bias bound)"
                )
                cells.append(
                    f"{m:.4f} +- {e:.4f} ({ns:.4f}), {100 * (ns / m - 1):+.1f}% "
                    f"({(ns - m) / e:+.1f} bounds), {corr}"
                )
            rows.append(f"| {a:g} | {r:g} | {count} | " + " | ".join(cells) + " |")
    return rows


def _panel(ax, ds: xr.Dataset, key: str, label: str, fine: np.ndarray) -> None:
    """One of Figs. 4-7 on ``ax``: DSMC points, Navier-Stokes, paper and WNL lines."""
    from ns_granular.core.theory import free_shear_state, weakly_nonlinear_shear_state

    th_key = "A" if key in ("A_n", "A_T") else key
    for a in ds["alpha"].values:
        p = ds.sel(alpha=a)
        draw_dsmc_points(ax, p, key, a, ms=4)
        ax.plot(p["L_over_Lc"], p[f"newton_{key}"], **style("navier_stokes", a))
        paper = [getattr(free_shear_state(a, 2, L_over_Lc=r), th_key) for r in fine]
        wnl = [getattr(weakly_nonlinear_shear_state(a, 2, L_over_Lc=r), th_key) for r in fine]
        ax.plot(fine, paper, **style("paper", a))
        ax.plot(fine, wnl, **style("wnl", a))
    ax.set_xlabel(LABELS["L_over_Lc"])
    ax.set_ylabel(LABELS[key])
    ax.set_title(f"{LABELS[key]} ({label})", fontsize=9)
    ax.grid(alpha=0.3)


def plot(ds: xr.Dataset, out: Path) -> list[Path]:
    """Figs. 4-7, one file each, and the four as one panel set (``fig4_7_panels.png``)."""
    paths = []
    fine = np.linspace(1.0005, max(1.6, float(ds["L_over_Lc"].max()) + 0.05), 120)
    alphas = ds["alpha"].values
    for key, name, label in FIGURES:
        fig = Figure(figsize=(5.5, 4), layout="constrained")
        ax = fig.subplots()
        _panel(ax, ds, key, label, fine)
        add_legends(ax, alphas, DESCRIPTIONS_DRAWN, loc="upper left")
        paths.append(save_figure(fig, out / f"{name}.png"))
    fig = Figure(figsize=(9, 6.5), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    for ax, (key, _, label) in zip(axes, FIGURES, strict=True):
        _panel(ax, ds, key, label, fine)
    add_legends(axes[0], alphas, DESCRIPTIONS_DRAWN, loc="upper left")
    fig.suptitle(
        "Hard disks; DSMC corrected to the Boltzmann limit, with its error bounds "
        "(filled: at the limit; open: bounded only)",
        fontsize=9,
    )
    paths.append(save_figure(fig, out / "fig4_7_panels.png"))
    return paths


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--alpha", type=float, nargs="+", default=list(ALPHAS))
    c.add_argument("--L-over-Lc", type=float, nargs="+", default=list(RATIOS), dest="ratios")
    c.add_argument("--seeds", type=int, default=SEEDS)
    c.add_argument("--workers", type=int, default=2)
    c.add_argument("--scheduler", default="local")
    c.add_argument("--dir", type=Path, default=SWEEP_DIR)
    c.add_argument("--quick", action="store_true", help="alpha 0.7, coarse cells: a smoke test")
    m = sub.add_parser("merge")
    m.add_argument("--dir", type=Path, default=SWEEP_DIR)
    m.add_argument("--out", type=Path, default=MERGED)
    co = sub.add_parser("correct", help="correct the merged sweep to the Boltzmann limit")
    co.add_argument("--data", type=Path, default=MERGED)
    co.add_argument("--limits", type=Path, default=LIMITS)
    co.add_argument("--out", type=Path, default=CORRECTED)
    pl = sub.add_parser("plot")
    pl.add_argument("--data", type=Path, default=CORRECTED)
    pl.add_argument("--out", type=Path, default=Path("docs/figures"))
    t = sub.add_parser("table")
    t.add_argument("--data", type=Path, default=CORRECTED)
    me = sub.add_parser("model-error", help="write solve's NS-vs-DSMC model-error data")
    me.add_argument("--data", type=Path, default=CORRECTED)
    me.add_argument("--out", type=Path, default=MODEL_ERROR_JSON)
    cal = sub.add_parser("calibrate", help="write solve's DSMC calibration")
    cal.add_argument("--members", type=Path, default=SWEEP_DIR / "members")
    cal.add_argument("--data", type=Path, default=CORRECTED)
    cal.add_argument("--out", type=Path, default=CALIBRATION_JSON)
    speed = sub.add_parser("speed", help="re-measure the speeds of solve's DSMC calibration")
    speed.add_argument("--out", type=Path, default=CALIBRATION_JSON)
    for q in (cal, speed):
        q.add_argument("--speed-tau", type=float, default=SPEED_TAU, dest="speed_tau")
        q.add_argument("--repeats", type=int, default=SPEED_REPEATS)
    lc = sub.add_parser("lc", help="the effective L_c and NS at the shifted L/L_c")
    lc.add_argument("--data", type=Path, default=CORRECTED)
    lc.add_argument("--fit-max", type=float, default=LC_FIT_MAX, dest="fit_max")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    if args.step == "compute":
        options = QUICK if args.quick else {}
        alphas, ratios = ([0.7], [1.3, 1.4]) if args.quick else (args.alpha, args.ratios)
        compute(alphas, ratios, args.seeds, args.workers, args.scheduler, args.dir, **options)
    elif args.step == "merge":
        merge_all(args.dir, args.out)
        print(f"wrote {args.out}")
    elif args.step == "correct":
        write_dataset(correct(read_dataset(args.data), args.limits), args.out)
        print(f"wrote {args.out}")
    elif args.step == "plot":
        for path in plot(read_dataset(args.data), args.out):
            print(f"wrote {path}")
    elif args.step == "model-error":
        model_error(read_dataset(args.data), args.out)
        print(f"wrote {args.out}")
    elif args.step == "calibrate":
        calibrate(
            args.members,
            args.out,
            read_dataset(args.data),
            speed_tau=args.speed_tau,
            repeats=args.repeats,
        )
        print(f"wrote {args.out}")
    elif args.step == "speed":
        speeds = update_speed(args.out, speed_tau=args.speed_tau, repeats=args.repeats)
        for name, f in speeds["fidelities"].items():
            print(f"{name}: {f['particle_steps_per_s']:.3g} particle-steps/s")
        print(f"wrote {args.out}")
    elif args.step == "lc":
        print("\n".join(effective_lc(read_dataset(args.data), args.fit_max)))
    else:
        print("\n".join(table(read_dataset(args.data))))


if __name__ == "__main__":
    main()
