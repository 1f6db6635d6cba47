"""The extremes matrix of ``solve``: every model at the edges of the parameter space.

alpha in {0.99, 0.95, 0.7, 0.5, 0.3}, L/L_c in {0.95, 1.001, 1.01, 1.3, 1.7, 2.5},
d = 2 and 3, every model of :data:`ns_granular.app.models.MODELS` at the ``fast`` fidelity,
each within a wall-time budget.  Every cell must end in one of three ways:

* ``result``: values with a finite numerical error estimate (no NaN value);
* ``refused``: a clear refusal that says why (no shear state below L_c, the 1D ansatz
  above the clustering threshold, A >= 1 for a theory, a DSMC over its budget, ...);
* ``failed``: a diagnosed numerical failure (which guard fired, and where).

Anything else (a NaN value, a traceback of another kind, a run over its budget) is a
defect, counted in ``defects``.

Honesty: each result's claimed error of A_n is checked against the true one, measured
against Newton on 41 spectral points (the exact Navier-Stokes state to about 1e-10):
the numerical claim of a Navier-Stokes model, the whole claim (the theory's model error
against Navier-Stokes) of a theory.  The DSMC's claims are not checked (no more complete
description is available here).  The fraction of honest claims is in the table.

    python studies/extremes_matrix.py compute --out docs/data/extremes_matrix.nc  # ~15 min
    python studies/extremes_matrix.py table docs/data/extremes_matrix.nc
    python studies/extremes_matrix.py compute --quick --out /tmp/x.nc              # seconds
"""

from __future__ import annotations

import argparse
import logging
import math
import re
import time
from pathlib import Path

import numpy as np
import xarray as xr

from ns_granular.app.solve import MODELS, SolveRefused, solve
from ns_granular.core.io import read_dataset, write_dataset
from ns_granular.core.scene import Scene
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

ALPHAS = (0.99, 0.95, 0.7, 0.5, 0.3)
RATIOS = (0.95, 1.001, 1.01, 1.3, 1.7, 2.5)
DIMS = (2, 3)
#: Wall-time budget of one cell (s), and the slack allowed over it (py-pde checks its
#: budget between steps, Newton between iterations).
BUDGET_S = 60.0
SLACK = 1.5
#: The errors a refusal or a diagnosed failure may raise: ValueError (SolveRefused,
#: refusals of bad scenes, theories past their range), RuntimeError (NewtonError,
#: SimulationBlowUp, runs that did not converge).
EXPECTED = (ValueError, RuntimeError)
#: Newton's grid for the true error (spectral: the grid error is about 1e-10 there).
REFERENCE_GRID = 41
#: Claims are compared with this absolute slack (round-off of A_n).
ROUNDOFF = 1e-12
#: The models whose claim is the numerical error of the Navier-Stokes equations, and
#: the theories, whose claim includes their model error against them.
NAVIER_STOKES = ("newton", "evolve-1d", "evolve-2d")
THEORIES = ("paper", "wnl")
#: The fraction of honest claims the matrix must reach.
HONEST_FRACTION = 0.9


#: A number in a message (masked when messages are grouped by kind).
NUMBER = re.compile(r"np\.float64\([^)]*\)|(?<![A-Za-z])[-+]?\d+(\.\d*)?(e[-+]?\d+)?(?![A-Za-z])")
#: What a diagnosed numerical failure says (a refusal says why the model does not apply).
FAILURE_MARKS = ("did not reach", "Newton", "BlowUp", "blew up", "stopped at")


def refusal_outcome(reason: str) -> str:
    """``failed`` when the reason names a numerical guard (NewtonError, a blow-up, no
    steady state), else ``refused``."""
    return "failed" if any(mark in reason for mark in FAILURE_MARKS) else "refused"


def run_cell(alpha: float, ratio: float, dim: int, model: str) -> dict:
    t0 = time.perf_counter()
    out = {
        "outcome": "",
        "message": "",
        "A_n": math.nan,
        "A_n_error": math.nan,
        "A_n_model_error": math.nan,
    }
    try:
        scene = Scene(alpha, dim, L_over_Lc=ratio)
        res = solve(scene, model=model, fidelity="fast", budget_s=BUDGET_S, observables=("A_n",))
    except SolveRefused as err:
        reason = str(err).split("within the request: ", 1)[-1]
        out.update(outcome=refusal_outcome(reason), message=reason)
    except EXPECTED as err:
        message = f"{type(err).__name__}: {err}"
        out.update(outcome=refusal_outcome(message), message=message)
    else:
        value, error = float(res.values["A_n"]), float(res.errors["A_n"])
        ok = math.isfinite(value) and math.isfinite(error)
        out.update(
            outcome="result" if ok else "defect",
            A_n=value,
            A_n_error=error,
            A_n_model_error=float(res.model_errors["A_n"]),
            message=res.message if ok else f"non-finite value or error: {value}, {error}",
        )
    out["wall_s"] = time.perf_counter() - t0
    if out["wall_s"] > SLACK * BUDGET_S:
        out["message"] += f" [over budget: {out['wall_s']:.0f} s]"
        out["outcome"] = "defect"
    return out


def reference_A_n(alpha: float, ratio: float, dim: int) -> float:
    """A_n of the exact 1D Navier-Stokes state (Newton, :data:`REFERENCE_GRID` points);
    NaN where Newton does not answer (no shear state, past the threshold, no convergence)."""
    try:
        res = solve_steady(SteadyConfig(Scene(alpha, dim, L_over_Lc=ratio), grid=REFERENCE_GRID))
    except EXPECTED:
        return math.nan
    return float(res.values["A_n"]) if res.success else math.nan


def honest(model: str, value: float, error: float, model_error: float, ref: float) -> bool | None:
    """Whether a claim bounds the true error (None: not checked)."""
    if not (math.isfinite(value) and math.isfinite(ref)):
        return None
    if model in NAVIER_STOKES:
        claimed = error
    elif model in THEORIES:
        claimed = error + model_error
    else:
        return None
    if not math.isfinite(claimed):
        return None
    return abs(value - ref) <= claimed + ROUNDOFF


def honesty(ds: xr.Dataset) -> tuple[int, int]:
    """(honest claims, checked claims) over the matrix's results."""
    good = checked = 0
    for idx in np.ndindex(ds["outcome"].shape):
        if ds["outcome"].values[idx] != "result":
            continue
        ok = honest(
            str(ds["model"].values[idx[3]]),
            float(ds["A_n"].values[idx]),
            float(ds["A_n_error"].values[idx]),
            float(ds["A_n_model_error"].values[idx]),
            float(ds["A_n_reference"].values[idx[:3]]),
        )
        if ok is not None:
            checked += 1
            good += ok
    return good, checked


def compute(alphas, ratios, dims, models, out: Path | None = None) -> xr.Dataset:
    """Run every cell; with ``out``, the table so far is written after each alpha and
    cells already in ``out`` are not run again (a killed study resumes)."""
    shape = (len(alphas), len(ratios), len(dims), len(models))
    outcome = np.full(shape, "", dtype="U8")
    message = np.full(shape, "", dtype="U400")
    a_n = np.full(shape, np.nan)
    err = np.full(shape, np.nan)
    model_err = np.full(shape, np.nan)
    wall = np.full(shape, np.nan)
    ref = np.full(shape[:3], np.nan)
    done = read_dataset(out) if out is not None and out.exists() else None

    def snapshot() -> xr.Dataset:
        arrays = (outcome, message, a_n, err, model_err, wall, ref)
        return _dataset(alphas, ratios, dims, models, *arrays)

    for i, a in enumerate(alphas):
        for j, r in enumerate(ratios):
            for k, d in enumerate(dims):
                ref[i, j, k] = reference_A_n(a, r, d)
                for m, model in enumerate(models):
                    idx = (i, j, k, m)
                    old = _cell(done, a, r, d, model)
                    cell = old if old is not None else run_cell(a, r, d, model)
                    outcome[idx], message[idx] = cell["outcome"], cell["message"][:400]
                    a_n[idx], err[idx], wall[idx] = cell["A_n"], cell["A_n_error"], cell["wall_s"]
                    model_err[idx] = cell["A_n_model_error"]
                    logging.info(
                        "alpha %g R %g d %d %s: %s (%.1f s) %s",
                        a,
                        r,
                        d,
                        model,
                        cell["outcome"],
                        cell["wall_s"],
                        cell["message"][:120],
                    )
        if out is not None:
            write_dataset(snapshot(), out)
    return snapshot()


def _cell(done: xr.Dataset | None, a: float, r: float, d: int, model: str) -> dict | None:
    """The cell as an earlier (killed) run recorded it, or None."""
    if done is None:
        return None
    try:
        old = done.sel(alpha=a, L_over_Lc=r, dim=d, model=model)
    except KeyError:
        return None
    if not str(old["outcome"].values):
        return None
    keys = ("outcome", "message", "A_n", "A_n_error", "A_n_model_error", "wall_s")
    cell = {k: old[k].values.item() if k in old else math.nan for k in keys}
    if cell["outcome"] in ("refused", "failed"):
        cell["outcome"] = refusal_outcome(cell["message"])  # as run_cell classifies today
    return cell


def _dataset(
    alphas, ratios, dims, models, outcome, message, a_n, err, model_err, wall, ref
) -> xr.Dataset:
    dims_ = ("alpha", "L_over_Lc", "dim", "model")
    return xr.Dataset(
        {
            "outcome": (dims_, outcome),
            "message": (dims_, message),
            "A_n": (dims_, a_n),
            "A_n_error": (dims_, err, {"long_name": "numerical error of A_n (absolute)"}),
            "A_n_model_error": (dims_, model_err, {"long_name": "model error of A_n (absolute)"}),
            "wall_s": (dims_, wall),
            "A_n_reference": (
                dims_[:3],
                ref,
                {"long_name": f"A_n of Newton on {REFERENCE_GRID} spectral points"},
            ),
        },
        coords={
            "alpha": list(alphas),
            "L_over_Lc": list(ratios),
            "dim": list(dims),
            "model": list(models),
        },
        attrs={"budget_s": BUDGET_S, "script": "studies/extremes_matrix.py compute"},
    )


def table(ds: xr.Dataset) -> list[str]:
    """Counts per model, and one line per kind of refusal or failure."""
    o_all = ds["outcome"].values.ravel()
    run = int(np.sum(o_all != ""))
    head = [
        f"{run} of {o_all.size} cells run (budget {ds.attrs.get('budget_s', BUDGET_S):g} s each).",
    ]
    if "A_n_reference" in ds:
        good, checked = honesty(ds)
        head.append(
            f"Honest A_n error claims: {good} of {checked} checked results "
            f"({good / max(checked, 1):.0%}; against Newton on {REFERENCE_GRID} points)."
        )
    head.append("")
    lines = [
        *head,
        "| model | result | refused | failed | defect | slowest s |",
        "|---|---|---|---|---|---|",
    ]
    for model in ds["model"].values:
        o = ds["outcome"].sel(model=model).values.ravel()
        w = ds["wall_s"].sel(model=model).values
        counts = [int(np.sum(o == k)) for k in ("result", "refused", "failed", "defect")]
        lines.append(f"| {model} | " + " | ".join(map(str, counts)) + f" | {np.nanmax(w):.1f} |")
    reasons: dict[str, int] = {}
    for o, msg in zip(ds["outcome"].values.ravel(), ds["message"].values.ravel(), strict=True):
        if o in ("refused", "failed", "defect"):
            # one line per kind: the numbers (values, cells, times) masked
            key = f"{o}: {NUMBER.sub('#', str(msg).split(';')[0])[:110]}"
            reasons[key] = reasons.get(key, 0) + 1
    lines.append("")
    lines.append("| count | outcome: first reason |")
    lines.append("|---|---|")
    lines += [f"| {n} | {k} |" for k, n in sorted(reasons.items(), key=lambda kv: -kv[1])[:25]]
    return lines


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--out", type=Path, required=True)
    c.add_argument("--quick", action="store_true", help="two alphas, three L/L_c, d = 2")
    t = sub.add_parser("table")
    t.add_argument("data", type=Path)
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    logging.getLogger("ns_granular").setLevel(logging.ERROR)
    logging.getLogger("dsmc").setLevel(logging.ERROR)
    if args.step == "compute":
        if args.quick:
            ds = compute((0.95, 0.3), (0.95, 1.3, 2.5), (2,), ("paper", "wnl", "newton"))
        else:
            ds = compute(ALPHAS, RATIOS, DIMS, tuple(MODELS), args.out)
        write_dataset(ds, args.out)
        print(f"wrote {args.out}")
    else:
        print("\n".join(table(read_dataset(args.data))))


if __name__ == "__main__":
    main()
