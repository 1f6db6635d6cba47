r"""How accurate each description is: the measured model errors and the fidelity presets.

The data, in ``ns_granular/data``, were measured by the studies named below and are
read on first use:

* ``model_error.nc`` (``studies/model_error.py``): the relative error of the two
  theories against full Navier-Stokes over (theory, observable, alpha, d, L/L_c);
* ``ns_vs_dsmc.json`` and ``kinetic_vs_dsmc.json`` (``studies/fig4_7_dsmc.py``,
  ``studies/kinetic_vs_dsmc.py``): Navier-Stokes' and the kinetic model's relative
  error against the DSMC where the DSMC measured them;
* ``fidelity.json`` (the benchmarks): each Navier-Stokes model's grid, error and cost by
  fidelity.

The data hold errors relative to the more complete description,
:math:`e = |x/x_{ref} - 1|`; the absolute bound of a value is
:math:`e|x|/(1 - e)` (:func:`bound_from_relative`).  Where an error was not measured it
is NaN, "unknown": no claim is made.
"""

from __future__ import annotations

import json
import math
from functools import cache
from importlib import resources
from typing import Any

import numpy as np
import xarray as xr

from ns_granular.core.scene import Scene

__all__ = [
    "MEASURED_COEFFICIENTS",
    "bound_from_relative",
    "kinetic_model_error",
    "ns_model_error",
    "presets",
    "stability_ratio",
    "theory_model_error",
]


@cache
def _theory_table() -> xr.Dataset:
    path = resources.files("ns_granular") / "data" / "model_error.nc"
    with resources.as_file(path) as p, xr.open_dataset(p, engine="h5netcdf") as ds:
        return ds.load()


@cache
def presets() -> dict[str, dict[str, dict[str, float]]]:
    """The fidelity presets by model and fidelity (``grid``, ``relative_error``, ``cost_s``)."""
    path = resources.files("ns_granular") / "data" / "fidelity.json"
    return dict(json.loads(path.read_text())["models"])


@cache
def _dsmc_points(name: str = "ns_vs_dsmc.json") -> list[dict[str, Any]]:
    """The measured model errors against the DSMC in ``data/<name>``."""
    path = resources.files("ns_granular") / "data" / name
    return list(json.loads(path.read_text())["points"])


def _bracket(grid: np.ndarray, x: float) -> list[int] | None:
    """Indices of the grid values around ``x`` (one if it is on the grid), or None."""
    if x < grid[0] - 1e-12 or x > grid[-1] + 1e-12:
        return None
    hit = np.flatnonzero(np.isclose(grid, x, rtol=0, atol=1e-12))
    if hit.size:
        return [int(hit[0])]
    i = int(np.searchsorted(grid, x))
    return [i - 1, i]


def theory_model_error(theory: str, scene: Scene, observable: str) -> float:
    """Relative model error of a theory against full Navier-Stokes (NaN: not measured).

    The largest tabulated value of the grid cell around (alpha, L/L_c) at the scene's
    dimension: conservative between grid points, unknown outside the grid.
    """
    table = _theory_table()
    if scene.dim not in table["dim"].values or observable not in table["observable"].values:
        return math.nan
    ia = _bracket(np.asarray(table["alpha"].values[::-1]), scene.alpha)  # ascending
    ir = _bracket(np.asarray(table["L_over_Lc"].values), scene.ratio())
    if ia is None or ir is None:
        return math.nan
    n_alpha = table.sizes["alpha"]
    block = table["relative_error"].sel(theory=theory, observable=observable, dim=scene.dim)
    values = block.values[np.ix_([n_alpha - 1 - i for i in ia], ir)]
    return float(np.max(values)) if np.all(np.isfinite(values)) else math.nan


def ns_model_error(scene: Scene, observable: str) -> float:
    """Relative model error of Navier-Stokes against the DSMC (NaN: not measured here).

    At a measured point (within its L/L_c tolerance) its value; between two measured
    points of the same alpha and d, the larger of the two; elsewhere unknown.
    """
    return _measured_error("ns_vs_dsmc.json", scene, observable)


def kinetic_model_error(scene: Scene, observable: str) -> float:
    """Relative model error of the kinetic model against the DSMC, as
    :func:`ns_model_error` does it (NaN: not measured here)."""
    return _measured_error("kinetic_vs_dsmc.json", scene, observable)


def _measured_error(name: str, scene: Scene, observable: str) -> float:
    R = scene.ratio()
    same = [
        p
        for p in _dsmc_points(name)
        if math.isclose(p["alpha"], scene.alpha, abs_tol=1e-9)
        and p["dim"] == scene.dim
        and observable in p["relative_error"]
    ]
    for p in same:
        if abs(p["L_over_Lc"] - R) <= p["L_over_Lc_tolerance"]:
            return float(p["relative_error"][observable])
    below = [p for p in same if p["L_over_Lc"] < R]
    above = [p for p in same if p["L_over_Lc"] > R]
    if not below or not above:
        return math.nan
    lo = max(below, key=lambda p: p["L_over_Lc"])
    hi = min(above, key=lambda p: p["L_over_Lc"])
    return float(max(lo["relative_error"][observable], hi["relative_error"][observable]))


def bound_from_relative(relative: float, value: float) -> float:
    """The absolute error bound of ``value`` from its relative error against a reference.

    The model-error data hold ``e = |value / reference - 1|``, relative to the more
    complete description, whose value a caller does not have.  Since
    ``|reference| <= |value| / (1 - e)``, ``|value - reference| <= e |value| / (1 - e)``
    (infinite for ``e >= 1``; NaN stays unknown).
    """
    if not math.isfinite(relative):
        return math.nan
    return relative * abs(value) / (1.0 - relative) if relative < 1.0 else math.inf


#: The transport-coefficient set of every model-error table (the hard particles').
MEASURED_COEFFICIENTS = "granular"


def measured_bound(scene: Scene, relative: float, value: float) -> float:
    """The absolute model error of ``value`` from a measured relative error; unknown
    (NaN) for a scene whose coefficient set is not the one the tables were measured
    with (:data:`MEASURED_COEFFICIENTS`)."""
    if scene.coefficients != MEASURED_COEFFICIENTS:
        return math.nan
    return bound_from_relative(relative, value)


@cache
def _stability_table() -> dict[str, Any]:
    path = resources.files("ns_granular") / "data" / "shear_stability_2d.json"
    return dict(json.loads(path.read_text()))


def stability_ratio(scene: Scene) -> float | None:
    """L/L_c above which the 1D shear state is unstable in 2D (``data/shear_stability_2d.json``,
    ``studies/shear_stability_2d.py``), or None where it was not computed (another
    dimension or coefficient set, alpha outside the table).

    Between two tabulated alphas the smaller boundary, less the bisection's resolution
    and the grids' difference: a box is called stable only where both neighbours are.
    """
    table = _stability_table()
    if scene.dim != table["dim"] or scene.coefficients != table["coefficients"]:
        return None
    rows = sorted(table["rows"], key=lambda r: r["alpha"])
    alphas = [r["alpha"] for r in rows]
    if not (alphas[0] - 1e-12 <= scene.alpha <= alphas[-1] + 1e-12):
        return None
    near = [r for r in rows if abs(r["alpha"] - scene.alpha) <= 1e-12]
    if not near:
        i = int(np.searchsorted(alphas, scene.alpha))
        near = rows[i - 1 : i + 1]
    margin = table["ratio_tolerance"]
    return min(float(r["boundary"]) - margin - float(r["grid_difference"]) for r in near)
