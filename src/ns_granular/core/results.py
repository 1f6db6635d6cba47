"""One result contract for every run, in the manner of scipy's ``OdeResult``.

Every model returns a :class:`RunResult` (or a subclass) with

* ``scene`` and ``config``: what was run;
* ``status`` and ``message``: whether it did what was asked, as a code and in words,
  after scipy's ``OdeResult``: :data:`~.status.STATUS_SUCCESS` (0, converged or finished),
  :data:`~.status.STATUS_STOPPED` (1, stopped early by a budget, ``s_max`` or ``tau_max``),
  :data:`~.status.STATUS_INTERRUPTED` (2, stopped by SIGINT or SIGTERM with what it reached kept)
  and :data:`~.status.STATUS_FAILED` (-1, the computation failed: Newton diverged, a blow-up);
  ``success`` is ``status == 0``.  A computational failure returns a result; bad input
  raises :class:`~ns_granular.core.validate.ParameterError`; an interrupt that keeps
  nothing raises :class:`~ns_granular.core.interrupts.RunInterrupted`, which no model
  catches;
* ``values``, ``errors`` and ``model_errors``: the observables, the absolute numerical
  error bound of each where the method can give one (NaN where it cannot), and the
  absolute model error bound where it is known (against the next more complete
  description);
* ``wall_s`` and ``cost``: wall time and the work done (steps, evaluations,
  particle-steps);
* ``dataset``: an xarray Dataset with attrs, and :meth:`RunResult.summary`, the flat
  dictionary the CLI prints (JSON with ``--json``).

Every summary names errors alike: ``<key>_numerical_error``, ``<key>_model_error`` and
``<key>_error``, their sum, the total; all absolute, in the observable's units.  A part
that is not known is ``None`` (and so is the total then); an observable with neither
part known has no error keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Self

import numpy as np
import xarray as xr

from ns_granular.core import names
from ns_granular.core.io import metadata
from ns_granular.core.scene import Scene
from ns_granular.core.status import (
    STATUS_FAILED,
    STATUS_INTERRUPTED,
    STATUS_STOPPED,
    STATUS_SUCCESS,
    STATUS_WORDS,
)

__all__ = [
    "ERROR_KEYS",
    "STATUS_FAILED",
    "STATUS_INTERRUPTED",
    "STATUS_STOPPED",
    "STATUS_SUCCESS",
    "RunResult",
]

#: Observables that carry an error estimate, as ``<name>_error`` in summaries.
ERROR_KEYS = names.ERROR_KEYS


@dataclass
class RunResult:
    """The common result of every run.

    Attributes
    ----------
    scene, config
        The physical set-up and the run's numerical configuration.
    status, message
        Outcome (module docstring), in words too; :attr:`success` is ``status == 0``.
    values
        Observables by name (floats, or strings for labels).
    errors
        Absolute numerical error estimates by observable name, in the observable's own
        units.  A model fills in those it can give; every observable of
        :data:`ERROR_KEYS` among the values that it leaves out is NaN (unknown).
    wall_s
        Wall time of the computation in seconds.
    cost
        Work done: steps, right-hand-side evaluations, particle-steps, ...
    dataset
        The data, with attrs for every parameter.
    """

    scene: Scene
    config: Any
    status: int
    message: str
    values: dict[str, Any]
    errors: dict[str, float]
    wall_s: float
    cost: dict[str, float | int]
    dataset: xr.Dataset
    extra: dict[str, Any] = field(default_factory=dict)
    model_errors: dict[str, float] = field(default_factory=dict)

    #: Whether ``errors`` bound the numerical error; a particle run's are standard
    #: errors, which its summary shows as ``<key>_stderr``, with no error keys.
    errors_are_bounds: ClassVar[bool] = True

    def __post_init__(self) -> None:
        if self.status not in STATUS_WORDS:
            msg = f"status {self.status!r} is not one of {sorted(STATUS_WORDS)}"
            raise ValueError(msg)
        for key in ERROR_KEYS:
            if key in self.values:
                self.errors.setdefault(key, math.nan)

    @property
    def success(self) -> bool:
        """Whether the run did what was asked (``status == 0``)."""
        return self.status == STATUS_SUCCESS

    def table(self, title: str) -> list[str]:
        """The result as the command line prints it without ``--json``: ``title``, then
        :meth:`summary` as an aligned two-column table (a result with more structure,
        such as a branch, overrides it)."""
        summary = self.summary()
        width = max(len(k) for k in summary)
        return [title, *(f"  {k:<{width}}  {_plain_text(v)}" for k, v in summary.items())]

    @classmethod
    def failed(cls, config: Any, message: str, wall_s: float, **fields: Any) -> Self:
        """The result of a computation that failed (status
        :data:`~.status.STATUS_FAILED`): its reason, no values, and a dataset holding the
        configuration; ``fields``: a subclass's own."""
        return cls(
            scene=config.scene,
            config=config,
            status=STATUS_FAILED,
            message=message,
            values={},
            errors={},
            wall_s=wall_s,
            cost=fields.pop("cost", {}),
            dataset=xr.Dataset(attrs=metadata(config, message=message)),
            **fields,
        )

    def sweep_data(self) -> xr.Dataset:
        """The data a sweep's member keeps of this result beside its scalars: none by
        default (a measurement's mean profiles, where it has them)."""
        return xr.Dataset()

    def error(self, name: str) -> float:
        """The error this result claims for ``name``: its numerical error bound, plus its
        model error bound where the result carries one (NaN if unknown)."""
        numerical = self.numerical_error(name)
        return numerical + self.model_error(name) if name in self.model_errors else numerical

    def numerical_error(self, name: str) -> float:
        """Absolute numerical error bound of ``name`` (NaN if unknown)."""
        return float(self.errors.get(name, math.nan))

    def model_error(self, name: str) -> float:
        """Absolute model error bound of ``name`` (NaN if unknown)."""
        return float(self.model_errors.get(name, math.nan))

    def error_summary(self) -> dict[str, float | None]:
        """The error keys of :meth:`summary` (module docstring), by observable."""
        out: dict[str, float | None] = {}
        if not self.errors_are_bounds:
            return out
        for key in self.values:
            numerical, model = _known(self.numerical_error(key)), _known(self.model_error(key))
            if numerical is None and model is None:
                continue
            total = numerical + model if numerical is not None and model is not None else None
            out[f"{key}_error"] = total
            out[f"{key}_numerical_error"] = numerical
            out[f"{key}_model_error"] = model
        return out

    def summary(self) -> dict[str, Any]:
        """Flat dictionary: the scene, the values with their errors, status and cost."""
        out: dict[str, Any] = {
            "alpha": self.scene.alpha,
            "dim": self.scene.dim,
            "L": self.scene.L,
            "L_over_Lc": self.scene.L_over_Lc,
        }
        initial = self.scene.initial.as_dict()
        if hasattr(self.config, "seed"):  # a particle run: its own random stream
            out["seed"] = self.config.seed
        elif initial.get("kind") == "hcs_noise" and getattr(
            self.config, "starts_from_scene_initial", False
        ):  # a run that starts from the scene's noise: echo its inputs
            out.update(noise=initial["amplitude"], seed=initial["seed"])
        errors = self.error_summary()
        for key, value in self.values.items():
            out[key] = _plain(value)
            for part in ("error", "numerical_error", "model_error"):
                if f"{key}_{part}" in errors:
                    out[f"{key}_{part}"] = errors[f"{key}_{part}"]
        out.update({k: _plain(v) for k, v in self.extra.items()})
        out.update(success=self.success, status=self.status, message=self.message)
        out.update(self.cost)
        out["wall_s"] = self.wall_s
        return out


def _plain(value: Any) -> Any:
    """A numpy scalar as the Python number it holds (summaries are plain data)."""
    return value.item() if isinstance(value, np.generic) else value


def _plain_text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list) and value and all(isinstance(v, float) for v in value):
        return "[" + ", ".join(f"{v:.6g}" for v in value) + "]"
    return str(value)


def _known(value: float) -> float | None:
    """A finite error as a plain float; None where it is unknown."""
    return float(value) if math.isfinite(value) else None
