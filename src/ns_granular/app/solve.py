r"""Model only what a scene requires: the cheapest description whose error meets ``rtol``.

:func:`solve` answers a question about a :class:`~ns_granular.core.scene.Scene` with one of
the project's descriptions of the free shear state, cheapest first:

=============  ==========================================  =======================
model          what                                        cost (this machine)
=============  ==========================================  =======================
``paper``      the paper's small-amplitude theory          microseconds
``wnl``        the consistent weakly nonlinear theory      microseconds
``newton``     full 1D Navier-Stokes, Newton (spectral)    0.03-0.06 s
``evolve-1d``  1D time integration from HCS + noise        about 4 s
``evolve-2d``  2D time integration                         about 10 s
``kinetic``    the Shakhov kinetic model, deterministic    about 5-40 s
``dsmc``       the DSMC shear-state measurement            minutes (planned)
=============  ==========================================  =======================

Each answer carries two errors per observable, kept apart (absolute, in the
observable's units):

* the **numerical error**, how far the result is from the exact solution of the
  model's own equations (zero for the closed-form theories, the grid estimate of
  :mod:`ns_granular.navier_stokes.newton` for Navier-Stokes; for the DSMC, whose seeds
  are planned from the request and whose cost is refused when over the budget, the
  ensemble standard error plus the error bound of its correction to the Boltzmann
  limit where that was measured (:func:`dsmc_correction`), elsewhere its
  discretisation-bias bound);
* the **model error**, how far the model's exact solution is from the next more
  complete description: for the theories, full Navier-Stokes, from the table
  ``data/model_error.nc`` (``studies/model_error.py``), the largest value of the
  surrounding grid cell, plus Navier-Stokes' own error where the DSMC measured it; for
  Navier-Stokes, the DSMC, from ``data/ns_vs_dsmc.json``, known only where the DSMC
  measured it (between two measured L/L_c of one alpha, the larger); for the kinetic
  model the same from ``data/kinetic_vs_dsmc.json`` (``studies/kinetic_vs_dsmc.py``);
  for the DSMC, zero (it is the most complete description here).  Where it was not
  measured it is NaN ("unknown") and no claim is made: a model with an unknown error
  is never chosen for an ``rtol`` request.  The data hold errors relative to the more
  complete description,
  :math:`e = |x/x_{ref} - 1|`; the absolute bound reported is
  :math:`e|x|/(1 - e)` (:func:`bound_from_relative`).

The 1D models refuse above the clustering threshold, and wherever
:math:`\kappa^* \le \mu^*` (the HCS clusters at every length).  ``options`` sets an
explicitly named model's configuration over its fidelity preset.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import Any

import numpy as np
import xarray as xr

from ns_granular.core.io import metadata
from ns_granular.core.names import (
    ASK_NAMES,
    FIDELITY_NAMES,
    SHEAR_OBSERVABLE_NAMES,
    SOLVE_DEFAULT_OBSERVABLES,
    SOLVE_MODEL_NAMES,
    SOLVE_OBSERVABLE_NAMES,
)
from ns_granular.core.registry import lookup, registry
from ns_granular.core.results import ERROR_KEYS, RunResult
from ns_granular.core.scene import Scene
from ns_granular.core.validate import ParameterError

__all__ = [
    "ASKS",
    "FIDELITIES",
    "MODELS",
    "MODEL_OPTIONS",
    "SolveRefused",
    "SolveRequest",
    "SolveResult",
    "attach_model_errors",
    "bound_from_relative",
    "solve",
]

#: What can be asked: the steady observables, their time series, 2D fields.
ASKS = ASK_NAMES
#: Observables checked against ``rtol`` unless others are named.
DEFAULT_OBSERVABLES = SOLVE_DEFAULT_OBSERVABLES
#: Fidelity presets of the Navier-Stokes models (``data/fidelity.json``: points, the
#: measured error and cost, from the benchmarks).
FIDELITIES = FIDELITY_NAMES


class SolveRefused(ValueError):
    """No model can answer the question within the request; the reasons say why."""


@dataclass(frozen=True)
class ModelSpec:
    """A description of the free shear state that :func:`solve` can choose."""

    name: str
    cost_s: float
    asks: tuple[str, ...]
    one_dimensional: bool
    #: The observables it reports (the normal stresses only beyond Navier-Stokes).
    reports: tuple[str, ...] = SHEAR_OBSERVABLE_NAMES


#: The descriptions, cheapest first (``cost_s``: the measured typical wall time; the
#: Navier-Stokes models' costs per fidelity are in ``data/fidelity.json``).
MODELS: dict[str, ModelSpec] = registry(
    "model",
    SOLVE_MODEL_NAMES,
    {
        m.name: m
        for m in (
            ModelSpec("paper", 1e-5, ("final",), True),
            ModelSpec("wnl", 1e-5, ("final",), True),
            ModelSpec("newton", 0.05, ("final",), True),
            ModelSpec("evolve-1d", 1.5, ("final", "transient"), True),
            ModelSpec("evolve-2d", 3.5, ("final", "transient", "field"), False),
            ModelSpec("kinetic", 20.0, ("final",), True, SOLVE_OBSERVABLE_NAMES),
            # the cost depends on the box and the seeds: dsmc_plan estimates it
            ModelSpec("dsmc", math.nan, ("final",), False, SOLVE_OBSERVABLE_NAMES),
        )
    },
)
#: Share of a budget given to the time integration or the kinetic iteration itself (the
#: compilation, the set-up and the error estimates take the rest).
EVOLVE_BUDGET_SHARE = 0.5
#: Growth times 1/sigma of the shear mode a time integration is given to reach the
#: steady state: ln(A / noise) ~ 5 to grow, and ln(1e9)/2 ~ 10 to settle to the
#: residual tolerance at the relaxation rate 2 sigma.
EVOLVE_GROWTH_TIMES = 20.0
#: Budget of a DSMC answer when none is given, in seconds.
DSMC_DEFAULT_BUDGET_S = 600.0
#: Fewest seeds of a DSMC answer to an rtol request (one seed's error is itself rough).
DSMC_MIN_SEEDS = 2


@dataclass(frozen=True)
class SolveRequest:
    """What :func:`solve` was asked (stored as the result's ``config``)."""

    ask: str
    rtol: float | None
    model: str
    fidelity: str
    budget_s: float | None
    observables: tuple[str, ...]
    options: tuple[tuple[str, Any], ...] = ()


@dataclass(kw_only=True)
class SolveResult(RunResult):
    """The answer of :func:`solve` (the common :class:`~ns_granular.core.results.RunResult`).

    Attributes
    ----------
    model
        The model used.
    why
        Why each cheaper model was rejected, and why this one was chosen.
    inner
        The chosen model's own result (``None`` for the closed-form theories).
    """

    model: str = ""
    why: list[str] = field(default_factory=list)
    inner: RunResult | None = field(default=None)

    def summary(self) -> dict[str, Any]:
        """The common summary, with the model and why."""
        out = super().summary()
        out.update(model=self.model, why=self.why)
        return out


# ------------------------------------------------------------------ model-error data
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


def model_cost(name: str, fidelity: str) -> float:
    """Expected wall time of a model at a fidelity, in seconds."""
    preset = presets().get(name)
    return float(preset[fidelity]["cost_s"]) if preset else MODELS[name].cost_s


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


@cache
def dsmc_calibration() -> dict[str, Any]:
    """The DSMC's settings, speed, per-seed errors and biases by fidelity
    (``data/dsmc_shear.json``, from ``studies/fig4_7_dsmc.py calibrate``)."""
    path = resources.files("ns_granular") / "data" / "dsmc_shear.json"
    return dict(json.loads(path.read_text()))


def dsmc_fidelity_description(fidelity: str) -> str:
    """One line on a DSMC fidelity's settings, its correction to the Boltzmann limit
    and its bias bound elsewhere."""
    cal = dsmc_calibration()
    f = cal["fidelities"][fidelity]
    bias = ", ".join(f"{k} {100 * v:.1f}%" for k, v in f["bias"].items())
    table = cal["correction"]
    corrected = (
        f"corrected to the Boltzmann limit for hard disks at alpha {min(table['alpha']):g}-"
        f"{max(table['alpha']):g}, L/L_c {min(table['L_over_Lc']):g}-"
        f"{max(table['L_over_Lc']):g}; elsewhere discretisation bias bound "
        if _corrects(f)
        else "discretisation bias bound "
    )
    return (
        f"{fidelity}: cells {f['cell_size']:.3g} lambda, dt {f['dt']:g} mean free times, "
        f"{f['per_cell']:g} per cell, {f['seeds']} seed(s); "
        + corrected
        + (bias if bias else "not calibrated")
    )


def _corrects(fidelity: dict[str, Any]) -> bool:
    """Whether the correction table was measured for this fidelity's discretisation."""
    table = dsmc_calibration()["correction"]["discretisation"]
    return all(fidelity[k] == v for k, v in table.items())


#: Relative round-off in L/L_c of a scene built from it, at the correction table's edges.
TABLE_EDGE_RTOL = 1e-9


def dsmc_correction(scene: Scene, fidelity: str) -> dict[str, tuple[float, float]] | None:
    """The relative bias ``b`` of a DSMC fidelity at ``scene`` and the bound of its
    error, per observable that has one (the answer is ``Q / (1 + b)``), or None where
    the table (``studies/fig4_7_dsmc.py correct``) does not cover the scene or the
    fidelity's discretisation.

    Inside the table's grid ``b`` is interpolated bilinearly in alpha and L/L_c; its
    bound is the largest of the cell's corners plus the largest difference between a
    corner's ``b`` and the interpolated one (the interpolation's uncertainty)."""
    table = dsmc_calibration()["correction"]
    if not _corrects(dsmc_calibration()["fidelities"][fidelity]) or scene.dim != table["dim"]:
        return None
    alphas, ratios = np.array(table["alpha"]), np.array(table["L_over_Lc"])
    a, r = scene.alpha, scene.ratio()
    if not (alphas[0] <= a <= alphas[-1]):
        return None
    if not (ratios[0] * (1 - TABLE_EDGE_RTOL) <= r <= ratios[-1] * (1 + TABLE_EDGE_RTOL)):
        return None
    r = float(np.clip(r, ratios[0], ratios[-1]))  # a box's L/L_c carries round-off
    i = int(np.clip(np.searchsorted(alphas, a) - 1, 0, alphas.size - 2))
    j = int(np.clip(np.searchsorted(ratios, r) - 1, 0, ratios.size - 2))
    u = (a - alphas[i]) / (alphas[i + 1] - alphas[i])
    v = (r - ratios[j]) / (ratios[j + 1] - ratios[j])
    weights = {(0, 0): (1 - u) * (1 - v), (1, 0): u * (1 - v), (0, 1): (1 - u) * v, (1, 1): u * v}
    out = {}
    for key, grid in table["bias"].items():
        corners = {
            c: (grid[i + c[0]][j + c[1]], table["bias_error"][key][i + c[0]][j + c[1]])
            for c, w in weights.items()
            if w > 0
        }
        if any(b is None for b, _ in corners.values()):
            return None
        b = sum(weights[c] * cb for c, (cb, _) in corners.items())
        spread = max(abs(cb - b) for cb, _ in corners.values())
        out[key] = (b, max(ce for _, ce in corners.values()) + spread)
    return out


@dataclass(frozen=True)
class DSMCPlan:
    """Seeds and expected cost of a DSMC answer."""

    seeds: int
    cost_s: float
    per_seed_s: float
    bias: dict[str, float]


def dsmc_plan(
    scene: Scene, fidelity: str, rtol: float | None, observables: tuple[str, ...]
) -> DSMCPlan:
    """Plan a DSMC answer: seeds ``(per-seed error / (rtol - bias))^2`` (at least
    :data:`DSMC_MIN_SEEDS` for an rtol request; the fidelity's own without one) and the
    expected wall time from the calibrated speed.  ``bias`` is the error bound of the
    correction to the Boltzmann limit where :func:`dsmc_correction` covers the scene,
    the fidelity's bias bound elsewhere.  Raises ValueError (a reason) when it alone
    exceeds rtol."""
    cal = dsmc_calibration()
    f = cal["fidelities"][fidelity]
    biases = dsmc_bias(scene, fidelity)
    bias = {k: biases.get(k, (0.0, math.nan))[1] for k in observables}
    seeds = int(f["seeds"])
    if rtol is not None:
        unknown = [k for k in observables if not math.isfinite(bias[k])]
        if unknown:
            msg = f"its {fidelity} bias of {', '.join(unknown)} is not calibrated"
            raise ValueError(msg)
        worst = max(observables, key=lambda k: bias[k])
        if bias[worst] >= rtol:
            msg = (
                f"its {fidelity} discretisation bias of {worst}, {bias[worst]:.2g}, "
                f"exceeds rtol {rtol:g}"
            )
            raise ValueError(msg)
        per_seed = cal["per_seed_relative_stderr"]
        need = max((float(per_seed[k]) / (rtol - bias[k])) ** 2 for k in observables)
        seeds = max(DSMC_MIN_SEEDS, math.ceil(need))
    window, settle, _ = _dsmc_window(scene, f)
    particles = f["per_cell"] * (scene.box_length() / f["cell_size"]) ** scene.dim
    tau = window + settle
    steps = tau / f["dt"]
    per_seed_s = particles * steps / float(f["particle_steps_per_s"])
    return DSMCPlan(seeds, seeds * per_seed_s, per_seed_s, bias)


def _dsmc_window(scene: Scene, fidelity: dict[str, Any]) -> tuple[float, float, str]:
    """Averaging window, settling time (collisions per particle) and start of a fidelity.

    The DSMC starts from the paper's profiles where they exist.  Where the theory fails
    (its A reaches 1, or the density mode at 2 k_m is unstable) it starts from the
    homogeneous gas, the paper's own start, and settles longer by the protocol's ratio.
    """
    from dsmc.shear import SETTLE_RELAXATIONS, relaxation_tau

    relax = relaxation_tau(scene)
    window = max(fidelity["min_window"], fidelity["window_relaxations"] * relax)
    settle = fidelity["settle_relaxations"] * relax
    if scene.shear_theory is None:
        longer = SETTLE_RELAXATIONS["homogeneous"] / SETTLE_RELAXATIONS["theory"]
        return window, settle * longer, "homogeneous"
    return window, settle, "theory"


def _run_dsmc(
    scene: Scene, fidelity: str, plan: DSMCPlan, budget_s: float, progress: bool = False
) -> tuple[dict, dict, Any]:
    from dsmc.core import DSMCConfig
    from dsmc.shear import ShearConfig, measure_shear

    f = dsmc_calibration()["fidelities"][fidelity]
    dsmc = DSMCConfig.from_per_cell(scene, f["per_cell"], cell_size=f["cell_size"], dt=f["dt"])
    window, settle, start = _dsmc_window(scene, f)
    # a seed that does not reach and hold the shear state stops when the budget is spent
    tau_max = (window + settle) * max(1.0, budget_s / plan.cost_s)
    cfg = ShearConfig(dsmc, initial=start, window=window, settle=settle, tau_max=tau_max)
    # and no seed runs past its share of the budget, whatever the machine's speed
    res = measure_shear(
        cfg, seeds=plan.seeds, wall_budget_s=budget_s / plan.seeds, progress=progress
    )
    if not res.success:
        raise RuntimeError(res.message)
    raw = {k: v for k, v in res.values.items() if isinstance(v, float)}
    values, errors = dsmc_answer(scene, fidelity, raw, {k: res.errors[k] for k in raw})
    return values, errors, res


def dsmc_bias(scene: Scene, fidelity: str) -> dict[str, tuple[float, float]]:
    """Per observable, a DSMC fidelity's relative bias ``b`` at ``scene`` and the bound
    of its error: the correction's where :func:`dsmc_correction` covers the scene,
    elsewhere ``b = 0`` with the fidelity's bias bound (absent where none is calibrated)."""
    bound = dsmc_calibration()["fidelities"][fidelity]["bias"]
    out = {k: (0.0, float(e)) for k, e in bound.items()}
    out.update(dsmc_correction(scene, fidelity) or {})
    return out


def dsmc_answer(
    scene: Scene, fidelity: str, values: dict[str, float], stderr: dict[str, float]
) -> tuple[dict[str, float], dict[str, float]]:
    """A DSMC run's values and numerical errors as ``solve`` reports them: with
    :func:`dsmc_bias`'s ``b`` and bound, a value ``Q`` becomes ``Q / (1 + b)`` and its
    error the standard error over ``1 + b`` plus the bound times the reported value
    (NaN where no bias is calibrated)."""
    biases = dsmc_bias(scene, fidelity)
    out, errors = {}, {}
    for k, v in values.items():
        b, bound = biases.get(k, (0.0, math.nan))
        out[k] = v / (1 + b)
        errors[k] = float(stderr[k]) / (1 + b) + bound * abs(out[k])
    return out, errors


# ------------------------------------------------------------------ running a model
#: The configuration fields :func:`solve`'s ``options`` may set, by model (the rest
#: come from the scene and the fidelity preset).
MODEL_OPTIONS: dict[str, tuple[str, ...]] = {
    "newton": ("scheme", "grid", "tol", "max_iter", "rheology"),
    "evolve-1d": ("scheme", "grid", "s_max", "solver", "dt", "steady_tol", "rheology"),
    "evolve-2d": ("scheme", "grid", "s_max", "solver", "dt", "steady_tol"),
    "kinetic": ("model", "nx", "nv", "c_max", "tol", "max_iter"),
}


def _check_options(model: str, options: dict[str, Any]) -> None:
    if not options:
        return
    allowed = MODEL_OPTIONS.get(model)
    if model == "auto" or allowed is None:
        names = ", ".join(MODEL_OPTIONS)
        msg = (
            f"options {sorted(options)} need an explicit model; model {model!r} takes none "
            f"(models with options: {names})"
        )
        raise ValueError(msg)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        msg = f"model {model!r} has no option {unknown}; its options are {', '.join(allowed)}"
        raise ValueError(msg)


def _model_config(
    name: str,
    scene: Scene,
    fidelity: str,
    budget_s: float | None = None,
    options: dict[str, Any] | None = None,
) -> Any:
    """The configuration of a Navier-Stokes model: the fidelity preset's grid, the
    budget's share, then ``options`` (raises ValueError on a bad option value)."""
    if name == "kinetic":
        from ns_granular.kinetic.steady import KineticConfig

        kinetic = dict(options or {})
        if budget_s is not None:
            kinetic.setdefault("wall_budget_s", EVOLVE_BUDGET_SHARE * budget_s)
        return KineticConfig(scene, **kinetic)
    fields = {"grid": int(presets()[name][fidelity]["grid"]), **(options or {})}
    if name == "newton":
        from ns_granular.navier_stokes.newton import SteadyConfig

        return SteadyConfig(scene, **fields)
    from ns_granular.navier_stokes.evolve import EvolveConfig

    if budget_s is not None:
        # the integration's own budget; compilation and the error estimate come on top
        fields.setdefault("wall_budget_s", EVOLVE_BUDGET_SHARE * budget_s)
    fields.setdefault("s_max", evolve_s_max(scene))
    return EvolveConfig(scene, geometry=name.removeprefix("evolve-"), **fields)


def evolve_s_max(scene: Scene) -> float:
    r"""Scaled time a time integration from HCS + noise needs to reach the steady state.

    The shear mode grows at :math:`\sigma = \zeta^* - \eta^* k_m^2/2` (the scene's
    own transport coefficients), and the amplitude relaxes onto the steady state at
    about :math:`2\sigma`: growing from the noise and settling to the residual
    tolerance take about :data:`EVOLVE_GROWTH_TIMES` / sigma.  Near threshold that is
    far longer than the default ``s_max``, which stays the floor.
    """
    from ns_granular.navier_stokes.evolve import S_MAX

    sigma = scene.shear_rate
    return max(S_MAX, EVOLVE_GROWTH_TIMES / sigma) if sigma > 0 else S_MAX


def _run(
    name: str, scene: Scene, config: Any = None, progress: bool = False
) -> tuple[dict[str, Any], dict[str, float], Any]:
    """Values, absolute numerical errors and the inner result of one model
    (``config``: a Navier-Stokes model's, from :func:`_model_config`)."""
    if name in ("paper", "wnl"):
        from ns_granular.core.theory import free_shear_state, weakly_nonlinear_shear_state

        R = scene.ratio()
        th = (
            free_shear_state(scene.alpha, scene.dim, L_over_Lc=R, model=scene.coefficients)
            if name == "paper"
            else weakly_nonlinear_shear_state(
                scene.alpha, scene.dim, L_over_Lc=R, model=scene.coefficients
            )
        )
        values = {
            "A_n": th.A,
            "A_T": th.A,
            "omega_tilde": th.omega_tilde,
            "cooling_ratio": th.cooling_ratio,
            "energy_ratio": th.energy_ratio,
        }
        return values, dict.fromkeys(values, 0.0), None
    res: RunResult
    if name == "newton":
        from ns_granular.navier_stokes.newton import solve_steady

        res = solve_steady(config)
    elif name == "kinetic":
        from ns_granular.kinetic.steady import solve_kinetic

        res = solve_kinetic(config)
        if not res.success:
            raise RuntimeError(f"no kinetic shear state: {res.message}")
    else:
        from ns_granular.navier_stokes.evolve import evolve

        res = evolve(config, progress=progress)
        if not res.success:
            msg = f"did not reach the steady state: {res.message}"
            raise RuntimeError(msg)
    return dict(res.values), dict(res.errors), res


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


def attach_model_errors(result: RunResult, name: str) -> RunResult:
    """Give a model's own result the model errors ``solve`` would (where they are known),
    so that its summary's ``<key>_error`` is the total, as solve's is.  The model errors
    are measured on the free shear state: a run that ends in another state gets none."""
    if not result.success or result.values.get("state", "shear") != "shear":
        return result
    for key in ERROR_KEYS:
        value = result.values.get(key)
        if isinstance(value, float) and math.isfinite(value):
            result.model_errors[key] = _model_error(name, result.scene, key, value)
    return result


def _model_error(name: str, scene: Scene, key: str, value: float) -> float:
    """Absolute model error of ``value`` (NaN: unknown).  The tables were measured with
    the hard-particle coefficients (the Scene's default set): with another set the model
    error is unknown."""
    if name == "dsmc":
        return 0.0  # the most complete description here: its error is all numerical
    if scene.coefficients != MEASURED_COEFFICIENTS:
        return math.nan
    if name in ("paper", "wnl"):
        # against Navier-Stokes, plus Navier-Stokes' own error where the DSMC measured
        # it (a theory is no closer to the particles than the equations it solves):
        # |theory - DSMC| <= |theory - NS| + |NS - DSMC|, with |NS| <= |theory| + the first
        to_ns = bound_from_relative(theory_model_error(name, scene, key), value)
        ns = ns_model_error(scene, key)
        if not math.isfinite(ns):
            return to_ns
        return to_ns + bound_from_relative(ns, abs(value) + to_ns)
    if name == "kinetic":
        return bound_from_relative(kinetic_model_error(scene, key), value)
    return bound_from_relative(ns_model_error(scene, key), value)


def _kinetic_refusal(scene: Scene, observables: tuple[str, ...], rtol: float) -> str | None:
    """Why the kinetic model's measured model error alone rules it out (None: it may
    meet ``rtol``): unknown here, or above ``rtol`` (``e / (1 - e)`` relative)."""
    for key in observables:
        e = kinetic_model_error(scene, key)
        if not math.isfinite(e):
            return f"the model error of {key} is unknown here (not measured against the DSMC)"
        if e >= 1 or e / (1 - e) > rtol:
            return f"{key} model error {e:.2g} > rtol {rtol:g} (before solving)"
    return None


def _inapplicable(
    spec: ModelSpec, scene: Scene, ask: str, observables: tuple[str, ...]
) -> str | None:
    """Why a model cannot answer ``ask`` about ``scene`` at all (None: it can)."""
    if ask not in spec.asks:
        return f"cannot answer '{ask}' (it answers {', '.join(spec.asks)})"
    missing = [k for k in observables if k not in spec.reports]
    if missing:
        return f"does not report {', '.join(missing)}"
    if spec.one_dimensional and scene.clusters_at_every_length:
        c = scene.transport
        return (
            f"kappa* = {c.kappa_star:.4g} <= mu* = {c.mu_star:.4g} at alpha "
            f"{scene.alpha:g}, d {scene.dim}: the HCS clusters at every length (no "
            f"clustering length), so the 1D shear ansatz fails"
        )
    R, clustering = scene.ratio(), scene.clustering_ratio
    if spec.one_dimensional and clustering is not None and R > clustering:
        return (
            f"L/L_c = {R:.4g} exceeds the longitudinal threshold "
            f"{clustering:.4g}: the 1D shear ansatz fails"
        )
    return None


@dataclass(frozen=True)
class _Ticket:
    """A model admitted to run: its expected cost (seconds) and, for the DSMC, its plan
    and the budget its seeds may spend."""

    cost_s: float
    dsmc: DSMCPlan | None = None
    budget_s: float = math.inf


def _admit(
    name: str,
    scene: Scene,
    ask: str,
    fidelity: str,
    rtol: float | None,
    budget_s: float | None,
    observables: tuple[str, ...],
) -> _Ticket | str:
    """Admit model ``name`` before it runs, or say why it is refused: it cannot answer,
    it costs more than the budget, or (the kinetic model, whose model error is known
    before the run) it cannot meet ``rtol``."""
    refusal = _inapplicable(MODELS[name], scene, ask, observables)
    if refusal is not None:
        return refusal
    if name == "dsmc":
        try:
            plan = dsmc_plan(scene, fidelity, rtol, observables)
        except ValueError as err:
            return str(err)
        budget = DSMC_DEFAULT_BUDGET_S if budget_s is None else budget_s
        if plan.cost_s > budget:
            return (
                f"needs about {plan.cost_s / 60:.2g} min ({plan.seeds} "
                f"seed{'s' if plan.seeds > 1 else ''} of "
                f"{plan.per_seed_s / 60:.2g} min) at this rtol, over the {budget:g} s budget"
            )
        return _Ticket(plan.cost_s, plan, budget)
    cost = model_cost(name, fidelity)
    if budget_s is not None and cost > budget_s:
        return f"needs about {cost:g} s, over the {budget_s:g} s budget"
    if name == "kinetic" and rtol is not None:
        worst = _kinetic_refusal(scene, observables, rtol)
        if worst is not None:
            return worst
    return _Ticket(cost)


def _verdict(
    scene: Scene,
    values: dict[str, Any],
    numerical: dict[str, float],
    modelled: dict[str, float],
    rtol: float,
) -> tuple[bool, str, bool]:
    """Whether the total errors meet ``rtol``, the verdict in words, and whether the
    model error alone rules the description out."""
    total = {k: numerical[k] + modelled[k] for k in numerical}
    unknown = [k for k in total if not math.isfinite(total[k])]
    if unknown:
        return (
            False,
            f"the error of {', '.join(unknown)} is unknown here (not measured at alpha "
            f"{scene.alpha:g}, d {scene.dim}, L/L_c {scene.ratio():.4g})",
            any(not math.isfinite(modelled[k]) for k in unknown),
        )
    worst = max(total, key=lambda k: total[k] / abs(values[k]))
    rel = total[worst] / abs(values[worst])
    if rel > rtol:
        model_fails = modelled[worst] / abs(values[worst]) > rtol
        return False, f"{worst} error {rel:.2g} > rtol {rtol:g}", model_fails
    return True, f"{worst} error {rel:.2g} <= rtol {rtol:g}: chosen", False


def _answer_dataset(
    inner: RunResult | None, request: SolveRequest, name: str, why: list[str]
) -> xr.Dataset:
    """The chosen model's data with the request's metadata (the model's own
    configuration kept beside it as ``model_config_json``)."""
    ds = inner.dataset.copy() if inner is not None else xr.Dataset()
    for key in ("config_json", "config_type"):
        if key in ds.attrs:
            ds.attrs[f"model_{key}"] = ds.attrs.pop(key)
    ds.attrs.update(metadata(request, model_used=name, why=json.dumps(why)))
    return ds


def solve(
    scene: Scene,
    *,
    ask: str = "final",
    rtol: float | None = None,
    model: str = "auto",
    fidelity: str | None = None,
    budget_s: float | None = None,
    observables: tuple[str, ...] = DEFAULT_OBSERVABLES,
    options: dict[str, Any] | None = None,
    progress: bool = False,
) -> SolveResult:
    """Answer ``ask`` about ``scene`` with the cheapest model that meets ``rtol``.

    Parameters
    ----------
    scene
        Gas and box (L/L_c > 1 for a shear state).
    ask
        ``final`` (the steady observables), ``transient`` (time series) or ``field``
        (2D fields); see :data:`ASKS`.
    rtol
        Largest relative total (numerical + model) error of each of ``observables``;
        ``None``: no error request, the default model for the question.
    model
        ``auto`` or a name in :data:`MODELS` (then used as is, its errors reported).
    fidelity
        ``fast``, ``default`` or ``accurate`` (grid of the Newton solve).
    budget_s
        Wall-time budget: models expected to take longer are rejected.
    observables
        The observables ``rtol`` applies to.
    options
        Configuration fields of an explicitly named model over its fidelity preset
        (``{"scheme": "fd2", "grid": 64}``; :data:`MODEL_OPTIONS` lists them).
    progress
        Show a progress bar during a time integration or a DSMC run.

    Raises
    ------
    SolveRefused
        When no model can answer within the request (the message lists why).
    """
    t0 = time.perf_counter()
    lookup({a: a for a in ASKS}, ask, "ask")
    fid = lookup({f: f for f in FIDELITIES}, fidelity or "default", "fidelity")
    if rtol is not None and not (math.isfinite(rtol) and rtol > 0):
        raise ParameterError(f"{{rtol}} must be positive and finite, got {rtol!r}", "rtol")
    unknown = [k for k in observables if k not in SOLVE_OBSERVABLE_NAMES]
    if unknown or not observables:
        msg = (
            f"{{observables}} = {tuple(observables)!r}: each must be one of "
            f"{', '.join(SOLVE_OBSERVABLE_NAMES)}"
        )
        raise ParameterError(msg, "observables")
    _check_options(model, dict(options or {}))
    scene.require_shear_box()
    candidates = list(MODELS) if model == "auto" else [lookup(MODELS, model, "model").name]
    why: list[str] = []
    ns_model_failed: str | None = None  # the Navier-Stokes models share one model error
    for name in candidates:
        navier_stokes = name not in ("paper", "wnl", "dsmc", "kinetic")
        if ns_model_failed is not None and navier_stokes:
            why.append(f"{name}: the same Navier-Stokes model error as {ns_model_failed}")
            continue
        ticket = _admit(name, scene, ask, fid, rtol, budget_s, tuple(observables))
        if isinstance(ticket, str):
            why.append(f"{name}: {ticket}")
            continue
        # a bad option value is the caller's error, not a refusal: it is raised here
        config = (
            _model_config(name, scene, fid, budget_s, options)
            if navier_stokes or name == "kinetic"
            else None
        )
        try:
            if ticket.dsmc is not None:
                values, numerical, inner = _run_dsmc(
                    scene, fid, ticket.dsmc, ticket.budget_s, progress
                )
            else:
                values, numerical, inner = _run(name, scene, config, progress)
        except (ValueError, RuntimeError) as err:
            why.append(f"{name}: {err}")
            continue
        modelled = {k: _model_error(name, scene, k, values[k]) for k in observables}
        numeric = {k: float(numerical.get(k, math.nan)) for k in observables}
        if rtol is not None:
            meets, verdict, model_fails = _verdict(scene, values, numeric, modelled, rtol)
            if model_fails and navier_stokes:
                ns_model_failed = name
            why.append(f"{name}: {verdict}")
            if not meets:
                continue
        else:
            why.append(f"{name}: chosen (no rtol requested)" if model == "auto" else name)
        chosen = tuple(sorted((options or {}).items()))
        request = SolveRequest(ask, rtol, model, fid, budget_s, tuple(observables), chosen)
        answer = SolveResult(
            scene=scene,
            config=request,
            success=True,
            message=why[-1],
            values=values,
            errors=numeric,
            model_errors=modelled,
            wall_s=time.perf_counter() - t0,
            cost={"expected_cost_s": ticket.cost_s},
            dataset=_answer_dataset(inner, request, name, why),
            model=name,
            why=why,
            inner=inner,
        )
        # the answer's file carries the error keys its summary prints
        errors = answer.error_summary().items()
        answer.dataset.attrs.update({k: v for k, v in errors if v is not None})
        return answer
    reasons = "; ".join(why)
    msg = f"no model answers '{ask}' for {scene.describe()} within the request: {reasons}"
    raise SolveRefused(msg)
