"""Figs. 4-7 with DSMC points: A_n, A_T, omega~ and the cooling ratio against L/L_c.

The DSMC free shear state (:mod:`dsmc.shear`, the theory start, cells lambda/4,
dt 0.1 mean free times, 10 particles per cell, 2 seeds per point) for alpha = 0.9 and
0.95 (0.97 where time allowed), hard disks, beside 1D Navier-Stokes (Newton), the
paper's theory and the weakly nonlinear theory.

Steps (each resumable; ``compute`` skips finished members and resumes started ones):

    python studies/fig4_7_dsmc.py compute --alpha 0.9 0.95 --workers 2     # ~1 CPU hour
    python studies/fig4_7_dsmc.py merge                                     # seconds
    python studies/fig4_7_dsmc.py plot --out docs/figures                   # seconds
    python studies/fig4_7_dsmc.py table                                     # the README table
    python studies/fig4_7_dsmc.py lc                                        # effective L_c
    python studies/fig4_7_dsmc.py model-error       # src/ns_granular/data/ns_vs_dsmc.json
    python studies/fig4_7_dsmc.py calibrate         # src/ns_granular/data/dsmc_shear.json
    python studies/fig4_7_dsmc.py speed             # its speeds only, re-measured (~1.5 min)

Data: ``docs/data/shear_sweep/members/*.nc`` (one small file per DSMC run, committed),
merged into ``docs/data/shear_sweep.nc``; checkpoints of unfinished runs lie in
``docs/data/shear_sweep/checkpoints`` (not committed).  Runtime per member on one
core of the development machine: 1-6 minutes at alpha 0.9, 4-20 at 0.95.
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from ns_granular.app.plotting import alpha_colour, draw_dsmc_points, save_figure
from ns_granular.app.sweep import SweepConfig, merge, run_sweep
from ns_granular.core.io import provenance, read_dataset, write_dataset, write_json

logger = logging.getLogger(__name__)
DATA = Path(__file__).resolve().parents[1] / "docs" / "data"
SWEEP_DIR = DATA / "shear_sweep"
MERGED = DATA / "shear_sweep.nc"
RATIOS = (1.05, 1.1, 1.2, 1.35, 1.5)
ALPHAS = (0.9, 0.95)
SEEDS = 2
#: (DSMC key, figure, axis label) of Figs. 4-7.
FIGURES = (
    ("A_n", "fig4_A_n", "A_n"),
    ("A_T", "fig5_A_T", "A_T"),
    ("omega_tilde", "fig6_omega", "omega~"),
    ("cooling_ratio", "fig7_cooling", "zeta*_S / zeta*"),
)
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
    """The DSMC's effective L_c from omega~^2 = s ((L/L_c)^2 - R_c^2) near threshold,
    and Navier-Stokes at the shifted L/L_c against the DSMC."""
    from ns_granular.core.scene import Scene
    from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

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
        w2 = p["dsmc_omega_tilde_mean"].values ** 2
        e2 = 2 * p["dsmc_omega_tilde_mean"].values * p["dsmc_omega_tilde_sem"].values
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
                d = float(p.sel(L_over_Lc=r)[f"dsmc_{k}_mean"])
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


def model_error(ds: xr.Dataset, out: Path, bias: dict[str, float] | None = None) -> dict:
    """Write Navier-Stokes' model error against the DSMC, per sweep point: the relative
    difference |NS / DSMC - 1| plus two standard errors and the DSMC's bias (an upper
    bound of the true difference), for ``ns_granular.app.solve``."""

    bias = (measured_bias() or DEFAULT_BIAS) if bias is None else bias
    points = []
    for a in ds["alpha"].values:
        for r in ds["L_over_Lc"].values:
            p = ds.sel(alpha=a, L_over_Lc=r)
            if int(p["dsmc_A_n_count"]) == 0:
                continue
            rel, diff = {}, {}
            for k in KEYS:
                m, e, ns = (
                    float(p[f"dsmc_{k}_mean"]),
                    float(p[f"dsmc_{k}_sem"]),
                    float(p[f"newton_{k}"]),
                )
                diff[k] = ns / m - 1
                rel[k] = abs(diff[k]) + (2 * e) / abs(m) + bias[k]
            points.append(
                {
                    "alpha": float(a),
                    "dim": int(ds.attrs.get("dim", 2)),
                    "L_over_Lc": float(r),
                    "L_over_Lc_tolerance": 0.005,
                    "relative_error": rel,
                    "relative_difference": diff,
                    "seeds": int(p["dsmc_A_n_count"]),
                    "source": "studies/fig4_7_dsmc.py model-error",
                }
            )
    payload = {
        "description": (
            "Model error of Navier-Stokes (Newton, spectral 21 points) against the DSMC "
            "free shear state (cells lambda/4, dt 0.1 t_mf, 10 per cell, theory start, "
            "seeds as given): relative_error = |NS/DSMC - 1| + 2 sem/|DSMC| + the DSMC's "
            "discretisation bias; relative_difference = NS/DSMC - 1.  Between two points of "
            "one alpha, solve takes the larger; elsewhere the error is unknown."
        ),
        "bias": bias,
        **provenance("python studies/fig4_7_dsmc.py model-error"),
        "points": [FIG1_POINT, *points],
    }
    write_json(out, payload)
    return payload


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
    "setting, 8-relaxation windows), and the discretisation bias per fidelity "
    "(relative; missing = not calibrated)."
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


def calibrate(
    members: Path,
    out: Path,
    bias: dict[str, float] | None = None,
    *,
    speed_tau: float = SPEED_TAU,
    repeats: int = SPEED_REPEATS,
) -> dict:
    """Per-seed relative errors (from the sweep's members), biases, and the speed
    (:func:`measure_speed`, on this machine) of the DSMC for ns_granular.app.solve."""

    bias = (measured_bias() or DEFAULT_BIAS) if bias is None else bias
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
        "members": len(rows),
        **provenance("python studies/fig4_7_dsmc.py calibrate"),
    }
    payload = _with_speeds(payload, measure_speed(speed_tau, repeats), speed_tau, repeats)
    write_json(out, payload)
    return payload


def update_speed(out: Path, *, speed_tau: float = SPEED_TAU, repeats: int = SPEED_REPEATS) -> dict:
    """Re-measure the speeds of an existing calibration (the rest unchanged): the
    planned cost of ``solve``'s DSMC follows the machine and the kernels."""
    import json

    payload = json.loads(out.read_text())
    payload.pop("particle_steps_per_s", None)  # the single figure of older files
    payload = _with_speeds(payload, measure_speed(speed_tau, repeats), speed_tau, repeats)
    write_json(out, payload)
    return payload


def table(ds: xr.Dataset) -> list[str]:
    """Markdown rows: DSMC (+- sem) and its difference from Navier-Stokes in percent and sigma."""
    rows = [
        "| alpha | L/L_c | seeds | " + " | ".join(f"{k} DSMC (NS), diff" for k in KEYS[:4]) + " |",
        "|---|---|---|" + "---|" * 4,
    ]
    for a in ds["alpha"].values:
        for r in ds["L_over_Lc"].values:
            p = ds.sel(alpha=a, L_over_Lc=r)
            count = int(p["dsmc_A_n_count"])
            if count == 0:
                continue
            cells = []
            for k in KEYS[:4]:
                m, e, ns = (
                    float(p[f"dsmc_{k}_mean"]),
                    float(p[f"dsmc_{k}_sem"]),
                    float(p[f"newton_{k}"]),
                )
                cells.append(
                    f"{m:.4f} +- {e:.4f} ({ns:.4f}), {100 * (m / ns - 1):+.1f}% "
                    f"({(m - ns) / e:+.1f} sigma)"
                )
            rows.append(f"| {a:g} | {r:g} | {count} | " + " | ".join(cells) + " |")
    return rows


def _panel(ax, ds: xr.Dataset, key: str, label: str, fine: np.ndarray) -> None:
    """One of Figs. 4-7 on ``ax``: DSMC points, Navier-Stokes, paper and WNL lines."""
    from ns_granular.core.theory import free_shear_state, weakly_nonlinear_shear_state

    th_key = "A" if key in ("A_n", "A_T") else key
    for a in ds["alpha"].values:
        c = alpha_colour(a)
        p = ds.sel(alpha=a)
        draw_dsmc_points(ax, p, key, a)
        ax.plot(p["L_over_Lc"], p[f"newton_{key}"], "-", color=c, label=f"Navier-Stokes, {a:g}")
        paper = [getattr(free_shear_state(a, 2, L_over_Lc=r), th_key) for r in fine]
        wnl = [getattr(weakly_nonlinear_shear_state(a, 2, L_over_Lc=r), th_key) for r in fine]
        ax.plot(fine, paper, ":", color=c, lw=1)
        ax.plot(fine, wnl, "--", color=c, lw=1)
    ax.set_xlabel("L / L_c")
    ax.set_ylabel(label)


def plot(ds: xr.Dataset, out: Path) -> list[Path]:
    """Figs. 4-7, one file each, and the four as one panel set (``fig4_7_panels.png``)."""
    paths = []
    fine = np.linspace(1.0005, max(1.6, float(ds["L_over_Lc"].max()) + 0.05), 120)
    for key, name, label in FIGURES:
        fig = Figure(figsize=(5, 3.6), layout="constrained")
        ax = fig.subplots()
        _panel(ax, ds, key, label, fine)
        ax.set_title(
            f"{label}: DSMC (points), NS (solid), paper (dotted), WNL (dashed)", fontsize=8
        )
        ax.legend(fontsize=6)
        paths.append(save_figure(fig, out / f"{name}.png"))
    fig = Figure(figsize=(9, 6.5), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    for ax, (key, _, label) in zip(axes, FIGURES, strict=True):
        _panel(ax, ds, key, label, fine)
    axes[0].legend(fontsize=6)
    fig.suptitle(
        "Hard disks: DSMC (points), Navier-Stokes (solid), paper (dotted), "
        "weakly nonlinear theory (dashed)",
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
    pl = sub.add_parser("plot")
    pl.add_argument("--data", type=Path, default=MERGED)
    pl.add_argument("--out", type=Path, default=Path("docs/figures"))
    t = sub.add_parser("table")
    t.add_argument("--data", type=Path, default=MERGED)
    me = sub.add_parser("model-error", help="write solve's NS-vs-DSMC model-error data")
    me.add_argument("--data", type=Path, default=MERGED)
    me.add_argument("--out", type=Path, default=MODEL_ERROR_JSON)
    cal = sub.add_parser("calibrate", help="write solve's DSMC calibration")
    cal.add_argument("--members", type=Path, default=SWEEP_DIR / "members")
    cal.add_argument("--out", type=Path, default=CALIBRATION_JSON)
    speed = sub.add_parser("speed", help="re-measure the speeds of solve's DSMC calibration")
    speed.add_argument("--out", type=Path, default=CALIBRATION_JSON)
    for q in (cal, speed):
        q.add_argument("--speed-tau", type=float, default=SPEED_TAU, dest="speed_tau")
        q.add_argument("--repeats", type=int, default=SPEED_REPEATS)
    lc = sub.add_parser("lc", help="the effective L_c and NS at the shifted L/L_c")
    lc.add_argument("--data", type=Path, default=MERGED)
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
    elif args.step == "plot":
        for path in plot(read_dataset(args.data), args.out):
            print(f"wrote {path}")
    elif args.step == "model-error":
        model_error(read_dataset(args.data), args.out)
        print(f"wrote {args.out}")
    elif args.step == "calibrate":
        calibrate(args.members, args.out, speed_tau=args.speed_tau, repeats=args.repeats)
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
