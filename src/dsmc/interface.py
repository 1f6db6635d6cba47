r"""The DSMC as a :class:`~ns_granular.core.model.Model`: ``dsmc``, the shear-state
measurement of :mod:`dsmc.shear`, planned from its calibration.

The calibration (``ns_granular/data/dsmc_shear.json``, from ``studies/fig4_7_dsmc.py
calibrate``) holds, per fidelity, the discretisation (cell size, time step, particles
per cell), the protocol's window and settling time in relaxation times, the speed, the
per-seed relative standard errors and the discretisation biases, and a table of the
bias of the ``fast``/``default`` discretisation against the Boltzmann limit over
(alpha, L/L_c) for hard disks.

A run is planned before it starts (:func:`dsmc_plan`): the seeds that an ``rtol``
request needs, ``(per-seed error / (rtol - bias))^2`` and at least
:data:`DSMC_MIN_SEEDS`, and the expected wall time from the calibrated speed; a plan
over the budget (:data:`DSMC_DEFAULT_BUDGET_S` when none is given) is refused.  The
answer is corrected to the Boltzmann limit where the table covers the scene, a value
``Q`` becoming ``Q / (1 + b)`` (:func:`dsmc_answer`); its numerical error is the
ensemble standard error plus the bound of that correction (elsewhere, of the
discretisation bias).  The DSMC is the most complete description here: its model error
is zero.

With options that set the discretisation or the protocol (a sweep's members), the run
uses them over the fidelity's; ``correct=False`` reports the raw measurement (its
standard errors only), as the sweeps that build the calibration need.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from dsmc.protocol import SETTLE_RELAXATIONS, relaxation_tau
from ns_granular.core.model import QUIET, Model, Request, RunControl
from ns_granular.core.names import SOLVE_OBSERVABLE_NAMES
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene

__all__ = [
    "DSMC",
    "DSMC_DEFAULT_BUDGET_S",
    "DSMC_MIN_SEEDS",
    "DSMCModel",
    "DSMCPlan",
    "DSMCRun",
    "dsmc_answer",
    "dsmc_bias",
    "dsmc_calibration",
    "dsmc_correction",
    "dsmc_fidelity_description",
    "dsmc_plan",
]

#: Budget of a DSMC answer when none is given, in seconds.
DSMC_DEFAULT_BUDGET_S = 600.0
#: Fewest seeds of a DSMC answer to an rtol request (one seed's error is itself rough).
DSMC_MIN_SEEDS = 2
#: The options that set the discretisation (the rest set the protocol).
DISCRETISATION = ("cell_size", "dt", "per_cell")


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


def settings(fidelity: str | Mapping[str, Any]) -> dict[str, Any]:
    """A fidelity's settings (the calibration's, by name), or the settings given."""
    if isinstance(fidelity, str):
        return dict(dsmc_calibration()["fidelities"][fidelity])
    return dict(fidelity)


def _corrects(fidelity: Mapping[str, Any]) -> bool:
    """Whether the correction table was measured for these settings' discretisation."""
    table = dsmc_calibration()["correction"]["discretisation"]
    return all(fidelity[k] == v for k, v in table.items())


#: Relative round-off in L/L_c of a scene built from it, at the correction table's edges.
TABLE_EDGE_RTOL = 1e-9


def dsmc_correction(
    scene: Scene, fidelity: str | Mapping[str, Any]
) -> dict[str, tuple[float, float]] | None:
    """The relative bias ``b`` of a DSMC fidelity at ``scene`` and the bound of its
    error, per observable that has one (the answer is ``Q / (1 + b)``), or None where
    the table (``studies/fig4_7_dsmc.py correct``) does not cover the scene or the
    fidelity's discretisation.

    Inside the table's grid ``b`` is interpolated bilinearly in alpha and L/L_c; its
    bound is the largest of the cell's corners plus the largest difference between a
    corner's ``b`` and the interpolated one (the interpolation's uncertainty)."""
    table = dsmc_calibration()["correction"]
    if not _corrects(settings(fidelity)) or scene.dim != table["dim"]:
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
    scene: Scene,
    fidelity: str | Mapping[str, Any],
    rtol: float | None,
    observables: tuple[str, ...],
) -> DSMCPlan:
    """Plan a DSMC answer: seeds ``(per-seed error / (rtol - bias))^2`` (at least
    :data:`DSMC_MIN_SEEDS` for an rtol request; the fidelity's own without one) and the
    expected wall time from the calibrated speed.  ``bias`` is the error bound of the
    correction to the Boltzmann limit where :func:`dsmc_correction` covers the scene,
    the fidelity's bias bound elsewhere.  Raises ValueError (a reason) when it alone
    exceeds rtol."""
    cal = dsmc_calibration()
    f = settings(fidelity)
    name = fidelity if isinstance(fidelity, str) else "set"
    biases = dsmc_bias(scene, f)
    bias = {k: biases.get(k, (0.0, math.nan))[1] for k in observables}
    seeds = int(f["seeds"])
    if rtol is not None:
        unknown = [k for k in observables if not math.isfinite(bias[k])]
        if unknown:
            msg = f"its {name} bias of {', '.join(unknown)} is not calibrated"
            raise ValueError(msg)
        worst = max(observables, key=lambda k: bias[k])
        if bias[worst] >= rtol:
            msg = (
                f"its {name} discretisation bias of {worst}, {bias[worst]:.2g}, "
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


def _dsmc_window(scene: Scene, fidelity: Mapping[str, Any]) -> tuple[float, float, str]:
    """Averaging window, settling time (collisions per particle) and start of a fidelity.

    The DSMC starts from the paper's profiles where they exist.  Where the theory fails
    (its A reaches 1, or the density mode at 2 k_m is unstable) it starts from the
    homogeneous gas, the paper's own start, and settles longer by the protocol's ratio.
    """
    relax = relaxation_tau(scene)
    window = max(fidelity["min_window"], fidelity["window_relaxations"] * relax)
    settle = fidelity["settle_relaxations"] * relax
    if scene.shear_theory is None:
        longer = SETTLE_RELAXATIONS["homogeneous"] / SETTLE_RELAXATIONS["theory"]
        return window, settle * longer, "homogeneous"
    return window, settle, "theory"


def dsmc_bias(scene: Scene, fidelity: str | Mapping[str, Any]) -> dict[str, tuple[float, float]]:
    """Per observable, a DSMC fidelity's relative bias ``b`` at ``scene`` and the bound
    of its error: the correction's where :func:`dsmc_correction` covers the scene,
    elsewhere ``b = 0`` with the fidelity's bias bound (absent where none is calibrated)."""
    bound = settings(fidelity).get("bias", {})
    out = {k: (0.0, float(e)) for k, e in bound.items()}
    out.update(dsmc_correction(scene, fidelity) or {})
    return out


def dsmc_answer(
    scene: Scene,
    fidelity: str | Mapping[str, Any],
    values: dict[str, float],
    stderr: dict[str, float],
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


@dataclass(frozen=True)
class DSMCRun:
    """A planned DSMC answer: the run of its first seed, the seeds, and how it reports.

    Attributes
    ----------
    shear
        The shear-state run of the first seed (:class:`dsmc.shear.ShearConfig`).
    seeds
        Seeds: the first's, the next, ...
    settings
        The calibration's settings of the discretisation and protocol used (a
        fidelity's, with the options over it).
    correct
        Whether the answer is corrected to the Boltzmann limit and carries the bias
        bound (:func:`dsmc_answer`); else the raw measurement with its standard errors.
    plan
        The expected cost.
    wall_budget_s
        Wall-time budget of each seed (``None``: unlimited).
    """

    shear: Any
    seeds: int
    settings: dict[str, Any] = dataclasses.field(compare=False)
    correct: bool
    plan: DSMCPlan
    wall_budget_s: float | None

    @property
    def scene(self) -> Scene:
        return self.shear.dsmc.scene

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly description (output metadata)."""
        return {
            "shear": self.shear.as_dict(),
            "seeds": self.seeds,
            "correct": self.correct,
            "expected_cost_s": self.plan.cost_s,
            "wall_budget_s": self.wall_budget_s,
        }


@dataclass(kw_only=True)
class DSMCAnswer(RunResult):
    """A DSMC answer: the measurement's values, corrected where :attr:`DSMCRun.correct`.

    Attributes
    ----------
    measurement
        The shear-state measurement itself (:class:`dsmc.shear.ShearResult`).
    """

    measurement: RunResult


class DSMCModel(Model):
    """The DSMC shear-state measurement, planned from its calibration (module docstring)."""

    name: ClassVar[str] = "dsmc"
    equations: ClassVar[str] = "particles"
    reports: ClassVar[tuple[str, ...]] = SOLVE_OBSERVABLE_NAMES
    one_dimensional: ClassVar[bool] = False
    options: ClassVar[tuple[str, ...]] = (
        "cell_size",
        "dt",
        "per_cell",
        "collisions",
        "initial",
        "tau_max",
        "window",
        "settle",
        "seeds",
        "correct",
    )
    seeded: ClassVar[bool] = True
    checkpoints: ClassVar[bool] = True
    default_budget_s: ClassVar[float] = DSMC_DEFAULT_BUDGET_S

    def refusal(self, scene: Scene, request: Request) -> str | None:
        """The default refusals, and a discretisation bias that alone exceeds ``rtol``."""
        reason = super().refusal(scene, request)
        if reason is not None:
            return reason
        try:
            dsmc_plan(scene, self._settings(request), request.rtol, request.observables)
        except ValueError as err:
            return str(err)
        return None

    def _settings(self, request: Request) -> dict[str, Any]:
        f = settings(request.fidelity)
        given = {k: v for k, v in request.options if k in DISCRETISATION}
        if any(f[k] != v for k, v in given.items()):
            f.update(given, bias={})  # another discretisation: its bias is not calibrated
        return f

    def configure(self, scene: Scene, request: Request) -> DSMCRun:
        from dsmc.core import DSMCConfig
        from dsmc.shear import ShearConfig

        self.check_options(request)
        options = request.option_dict
        f = self._settings(request)
        plan = dsmc_plan(scene, f, request.rtol, request.observables)
        seeds = int(options.pop("seeds", plan.seeds))
        if seeds != plan.seeds:
            plan = dataclasses.replace(plan, seeds=seeds, cost_s=seeds * plan.per_seed_s)
        correct = bool(options.pop("correct", True))
        dsmc = DSMCConfig.from_per_cell(
            scene,
            f["per_cell"],
            cell_size=f["cell_size"],
            dt=f["dt"],
            seed=request.seed,
            collisions=options.pop("collisions", "cell"),
        )
        for k in DISCRETISATION:
            options.pop(k, None)
        window, settle, start = _dsmc_window(scene, f)
        given = request.budget_s if request.budget_s is not None else self.default_budget_s
        budget = given if math.isfinite(given) else None  # None: unlimited (a sweep's members)
        protocol: dict[str, Any] = {"initial": start, "window": window, "settle": settle}
        if budget is not None:
            # a seed that does not reach and hold the shear state stops when the budget
            # is spent
            protocol["tau_max"] = (window + settle) * max(1.0, budget / plan.cost_s)
        protocol.update(options)
        return DSMCRun(
            shear=ShearConfig(dsmc, **protocol),
            seeds=seeds,
            settings=f,
            correct=correct,
            plan=plan,
            # and no seed runs past its share of the budget, whatever the machine's speed
            wall_budget_s=None if budget is None else budget / seeds,
        )

    def cost_s(self, config: DSMCRun) -> float:
        return config.plan.cost_s

    def describe_cost(self, config: DSMCRun) -> str:
        plan = config.plan
        return (
            f"{plan.cost_s / 60:.2g} min ({config.seeds} seed{'s' if config.seeds > 1 else ''} "
            f"of {plan.per_seed_s / 60:.2g} min) at this rtol"
        )

    def run(self, config: DSMCRun, control: RunControl = QUIET) -> RunResult:
        from dsmc.shear import measure_shear

        res = measure_shear(
            config.shear,
            seeds=config.seeds,
            checkpoint=control.checkpoint,
            resume=control.checkpoint is not None and _resumable(control.checkpoint, config.seeds),
            wall_budget_s=config.wall_budget_s,
            progress=control.progress,
            stop=control.stop,
        )
        if not config.correct:
            return res
        raw = {k: v for k, v in res.values.items() if isinstance(v, float)}
        values, errors = dsmc_answer(
            config.scene, config.settings, raw, {k: res.errors[k] for k in raw}
        )
        return DSMCAnswer(
            scene=res.scene,
            config=config,
            status=res.status,
            message=res.message,
            values={**res.values, **values},
            errors=errors,
            wall_s=res.wall_s,
            cost=dict(res.cost),
            dataset=res.dataset,
            extra=dict(res.extra),
            measurement=res,
        )

    def model_error(self, result: RunResult, observable: str) -> float:
        return 0.0  # the most complete description here: its error is all numerical


def _resumable(checkpoint: Path, seeds: int) -> bool:
    """Whether a measurement's checkpoints exist to resume from."""
    if seeds == 1:
        return checkpoint.exists()
    return any(checkpoint.parent.glob(f"{checkpoint.stem}.seed*{checkpoint.suffix}"))


#: The DSMC shear-state measurement.
DSMC = DSMCModel()
