r"""The DSMC shear observables at the Boltzmann limit: a designed set of runs and its fit.

At each design point (alpha, L/L_c), hard disks, the production setting of
``studies/fig4_7_dsmc.py`` (cells lambda/4, dt 0.1 mean free times, 10 particles per
cell) is varied one or two parameters at a time (``DESIGN``).  Each observable Q is
fitted, by weighted least squares with the members' standard errors, to

.. math::

    Q(\Delta x, \Delta t, N_c, N) = Q_0 + a\,\Delta x^2 + b\,\Delta t^2
        + c / N_c + e / N

with :math:`N_c` the particles per cell and :math:`N` the particles in the box; the
design separates the two particle-number terms (cells lambda/2 at 40 per cell hold the
production's N at four times its N_c).  :math:`Q_0` is the Boltzmann limit; its error is
the fit's, scaled by :math:`\sqrt{\chi^2/\nu}` when that exceeds one.  A check setting
finer than any fitted one (cells lambda/8, 30 per cell) is compared with the fit.

Each setting is a sweep of its own (resumable, checkpointed members) under
``docs/data/shear_convergence/<setting>``; the production members are the Figs. 4-7
sweep's (``docs/data/shear_sweep``).

    nice -n 19 python studies/dsmc_boltzmann_limit.py compute   # several CPU hours
    nice -n 19 python studies/dsmc_boltzmann_limit.py compute --check-only  # the check
    python studies/dsmc_boltzmann_limit.py table                 # the fit, as Markdown
    python studies/dsmc_boltzmann_limit.py summary               # biases, terms, NS
    python studies/dsmc_boltzmann_limit.py limits                # docs/data/boltzmann_limits.json
    nice -n 19 python studies/dsmc_boltzmann_limit.py independent --compute --seeds 8  # ~30 min
    nice -n 19 python studies/dsmc_boltzmann_limit.py independent --compute --seeds 6 --settled

Runtime per member on one core: 1-10 minutes (0.25 to 2.25 times the production's
particle-steps); the design at one point and seed, about 20 minutes.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np

from ns_granular.app.sweep import SweepConfig, merge, run_sweep
from ns_granular.core.io import provenance, write_json

ROOT = Path(__file__).resolve().parents[1] / "docs" / "data" / "shear_convergence"
PRODUCTION_DIR = ROOT.parent / "shear_sweep"
#: The fitted limits, for the studies that compare with them (the ``limits`` step)
LIMITS = ROOT.parent / "boltzmann_limits.json"
PRODUCTION = {"cell_size": 0.25, "dt": 0.1, "per_cell": 10.0}
#: setting -> what differs from the production setting (cells and dt in mean free paths
#: and times)
DESIGN = {
    "cells_0.5": {"cell_size": 0.5},
    "dt_0.2": {"dt": 0.2},
    "cells_0.5_per_cell_40": {"cell_size": 0.5, "per_cell": 40.0},
    "per_cell_20": {"per_cell": 20.0},
    "cells_0.167": {"cell_size": 1 / 6},
    "dt_0.05": {"dt": 0.05},
    "per_cell_40": {"per_cell": 40.0},
}
#: finer than every fitted setting, not fitted
CHECK = {"check_cells_0.125_per_cell_30": {"cell_size": 0.125, "per_cell": 30.0}}
#: (alpha, L/L_c) in the order they are run; (0.95, 1.5) is the far end of the sweep,
#: where the correction of ``studies/fig4_7_dsmc.py correct`` is otherwise extrapolated
POINTS = ((0.95, 1.2), (0.9, 1.2), (0.97, 1.2), (0.95, 1.1), (0.95, 1.5))
KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "a_xx")
#: The independent DSMC's conditions (plain NTC in cells lambda/2, dt 0.15 mean free
#: times, the homogeneous start, alpha 0.9, a box outside the sweep), at three
#: particle numbers per cell: does this code see that code's particle-number trend?
INDEPENDENT_POINT = (0.9, 1.25)
INDEPENDENT_PER_CELL = (10.0, 25.0, 50.0)
#: The design point nearest the independent conditions, whose fit predicts their trend
INDEPENDENT_FIT_POINT = (0.9, 1.2)
#: The same with the window started 400 collisions per particle after the shear label:
#: from the homogeneous start the label comes while the flow still grows (omega~ reaches
#: its plateau about 300 later), so the default settle averages over part of the growth
#: in some seeds
SETTLED_TAU = 400.0


def _independent(prefix: str, **extra: float) -> dict[str, dict[str, float]]:
    return {
        f"{prefix}_per_cell_{n:g}": {"cell_size": 0.5, "dt": 0.15, "per_cell": n, **extra}
        for n in INDEPENDENT_PER_CELL
    }


INDEPENDENT = _independent("independent")
INDEPENDENT_SETTLED = _independent("independent_settled", settle=SETTLED_TAU)


def settings(name: str) -> dict[str, float]:
    """The full (cell_size, dt, per_cell) of a named setting."""
    if name == "production":
        return dict(PRODUCTION)
    return {**PRODUCTION, **{**DESIGN, **CHECK}[name]}


def compute(
    seeds: int, points=POINTS, *, design: bool = True, check: bool = True, root: Path = ROOT
) -> None:
    """Run the design point by point, seed by seed (cheap settings first), then the check.

    The check runs at the first point only, with ``seeds`` seeds.
    """
    if design:
        for seed in range(seeds):
            for alpha, ratio in points:
                for name in DESIGN:
                    cfg = SweepConfig(
                        "dsmc", (alpha,), (ratio,), seeds=1, first_seed=seed, **settings(name)
                    )
                    logging.info("alpha %g, L/L_c %g, seed %d: %s", alpha, ratio, seed, name)
                    run_sweep(cfg, root / name, scheduler="serial", progress=True)
    if check:
        alpha, ratio = points[0]
        for seed in range(seeds):
            for name in CHECK:
                cfg = SweepConfig(
                    "dsmc", (alpha,), (ratio,), seeds=1, first_seed=seed, **settings(name)
                )
                logging.info("alpha %g, L/L_c %g, seed %d: %s", alpha, ratio, seed, name)
                run_sweep(cfg, root / name, scheduler="serial", progress=True)


def members(alpha: float, ratio: float, root: Path = ROOT) -> list[dict]:
    """Every finished member at (alpha, L/L_c): its setting and its attributes."""
    out = []
    dirs = {"production": PRODUCTION_DIR, **{n: root / n for n in {**DESIGN, **CHECK}}}
    for name, d in dirs.items():
        try:
            ds = merge(d)
        except ValueError:
            continue
        if alpha not in ds["alpha"].values or ratio not in ds["L_over_Lc"].values:
            continue
        point = ds.sel(alpha=alpha, L_over_Lc=ratio)
        for seed in point["seed"].values:
            row = point.sel(seed=seed)
            if not np.isfinite(float(row["A_n"])):
                continue
            out.append(
                {
                    "setting": name,
                    **settings(name),
                    **{k: float(row[k]) for k in KEYS},
                    **{f"{k}_stderr": float(row[f"{k}_stderr"]) for k in KEYS},
                }
            )
    return out


def design_rows(alpha: float, ratio: float, root: Path = ROOT) -> tuple[list[dict], list[dict]]:
    """The fitted members and the check's at a point; no fitted ones until six settings
    of the design have finished (the fit has five parameters)."""
    rows = members(alpha, ratio, root)
    fitted = [r for r in rows if not r["setting"].startswith("check")]
    checks = [r for r in rows if r["setting"].startswith("check")]
    if len({r["setting"] for r in fitted}) < 6:
        return [], checks
    return fitted, checks


def design_matrix(rows: list[dict]) -> np.ndarray:
    """Columns 1, dx^2, dt^2, 1/N_c and 1/N in units of the production's 1/N.

    In 2D N = N_c (L/dx)^2, so the last column is (dx/dx_production)^2 / N_c: of order
    one, and independent of 1/N_c only through the settings that change dx and N_c together.
    """
    dx = np.array([r["cell_size"] for r in rows])
    dt = np.array([r["dt"] for r in rows])
    nc = np.array([r["per_cell"] for r in rows])
    return np.column_stack(
        [np.ones(len(rows)), dx**2, dt**2, 1 / nc, (dx / PRODUCTION["cell_size"]) ** 2 / nc]
    )


def _lstsq(rows: list[dict], key: str) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Weighted least squares of ``key`` over ``rows``: the coefficients, their
    covariance (scaled by chi^2/dof when that exceeds one), chi^2 and the degrees of
    freedom."""
    X = design_matrix(rows)
    y = np.array([r[key] for r in rows])
    s = np.array([r[f"{key}_stderr"] for r in rows])
    Xw, yw = X / s[:, None], y / s
    coef, *_ = np.linalg.lstsq(Xw, yw, rcond=None)
    chi2 = float(np.sum((Xw @ coef - yw) ** 2))
    dof = len(rows) - X.shape[1]
    inflate = max(1.0, chi2 / dof) if dof > 0 else np.nan
    return coef, np.linalg.inv(Xw.T @ Xw) * inflate, chi2, dof


def predicted_change(rows: list[dict], key: str, start: dict, end: dict) -> tuple[float, float]:
    """The fit's relative change of ``key`` from setting ``start`` to ``end`` (dicts of
    cell_size, dt, per_cell), and its standard error from the fit's covariance."""
    coef, cov, _, _ = _lstsq(rows, key)
    x0, x1 = design_matrix([start, end])
    base = float(x0 @ coef)
    return float((x1 - x0) @ coef) / base, float(np.sqrt((x1 - x0) @ cov @ (x1 - x0))) / abs(base)


def fit(rows: list[dict], key: str) -> dict[str, float]:
    """Weighted least squares of ``key`` over ``rows``: the limit, its error and chi^2."""
    coef, cov, chi2, dof = _lstsq(rows, key)
    err = np.sqrt(np.diag(cov))
    prod = design_matrix([{**PRODUCTION}])[0]
    shift = float(prod @ coef - coef[0])
    shift_err = float(np.sqrt((prod - np.eye(5)[0]) @ cov @ (prod - np.eye(5)[0])))
    return {
        "limit": float(coef[0]),
        "limit_error": float(err[0]),
        "chi2": chi2,
        "dof": dof,
        "production_bias": shift,
        "production_bias_error": shift_err,
        **{
            f"coef_{n}": float(c)
            for n, c in zip(("dx2", "dt2", "per_cell", "N"), coef[1:], strict=True)
        },
        **{
            f"coef_{n}_error": float(e)
            for n, e in zip(("dx2", "dt2", "per_cell", "N"), err[1:], strict=True)
        },
    }


def check_value(checks: list[dict], key: str) -> tuple[float, float]:
    """The check members' mean of ``key`` and its standard error."""
    v = np.array([c[key] for c in checks])
    s = np.array([c[f"{key}_stderr"] for c in checks])
    return float(v.mean()), float(np.sqrt(np.sum(s**2)) / v.size)


def write_limits(points=POINTS, root: Path = ROOT, out: Path = LIMITS) -> dict:
    """Fit every point whose design is complete and write the limits (with the check's
    mean where it ran) to ``out``, for the studies that compare with them."""
    entries = []
    for alpha, ratio in points:
        fitted, checks = design_rows(alpha, ratio, root)
        if not fitted:
            continue
        entry: dict = {"alpha": alpha, "dim": 2, "L_over_Lc": ratio, "members": len(fitted)}
        entry.update({k: fit(fitted, k) for k in KEYS})
        if checks:
            entry["check"] = {"seeds": len(checks)}
            for k in KEYS:
                mean, stderr = check_value(checks, k)
                entry["check"][k] = {"mean": mean, "stderr": stderr}
                # the error that also covers the check: a fit that misses it has
                # missed a term, and its own error does not bound the limit
                gap = abs(mean - entry[k]["limit"]) + 2 * stderr
                entry[k]["checked_error"] = max(entry[k]["limit_error"], gap)
        entries.append(entry)
    payload = {
        "description": (
            "Boltzmann limits of the DSMC shear observables (hard disks): weighted fit of "
            "Q0 + a dx^2 + b dt^2 + c/N_c + e/N over the design's members; limit_error "
            "is the fit's, scaled by sqrt(chi2/dof) when that exceeds one; where the check "
            "setting ran, checked_error = max(limit_error, |check - limit| + 2 check "
            "stderr), the error to use."
        ),
        **provenance("python studies/dsmc_boltzmann_limit.py limits"),
        "points": entries,
    }
    write_json(out, payload)
    return payload


def table(points=POINTS, root: Path = ROOT) -> list[str]:
    """The Boltzmann limits as a Markdown table."""
    lines = [
        "| alpha | L/L_c | Q | limit | error | chi2/dof | production - limit | check - limit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for alpha, ratio in points:
        fitted, checks = design_rows(alpha, ratio, root)
        if not fitted:
            continue
        for k in KEYS:
            f = fit(fitted, k)
            check = ""
            if checks:
                value, stderr = check_value(checks, k)
                d = value - f["limit"]
                sigma = d / np.hypot(stderr, f["limit_error"])
                check = f"{d:+.4g} ({sigma:+.1f} sigma, {len(checks)} seeds)"
            lines.append(
                f"| {alpha:g} | {ratio:g} | {k} | {f['limit']:.5g} | {f['limit_error']:.2g} "
                f"({100 * f['limit_error'] / abs(f['limit']):.2f}%) | "
                f"{f['chi2']:.1f}/{f['dof']} | "
                f"{f['production_bias']:+.3g} +- {f['production_bias_error']:.2g} | {check} |"
            )
    return lines


def summary(points=POINTS, root: Path = ROOT) -> list[str]:
    """Per point and observable, relative to the limit: the limit's total error, the
    production setting's bias, the per-cell (c / N_c) and total-number (e / N) terms at
    the production setting, and Navier-Stokes (the sweep's Newton values) - limit."""
    import xarray as xr

    sweep = xr.open_dataset(PRODUCTION_DIR.parent / "shear_sweep.nc")
    per_cell = PRODUCTION["per_cell"]
    lines = []
    for alpha, ratio in points:
        rows, _ = design_rows(alpha, ratio, root)
        if not rows:
            continue
        lines.append(f"alpha {alpha:g}, L/L_c {ratio:g}: {len(rows)} members")
        for k in KEYS:
            f = fit(rows, k)
            q = abs(f["limit"]) / 100
            parts = [
                f"error {f['limit_error'] / q:.2f}%",
                f"bias {f['production_bias'] / q:+.1f} +- {f['production_bias_error'] / q:.1f}%",
                f"c/N_c {f['coef_per_cell'] / per_cell / q:+.1f} +- "
                f"{f['coef_per_cell_error'] / per_cell / q:.1f}%",
                f"e/N {f['coef_N'] / per_cell / q:+.1f} +- {f['coef_N_error'] / per_cell / q:.1f}%",
            ]
            if f"newton_{k}" in sweep:
                ns = float(sweep[f"newton_{k}"].sel(alpha=alpha, L_over_Lc=ratio))
                parts.append(f"NS - limit {(ns - f['limit']) / q:+.2f}%")
            lines.append(f"  {k}: " + "; ".join(parts))
    return lines


def compute_independent(seeds: int = 1, root: Path = ROOT, *, settled: bool = False) -> None:
    """The :data:`INDEPENDENT` (or :data:`INDEPENDENT_SETTLED`) members (resumable),
    fewest particles first."""
    alpha, ratio = INDEPENDENT_POINT
    for name, setting in (INDEPENDENT_SETTLED if settled else INDEPENDENT).items():
        cfg = SweepConfig("dsmc", (alpha,), (ratio,), seeds=seeds, initial="homogeneous", **setting)
        logging.info("alpha %g, L/L_c %g: %s", alpha, ratio, name)
        run_sweep(cfg, root / name, scheduler="serial", progress=True)


def independent_table(root: Path = ROOT, *, settled: bool = False) -> list[str]:
    """Markdown: the :data:`INDEPENDENT` (or :data:`INDEPENDENT_SETTLED`) members
    against those at 10 per cell, in percent, with the combined standard errors (seeds
    pooled per setting), and the same changes as the design's fit at
    :data:`INDEPENDENT_FIT_POINT` predicts them (its ``c/N_c`` and ``e/N`` terms)."""
    alpha, ratio = INDEPENDENT_POINT
    rows = {}
    settings_ = INDEPENDENT_SETTLED if settled else INDEPENDENT
    for name, setting in settings_.items():
        try:
            point = merge(root / name).sel(alpha=alpha, L_over_Lc=ratio)
        except (ValueError, KeyError):
            continue
        means = {k: float(point[f"{k}_mean"]) for k in KEYS}
        sems = {k: float(point[f"{k}_sem"]) for k in KEYS}
        rows[setting["per_cell"]] = (means, sems, int(point["A_n_count"]))
    if 10.0 not in rows:
        return ["no member at 10 per cell yet"]
    base, base_sem, _ = rows[10.0]
    lines = [
        f"alpha {alpha:g}, L/L_c {ratio:g}, cells lambda/2, dt 0.15, homogeneous start"
        + (f", window {SETTLED_TAU:g} after the shear label" if settled else ""),
        "| per cell | seeds | " + " | ".join(KEYS) + " |",
        "|---|---|" + "---|" * len(KEYS),
    ]
    for n, (means, sems, count) in sorted(rows.items()):
        cells = []
        for k in KEYS:
            if n == 10.0:
                cells.append(f"{means[k]:.5g} +- {sems[k]:.2g}")
                continue
            rel = means[k] / base[k] - 1
            err = np.hypot(sems[k] / base[k], means[k] * base_sem[k] / base[k] ** 2)
            cells.append(f"{100 * rel:+.1f}% +- {100 * abs(err):.1f}%")
        lines.append(f"| {n:g} | {count} | " + " | ".join(cells) + " |")
    fitted, _ = design_rows(*INDEPENDENT_FIT_POINT, root)
    if fitted:
        start = {"cell_size": 0.5, "dt": 0.15, "per_cell": 10.0}
        for n in sorted(rows):
            if n == 10.0:
                continue
            cells = []
            for k in KEYS:
                rel, err = predicted_change(fitted, k, start, {**start, "per_cell": n})
                cells.append(f"{100 * rel:+.1f}% +- {100 * err:.1f}%")
            lines.append(
                f"| {n:g}, the design fit at {INDEPENDENT_FIT_POINT} | | "
                + " | ".join(cells)
                + " |"
            )
    return lines


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute", help="run the design's members (resumable)")
    c.add_argument("--seeds", type=int, default=2, help="seeds per setting (default 2)")
    c.add_argument("--root", type=Path, default=ROOT, help="where the settings' sweeps live")
    part = c.add_mutually_exclusive_group()
    part.add_argument("--check-only", action="store_true", help="run only the check setting")
    part.add_argument("--no-check", action="store_true", help="run only the fitted design")
    t = sub.add_parser("table", help="fit and print the limits")
    t.add_argument("--root", type=Path, default=ROOT, help="where the settings' sweeps live")
    sm = sub.add_parser("summary", help="the limits' errors, biases and NS differences")
    sm.add_argument("--root", type=Path, default=ROOT, help="where the settings' sweeps live")
    ind = sub.add_parser("independent", help="the independent DSMC's conditions, as a table")
    ind.add_argument("--root", type=Path, default=ROOT, help="where the settings' sweeps live")
    ind.add_argument("--compute", action="store_true", help="run the members first (resumable)")
    ind.add_argument("--seeds", type=int, default=1, help="seeds per setting (default 1)")
    ind.add_argument(
        "--settled", action="store_true", help=f"start the window {SETTLED_TAU:g} after the label"
    )
    lm = sub.add_parser("limits", help=f"fit and write the limits (default {LIMITS.name})")
    lm.add_argument("--root", type=Path, default=ROOT, help="where the settings' sweeps live")
    lm.add_argument("--out", type=Path, default=LIMITS, help="the JSON file to write")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    if args.step == "compute":
        compute(args.seeds, design=not args.check_only, check=not args.no_check, root=args.root)
    elif args.step == "summary":
        print("\n".join(summary(root=args.root)))
    elif args.step == "independent":
        if args.compute:
            compute_independent(args.seeds, root=args.root, settled=args.settled)
        print("\n".join(independent_table(root=args.root, settled=args.settled)))
    elif args.step == "limits":
        write_limits(root=args.root, out=args.out)
    else:
        print("\n".join(table(root=args.root)))


if __name__ == "__main__":
    main()
