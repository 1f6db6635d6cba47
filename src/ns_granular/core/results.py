"""One result contract for every run, in the manner of scipy's ``OdeResult``.

Every model returns a :class:`RunResult` (or a subclass) with

* ``scene`` and ``config``: what was run;
* ``success``, ``status`` and ``message``: whether it did what was asked, as a code
  (:data:`STATUS_SUCCESS`, :data:`STATUS_NOT_CONVERGED`) and in words;
* ``values`` and ``errors``: the observables and, where the method can give one, an
  absolute numerical error estimate for each (NaN where it cannot);
* ``wall_s`` and ``cost``: wall time and the work done (steps, evaluations,
  particle-steps);
* ``dataset``: an xarray Dataset with attrs, and :meth:`RunResult.summary`, the flat
  dictionary the CLI prints (JSON with ``--json``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from ns_granular.core import names
from ns_granular.core.scene import Scene

__all__ = [
    "ERROR_KEYS",
    "STATUS_NOT_CONVERGED",
    "STATUS_SUCCESS",
    "RunResult",
]

#: The run did what was asked (converged, finished its schedule).
STATUS_SUCCESS = 0
#: The run stopped before converging (time, step or wall-time budget).
STATUS_NOT_CONVERGED = 1

#: Observables that carry an error estimate, as ``<name>_error`` in summaries.
ERROR_KEYS = names.ERROR_KEYS


@dataclass
class RunResult:
    """The common result of every run.

    Attributes
    ----------
    scene, config
        The physical set-up and the run's numerical configuration.
    success, message
        Outcome, in words too; :attr:`status` follows from ``success``.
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
    success: bool
    message: str
    values: dict[str, Any]
    errors: dict[str, float]
    wall_s: float
    cost: dict[str, float | int]
    dataset: xr.Dataset
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in ERROR_KEYS:
            if key in self.values:
                self.errors.setdefault(key, math.nan)

    @property
    def status(self) -> int:
        """:data:`STATUS_SUCCESS`, or :data:`STATUS_NOT_CONVERGED` for a run that stopped
        before doing what was asked."""
        return STATUS_SUCCESS if self.success else STATUS_NOT_CONVERGED

    def error(self, name: str) -> float:
        """Numerical error estimate of ``name`` (NaN if unknown)."""
        return float(self.errors.get(name, math.nan))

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
        for key, value in self.values.items():
            out[key] = _plain(value)
            if key in self.errors:
                out[f"{key}_error"] = _plain(self.errors[key])
        out.update({k: _plain(v) for k, v in self.extra.items()})
        out.update(success=self.success, status=self.status, message=self.message)
        out.update(self.cost)
        out["wall_s"] = self.wall_s
        return out


def _plain(value: Any) -> Any:
    """A numpy scalar as the Python number it holds (summaries are plain data)."""
    return value.item() if isinstance(value, np.generic) else value
