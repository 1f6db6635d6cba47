r"""Model only what a scene requires: the cheapest description whose error meets ``rtol``.

:func:`solve` answers a question about a :class:`~ns_granular.core.scene.Scene` with one of
the registered models (:data:`ns_granular.app.models.MODELS`, each a
:class:`~ns_granular.core.model.Model`), cheapest first:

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
  limit where that was measured (:func:`dsmc.interface.dsmc_correction`), elsewhere its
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
  :math:`e|x|/(1 - e)` (:func:`ns_granular.core.accuracy.bound_from_relative`).

Each model says why it refuses a request (:meth:`~ns_granular.core.model.Model.refusal`):
the 1D models refuse where the 1D shear state is unstable in 2D (where that boundary
was computed: :func:`~ns_granular.core.accuracy.stability_ratio`), above the HCS's
clustering threshold, and wherever :math:`\kappa^* \le \mu^*` (the HCS clusters at
every length).  ``options`` sets an
explicitly named model's configuration over its fidelity preset.  A model that fails
(a negative status) or stops early is passed over with its reason; an interrupt is not
a failure: it stops ``solve``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from typing import Any

import xarray as xr

from ns_granular.app.models import MODELS, get_model
from ns_granular.core.io import metadata
from ns_granular.core.model import Model, Request, RunControl
from ns_granular.core.names import ASK_NAMES, FIDELITY_NAMES, SOLVE_DEFAULT_OBSERVABLES
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene
from ns_granular.core.status import STATUS_SUCCESS, STATUS_WORDS
from ns_granular.core.validate import ParameterError

__all__ = [
    "ASKS",
    "FIDELITIES",
    "MODELS",
    "SolveRefused",
    "SolveResult",
    "attach_model_errors",
    "solve",
]

#: The ``model`` of :func:`solve` that tries every registered model, cheapest first.
AUTO = "auto"
#: What can be asked: the steady observables, their time series, 2D fields.
ASKS = ASK_NAMES
#: Observables checked against ``rtol`` unless others are named.
DEFAULT_OBSERVABLES = SOLVE_DEFAULT_OBSERVABLES
#: Fidelity presets of the models (``data/fidelity.json`` for Navier-Stokes: points,
#: the measured error and cost, from the benchmarks; the DSMC's calibration).
FIDELITIES = FIDELITY_NAMES


class SolveRefused(ValueError):
    """No model can answer the question within the request; the reasons say why."""


@dataclass(kw_only=True)
class SolveResult(RunResult):
    """The answer of :func:`solve` (the common :class:`~ns_granular.core.results.RunResult`).

    Its ``config`` is the :class:`~ns_granular.core.model.Request`.

    Attributes
    ----------
    model
        The model used.
    why
        Why each cheaper model was rejected, and why this one was chosen.
    inner
        The chosen model's own result.
    """

    model: str = ""
    why: list[str] = field(default_factory=list)
    inner: RunResult | None = field(default=None)

    def summary(self) -> dict[str, Any]:
        """The common summary, with the model and why."""
        out = super().summary()
        out.update(model=self.model, why=self.why)
        return out


def attach_model_errors(result: RunResult, name: str) -> RunResult:
    """Give model ``name``'s own result the model errors ``solve`` would (where they are
    known), so that its summary's ``<key>_error`` is the total, as solve's is."""
    return get_model(name).attach_model_errors(result)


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
    inner: RunResult, request: Request, model: str, name: str, why: list[str]
) -> xr.Dataset:
    """The chosen model's data with the request's metadata (the model's own
    configuration kept beside it as ``model_config_json``)."""
    ds = inner.dataset.copy()
    for key in ("config_json", "config_type"):
        if key in ds.attrs:
            ds.attrs[f"model_{key}"] = ds.attrs.pop(key)
    ds.attrs.update(metadata(request, model_requested=model, model_used=name, why=json.dumps(why)))
    return ds


def _over_budget(model: Model, config: Any, request: Request) -> str | None:
    """Why a configured model costs more than the budget (None: it fits)."""
    budget = request.budget_s if request.budget_s is not None else model.default_budget_s
    cost = model.cost_s(config)
    if cost <= budget:
        return None
    return f"needs about {model.describe_cost(config)}, over the {budget:g} s budget"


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
        (2D fields); see ``ASKS``.
    rtol
        Largest relative total (numerical + model) error of each of ``observables``;
        ``None``: no error request, the default model for the question.
    model
        ``auto`` or a name in :data:`~ns_granular.app.models.MODELS` (then used as is,
        its errors reported).
    fidelity
        ``fast``, ``default`` or ``accurate`` (the grid, or the DSMC's resolution).
    budget_s
        Wall-time budget: models expected to take longer are rejected.
    observables
        The observables ``rtol`` applies to.
    options
        Configuration fields of an explicitly named model over its fidelity preset
        (``{"scheme": "fd2", "grid": 64}``; each model's ``options`` lists them).
    progress
        Show a progress bar during a time integration or a DSMC run.

    Raises
    ------
    ParameterError
        On a bad request or option.
    SolveRefused
        When no model can answer within the request (the message lists why).
    """
    t0 = time.perf_counter()
    request = Request(
        ask,
        rtol,
        fidelity or "default",
        budget_s,
        tuple(observables),
        tuple(sorted((options or {}).items())),
    )
    if options and model == AUTO:
        msg = (
            f"options {sorted(options)} need an explicit model; with model 'auto' each "
            f"model takes its fidelity preset"
        )
        raise ParameterError(msg, "options")
    candidates = list(MODELS.values()) if model == AUTO else [get_model(model)]
    for m in candidates:
        m.check_options(request)
    scene.require_shear_box()
    why: list[str] = []
    failed_model: dict[str, str] = {}  # equations whose model error ruled them out
    for m in candidates:
        if m.equations in failed_model:
            why.append(f"{m.name}: the same model error as {failed_model[m.equations]}")
            continue
        refusal = m.refusal(scene, request)
        if refusal is None:
            # a bad option value is the caller's error, not a refusal: it is raised here
            config = m.configure(scene, request)
            refusal = _over_budget(m, config, request)
        if refusal is not None:
            why.append(f"{m.name}: {refusal}")
            continue
        inner = m.run(config, RunControl(progress=progress))
        if not inner.success:
            why.append(f"{m.name}: {STATUS_WORDS[inner.status]}: {inner.message}")
            continue
        values = dict(inner.values)
        numeric = {k: inner.numerical_error(k) for k in request.observables}
        modelled = {k: m.model_error(inner, k) for k in request.observables}
        if rtol is not None:
            meets, verdict, model_fails = _verdict(scene, values, numeric, modelled, rtol)
            if model_fails:
                failed_model[m.equations] = m.name
            why.append(f"{m.name}: {verdict}")
            if not meets:
                continue
        else:
            why.append(f"{m.name}: chosen (no rtol requested)" if model == AUTO else m.name)
        answer = SolveResult(
            scene=scene,
            config=request,
            status=STATUS_SUCCESS,
            message=why[-1],
            values=values,
            errors=numeric,
            model_errors=modelled,
            wall_s=time.perf_counter() - t0,
            cost={"expected_cost_s": m.cost_s(config)},
            dataset=_answer_dataset(inner, request, model, m.name, why),
            model=m.name,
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
