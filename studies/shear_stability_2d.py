"""Where the free shear state stops being stable in 2D (the paper's second open
question, Sec. V): the spectrum of the 2D equations about the 1D shear state.

The 1D shear state (Newton, spectral, N points) embedded in the square 2D box, constant
along the bands, is a steady state of the 2D spectral discretisation of
``evolve --geometry 2d`` (its 2D rate vanishes to round-off).  The Jacobian of that
rate gives the whole spectrum in s units
(:func:`ns_granular.navier_stokes.steady_2d.solve_steady_2d`).  The state does not vary
along y, so every eigenvector is a single Fourier mode :math:`e^{i m k_m y}` along the
bands: ``m`` is reported with the leading eigenvalue, the largest real part among the
modes that are not neutral (translation along x, the conserved total).  ``compute``
scans L/L_c at alpha 0.9, 0.95 and 0.97 and finds where
the leading real part crosses zero (bisection to ``RATIO_TOL``) on two grids, whose
difference is the grid's error, beside the HCS's clustering threshold.

Commands::

    python studies/shear_stability_2d.py compute      # about 10 minutes
    python studies/shear_stability_2d.py table        # seconds

Data: ``docs/data/shear_stability_2d.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path
from typing import Any

from ns_granular.core.io import provenance, write_json
from ns_granular.core.scene import Scene
from ns_granular.navier_stokes.steady_2d import Steady2DConfig, solve_steady_2d

ALPHAS = (0.9, 0.95, 0.97)
GRIDS = (15, 21)
#: The scan's box sizes, and the bisection's tolerance on the crossing.
RATIOS = (1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8)
RATIO_TOL = 2e-3
OUT = Path("docs/data/shear_stability_2d.json")
#: The boundary as ``solve`` reads it (``export``).
PACKAGE_TABLE = Path("src/ns_granular/data/shear_stability_2d.json")
#: No figure: ``table`` prints the boundary.
FIGURE_FILES: tuple[str, ...] = ()


def spectrum(alpha: float, ratio: float, grid: int) -> dict[str, Any]:
    """The leading non-neutral eigenvalue of the 2D equations about the 1D shear state,
    its mode number along the bands, the neutral count and the 2D residual
    (:func:`ns_granular.navier_stokes.steady_2d.solve_steady_2d`)."""
    scene = Scene(alpha, 2, L_over_Lc=ratio)
    res = solve_steady_2d(Steady2DConfig(scene, state="shear", grid=grid, error_estimate=False))
    if not res.success:
        return {"ratio": ratio, "message": res.message}
    return {
        "ratio": ratio,
        "leading_real": res.values["leading_eigenvalue"],
        "leading_imag": res.extra["leading_frequency"],
        "leading_m": res.extra["leading_m"],
        "neutral": res.extra["neutral_modes"],
        "residual_2d": res.extra["residual"],
    }


def crossing(alpha: float, grid: int, lo: float, hi: float, tol: float = RATIO_TOL) -> float:
    """Bisection of the leading real part's zero between a stable ``lo`` and an
    unstable ``hi``."""
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if spectrum(alpha, mid, grid)["leading_real"] > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def compute(
    out: Path,
    alphas: tuple[float, ...],
    grids: tuple[int, ...],
    ratios: tuple[float, ...],
    tol: float = RATIO_TOL,
) -> dict[str, Any]:
    rows: list[dict[str, Any]] = []
    for alpha in alphas:
        for grid in grids:
            t0 = time.perf_counter()
            scan = [spectrum(alpha, r, grid) for r in ratios]
            stable = [s["ratio"] for s in scan if s.get("leading_real", 1) < 0]
            unstable = [s["ratio"] for s in scan if s.get("leading_real", -1) > 0]
            boundary = None
            mode: dict[str, Any] = {}
            if stable and unstable and max(stable) < min(unstable):
                boundary = crossing(alpha, grid, max(stable), min(unstable), tol)
                at = spectrum(alpha, boundary, grid)
                mode = {"m": at["leading_m"], "frequency": at["leading_imag"]}
            rows.append(
                {
                    "alpha": alpha,
                    "grid": grid,
                    "scan": scan,
                    "boundary": boundary,
                    "mode": mode,
                    "clustering_ratio": Scene(alpha, 2, L_over_Lc=1.1).clustering_ratio,
                }
            )
            logging.info(
                "alpha %g, %d points: boundary %s %s (%.0f s)",
                alpha,
                grid,
                boundary,
                mode,
                time.perf_counter() - t0,
            )
    payload = {"rows": rows, **provenance("studies/shear_stability_2d.py compute")}
    write_json(out, payload)
    return payload


def export(data: Path, out: Path) -> dict[str, Any]:
    """The finest grid's boundary by alpha, with the grids' difference, for
    :func:`ns_granular.core.accuracy.stability_ratio`."""
    rows = json.loads(data.read_text())["rows"]
    alphas = sorted({r["alpha"] for r in rows})
    table_rows = []
    for a in alphas:
        by_grid = sorted((r for r in rows if r["alpha"] == a), key=lambda r: r["grid"])
        table_rows.append(
            {
                "alpha": a,
                "boundary": by_grid[-1]["boundary"],
                "grid_difference": abs(by_grid[-1]["boundary"] - by_grid[0]["boundary"]),
                "mode": by_grid[-1]["mode"],
            }
        )
    payload = {
        "description": "L/L_c at which the 1D free shear state of hard disks (granular "
        "coefficients, square box) becomes unstable in 2D, by alpha; bisection "
        f"resolution {RATIO_TOL}",
        "dim": 2,
        "coefficients": "granular",
        "ratio_tolerance": RATIO_TOL,
        "rows": table_rows,
        **provenance("studies/shear_stability_2d.py export"),
    }
    write_json(out, payload)
    return payload


def table(data: Path) -> list[str]:
    rows = json.loads(data.read_text())["rows"]
    lines = ["alpha  points  boundary L/L_c  mode m  frequency (per s)  HCS clustering L/L_c"]
    for r in rows:
        b = "none" if r["boundary"] is None else f"{r['boundary']:.3f}"
        m = r["mode"]
        lines.append(
            f"{r['alpha']:<6g} {r['grid']:>6}  {b:>14}  {m.get('m', '-')!s:>6}  "
            f"{m.get('frequency', float('nan')):>17.4f}  {r['clustering_ratio']:>20.3f}"
        )
    return lines


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compute", help="the spectra and the boundary")
    c.add_argument("--out", type=Path, default=OUT)
    c.add_argument("--alphas", type=float, nargs="+", default=list(ALPHAS))
    c.add_argument("--grids", type=int, nargs="+", default=list(GRIDS))
    c.add_argument("--ratios", type=float, nargs="+", default=list(RATIOS))
    c.add_argument("--ratio-tol", type=float, default=RATIO_TOL, dest="tol")
    t = sub.add_parser("table", help="the boundary by alpha and grid")
    t.add_argument("--data", type=Path, default=OUT)
    e = sub.add_parser("export", help="the finest grid's boundary, for solve's refusals")
    e.add_argument("--data", type=Path, default=OUT)
    e.add_argument("--out", type=Path, default=PACKAGE_TABLE)
    args = p.parse_args(argv)
    if args.cmd == "compute":
        compute(args.out, tuple(args.alphas), tuple(args.grids), tuple(args.ratios), args.tol)
    elif args.cmd == "export":
        export(args.data, args.out)
    else:
        print("\n".join(table(args.data)))


if __name__ == "__main__":
    main()
