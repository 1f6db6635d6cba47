r"""The interface every description of the free shear state implements.

A :class:`Model` is one way of answering a question about a
:class:`~ns_granular.core.scene.Scene`: a closed-form theory, the granular
Navier-Stokes equations (Newton or time integration), a kinetic model, the DSMC.  The
application layer (:func:`ns_granular.app.solve.solve`, the sweeps, the command line)
knows models only through this interface and the registry
:data:`ns_granular.app.models.MODELS`; it never compares a model's name.

Each model

* names itself (:attr:`Model.name`, from :mod:`ns_granular.core.names`), says what it
  can be asked (:attr:`Model.asks`) and what it reports (:attr:`Model.reports`);
* says whether it applies to a scene and a request, and if not why
  (:meth:`~.Model.refusal`);
* builds its configuration from a Scene, a fidelity preset and options
  (:meth:`Model.configure`) and estimates its cost before it runs
  (:meth:`Model.cost_s`);
* runs, and always returns a :class:`~ns_granular.core.results.RunResult`
  (:meth:`Model.run`): a computational failure is a result with a negative status, bad
  input raises :class:`~ns_granular.core.validate.ParameterError`, an interrupt
  propagates;
* gives its model error for an observable where it is known
  (:meth:`Model.model_error`): the absolute distance of its exact solution from the next
  more complete description.

The user guide's page on models has a worked example of adding one.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from ns_granular.core.accuracy import stability_ratio
from ns_granular.core.names import (
    ASK_NAMES,
    ERROR_KEYS,
    FIDELITY_NAMES,
    SHEAR_OBSERVABLE_NAMES,
    SOLVE_DEFAULT_OBSERVABLES,
    SOLVE_OBSERVABLE_NAMES,
)
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene
from ns_granular.core.validate import ParameterError

__all__ = ["Model", "Request", "RunControl"]


@dataclass(frozen=True)
class Request:
    """What a model is asked: the question, the accuracy and the resources.

    Attributes
    ----------
    ask
        ``final`` (steady observables), ``transient`` (time series) or ``field`` (2D
        fields); :data:`~ns_granular.core.names.ASK_NAMES`.
    rtol
        Largest relative total (numerical + model) error wanted, or ``None``.
    fidelity
        Preset of the numerical resolution (:data:`~ns_granular.core.names.FIDELITY_NAMES`).
    budget_s
        Wall-time budget in seconds, or ``None``.
    observables
        The observables ``rtol`` applies to.
    options
        Configuration fields of the model over its preset, as ``(name, value)`` pairs
        (:attr:`Model.options` lists those a model takes).
    seed
        Seed of a model with a random stream (:attr:`Model.seeded`).
    """

    ask: str = "final"
    rtol: float | None = None
    fidelity: str = "default"
    budget_s: float | None = None
    observables: tuple[str, ...] = SOLVE_DEFAULT_OBSERVABLES
    options: tuple[tuple[str, Any], ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        if self.ask not in ASK_NAMES:
            raise ParameterError(f"{{ask}} {self.ask!r} is not one of {ASK_NAMES}", "ask")
        if self.fidelity not in FIDELITY_NAMES:
            msg = f"{{fidelity}} {self.fidelity!r} is not one of {FIDELITY_NAMES}"
            raise ParameterError(msg, "fidelity")
        if self.rtol is not None and not (math.isfinite(self.rtol) and self.rtol > 0):
            msg = f"{{rtol}} must be positive and finite, got {self.rtol!r}"
            raise ParameterError(msg, "rtol")
        if self.budget_s is not None and not (self.budget_s > 0):
            msg = f"{{budget_s}} must be positive, got {self.budget_s!r}"
            raise ParameterError(msg, "budget_s")
        unknown = [k for k in self.observables if k not in SOLVE_OBSERVABLE_NAMES]
        if unknown or not self.observables:
            msg = (
                f"{{observables}} = {tuple(self.observables)!r}: each must be one of "
                f"{', '.join(SOLVE_OBSERVABLE_NAMES)}"
            )
            raise ParameterError(msg, "observables")

    @property
    def option_dict(self) -> dict[str, Any]:
        """The options as a dictionary."""
        return dict(self.options)


@dataclass(frozen=True)
class RunControl:
    """How a run is watched and kept, apart from what it computes.

    Attributes
    ----------
    progress
        Show a progress bar.
    checkpoint
        Where a model that checkpoints (:attr:`~.Model.checkpoints`) writes its state and
        resumes from; the others ignore it.
    stop
        Polled by such a model: when it returns True the run writes its checkpoint and
        raises :class:`~ns_granular.core.interrupts.RunInterrupted`.
    """

    progress: bool = False
    checkpoint: Path | None = None
    stop: Callable[[], bool] | None = None


#: A run's control when none is given: no progress bar, no checkpoint.
QUIET = RunControl()


class Model(ABC):
    """A description of the free shear state (module docstring).

    A subclass sets the class attributes and implements :meth:`~.Model.configure`,
    :meth:`~.Model.cost_s` and :meth:`~.Model.run`; :meth:`~.Model.refusal` and
    :meth:`~.Model.model_error` have defaults (the ask, the reports and the 1D
    threshold; no model error known).
    """

    #: Its name in :data:`~ns_granular.core.names.SOLVE_MODEL_NAMES`.
    name: ClassVar[str]
    #: The equations it solves: models of the same equations (Newton and the time
    #: integrations of Navier-Stokes) share one model error.
    equations: ClassVar[str]
    #: What it can be asked (:data:`~ns_granular.core.names.ASK_NAMES`).
    asks: ClassVar[tuple[str, ...]] = ("final",)
    #: The observables it reports.
    reports: ClassVar[tuple[str, ...]] = SHEAR_OBSERVABLE_NAMES
    #: Whether it describes only states that vary along one axis (the 1D ansatz).
    one_dimensional: ClassVar[bool] = True
    #: The configuration fields a request's options may set.
    options: ClassVar[tuple[str, ...]] = ()
    #: Whether it has a random stream (a sweep runs it once per seed).
    seeded: ClassVar[bool] = False
    #: Whether :meth:`~.Model.run` checkpoints (and resumes) given a file.
    checkpoints: ClassVar[bool] = False
    #: Budget of a run given none, in seconds.
    default_budget_s: ClassVar[float] = math.inf

    def __repr__(self) -> str:
        return f"<model {self.name!r}>"

    def refusal(self, scene: Scene, request: Request) -> str | None:
        """Why the model cannot answer ``request`` about ``scene`` at all (None: it can).

        The default refuses an ask or an observable it does not have, and a 1D model a
        gas that clusters at every length, a box past the 2D stability boundary of the
        shear state where it was computed
        (:func:`~ns_granular.core.accuracy.stability_ratio`), and one past the HCS's
        clustering threshold.
        """
        if request.ask not in self.asks:
            return f"cannot answer '{request.ask}' (it answers {', '.join(self.asks)})"
        missing = [k for k in request.observables if k not in self.reports]
        if missing:
            return f"does not report {', '.join(missing)}"
        if not self.one_dimensional:
            return None
        if scene.clusters_at_every_length:
            c = scene.transport
            return (
                f"kappa* = {c.kappa_star:.4g} <= mu* = {c.mu_star:.4g} at alpha "
                f"{scene.alpha:g}, d {scene.dim}: the HCS clusters at every length (no "
                f"clustering length), so the 1D shear ansatz fails"
            )
        R, clustering = scene.ratio(), scene.clustering_ratio
        stable = stability_ratio(scene)
        if stable is not None and R > stable:
            return (
                f"L/L_c = {R:.4g} exceeds {stable:.4g}, where the 1D shear state of the "
                f"square box becomes unstable in 2D (an oscillatory mode along the bands): "
                f"the gas does not stay in it"
            )
        if clustering is not None and R > clustering:
            return (
                f"L/L_c = {R:.4g} exceeds the longitudinal threshold "
                f"{clustering:.4g}: the 1D shear ansatz fails"
            )
        return None

    def check_options(self, request: Request) -> None:
        """Refuse options the model does not take (ParameterError naming them)."""
        unknown = sorted(set(request.option_dict) - set(self.options))
        if unknown:
            takes = ", ".join(self.options) if self.options else "none"
            msg = f"model {self.name!r} has no option {unknown}; its options are {takes}"
            raise ParameterError(msg, "options")

    @abstractmethod
    def configure(self, scene: Scene, request: Request) -> Any:
        """The run's configuration: the fidelity preset, then the request's options.

        Raises
        ------
        ParameterError
            On an option the model does not take, or a bad value.
        """

    @abstractmethod
    def cost_s(self, config: Any) -> float:
        """Expected wall time of :meth:`~.Model.run` with ``config``, in seconds."""

    def describe_cost(self, config: Any) -> str:
        """The expected cost in words (a refusal over the budget quotes it)."""
        return f"{self.cost_s(config):g} s"

    @abstractmethod
    def run(self, config: Any, control: RunControl = QUIET) -> RunResult:
        """Run, and return the result (its status says whether it succeeded);
        ``control``: its progress bar, checkpoint and stop (:class:`RunControl`)."""

    def model_error(self, result: RunResult, observable: str) -> float:
        """Absolute model error of ``result``'s ``observable`` (NaN: unknown)."""
        return math.nan

    def attach_model_errors(self, result: RunResult) -> RunResult:
        """Give ``result`` the model errors of its observables, where they are known, so
        that its summary's ``<key>_error`` is the total.  The model errors are measured
        on the free shear state: a run that ends in another state gets none."""
        if not result.success or result.values.get("state", "shear") != "shear":
            return result
        for key in ERROR_KEYS:
            value = result.values.get(key)
            if isinstance(value, float) and math.isfinite(value):
                result.model_errors[key] = self.model_error(result, key)
        return result
