"""Model error of the analytic theories against full Navier-Stokes, for `ns_granular.app.solve`.

For each alpha, d and L/L_c on a grid, the paper's small-amplitude theory (eqs.
3.19-3.26) and the consistent weakly nonlinear theory are compared with the Newton
solution of the full 1D Navier-Stokes equations (spectral, 25 points: numerical error
below 1e-9, far below every model error here).  The relative error of A_n, A_T, omega~
and the cooling ratio is stored, with its provenance, in
``src/ns_granular/data/model_error.nc``, which :mod:`ns_granular.app.solve` interpolates
(and calls "unknown" outside the grid).  The grid stops below the clustering threshold
and where the theory's A reaches 0.3.

Expected runtime: about 1 minute (2 cores).

Commands::

    python studies/model_error.py compute --out src/ns_granular/data/model_error.nc
    python studies/model_error.py compute --quick --out out/model_error.nc   # smoke
"""

from __future__ import annotations

import argparse
import logging
from datetime import UTC, datetime

import numpy as np
import xarray as xr

from ns_granular import __version__
from ns_granular.core.io import write_dataset
from ns_granular.core.scene import Scene
from ns_granular.core.theory import free_shear_state, weakly_nonlinear_shear_state
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

ALPHAS = (0.99, 0.97, 0.95, 0.9, 0.8, 0.7, 0.5)
RATIOS = (1.001, 1.005, 1.01, 1.02, 1.05, 1.1, 1.15, 1.2, 1.3, 1.4, 1.5, 1.7, 2.0)
OBSERVABLES = ("A_n", "A_T", "omega_tilde", "cooling_ratio")
THEORIES = ("paper", "wnl")
#: Newton points: spectral at 25 points is at round-off for these states.
NEWTON_POINTS = 25
#: Largest theory amplitude tabulated (beyond it the small-amplitude theory is moot).
MAX_AMPLITUDE = 0.3


def _theory_values(name: str, alpha: float, dim: int, R: float) -> dict[str, float]:
    if name == "paper":
        t = free_shear_state(alpha, dim, L_over_Lc=R)
        return {
            "A_n": t.A,
            "A_T": t.A,
            "omega_tilde": t.omega_tilde,
            "cooling_ratio": t.cooling_ratio,
        }
    w = weakly_nonlinear_shear_state(alpha, dim, L_over_Lc=R)
    return {"A_n": w.A, "A_T": w.A, "omega_tilde": w.omega_tilde, "cooling_ratio": w.cooling_ratio}


def compute(alphas: list[float], ratios: list[float], out: str) -> None:
    dims = (2, 3)
    err = np.full((len(THEORIES), len(OBSERVABLES), len(alphas), len(dims), len(ratios)), np.nan)
    for ia, alpha in enumerate(alphas):
        for idim, dim in enumerate(dims):
            gas = Scene(alpha, dim)
            for ir, R in enumerate(ratios):
                if gas.clustering_ratio is not None and R >= gas.clustering_ratio:
                    continue
                try:
                    paper = _theory_values("paper", alpha, dim, R)
                    if paper["A_n"] > MAX_AMPLITUDE:
                        continue
                    res = solve_steady(
                        SteadyConfig(
                            gas.with_box(L_over_Lc=R), grid=NEWTON_POINTS, error_estimate=False
                        )
                    )
                except ValueError as exc:
                    logging.info("skipped alpha %g d %d R %g: %s", alpha, dim, R, exc)
                    continue
                if not res.success:
                    logging.info("skipped alpha %g d %d R %g: %s", alpha, dim, R, res.message)
                    continue
                ns = res.values
                for it, name in enumerate(THEORIES):
                    th = _theory_values(name, alpha, dim, R)
                    for io, key in enumerate(OBSERVABLES):
                        err[it, io, ia, idim, ir] = abs(th[key] / ns[key] - 1)
    ds = xr.Dataset(
        {"relative_error": (("theory", "observable", "alpha", "dim", "L_over_Lc"), err)},
        coords={
            "theory": list(THEORIES),
            "observable": list(OBSERVABLES),
            "alpha": list(alphas),
            "dim": list(dims),
            "L_over_Lc": list(ratios),
        },
        attrs={
            "reference": f"full Navier-Stokes, Newton, spectral, {NEWTON_POINTS} points",
            "script": "studies/model_error.py",
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "ns_granular_version": __version__,
            "max_amplitude": MAX_AMPLITUDE,
        },
    )
    ds["relative_error"].attrs.update(
        units="1", long_name="|theory / Navier-Stokes - 1|, NaN where not computed"
    )
    write_dataset(ds, out)
    logging.info("wrote %s (%d of %d cells computed)", out, int(np.isfinite(err).sum()), err.size)


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--quick", action="store_true", help="a 2 x 3 grid (smoke test)")
    c.add_argument("--out", default="src/ns_granular/data/model_error.nc")
    args = p.parse_args(argv)
    alphas, ratios = (list(ALPHAS), list(RATIOS))
    if args.quick:
        alphas, ratios = [0.95, 0.9], [1.05, 1.1, 1.2]
    compute(alphas, ratios, args.out)


if __name__ == "__main__":
    main()
