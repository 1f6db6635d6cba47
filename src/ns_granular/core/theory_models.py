r"""The two closed-form theories as :class:`~ns_granular.core.model.Model` s.

``paper`` is the paper's small-amplitude theory (eqs. 3.20-3.26), ``wnl`` the
consistent weakly nonlinear theory (:class:`~ns_granular.core.theory.WeaklyNonlinearShear`).
Both cost microseconds and have no numerical error; their model error is their distance
from full Navier-Stokes (``data/model_error.nc``, the largest value of the surrounding
grid cell) plus Navier-Stokes' own distance from the DSMC where the DSMC measured it: a
theory is no closer to the particles than the equations it approximates.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import ClassVar

import xarray as xr

from ns_granular.core.accuracy import (
    bound_from_relative,
    measured_bound,
    ns_model_error,
    theory_model_error,
)
from ns_granular.core.io import metadata
from ns_granular.core.model import QUIET, Model, Request, RunControl
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene
from ns_granular.core.status import STATUS_SUCCESS

__all__ = ["PAPER", "WNL", "TheoryConfig", "TheoryModel"]


@dataclass(frozen=True)
class TheoryConfig:
    """A theory's configuration: its scene and which theory."""

    scene: Scene
    theory: str


class TheoryModel(Model):
    """A closed-form theory of the free shear state (module docstring)."""

    equations: ClassVar[str] = "theory"

    def __init__(self, name: str) -> None:
        self.name = name  # type: ignore[misc]
        self.equations = name  # type: ignore[misc]

    def configure(self, scene: Scene, request: Request) -> TheoryConfig:
        self.check_options(request)
        scene.require_shear_box()
        return TheoryConfig(scene, self.name)

    def cost_s(self, config: TheoryConfig) -> float:
        return 1e-5

    def run(self, config: TheoryConfig, control: RunControl = QUIET) -> RunResult:
        t0 = time.perf_counter()
        try:
            th = config.scene.theory(self.name)
        except ValueError as err:  # past the theory's range (A >= 1, B >= 4, ...)
            return RunResult.failed(config, str(err), time.perf_counter() - t0)
        values = {
            "A_n": th.A,
            "A_T": th.A,
            "omega_tilde": th.omega_tilde,
            "cooling_ratio": th.cooling_ratio,
            "energy_ratio": th.energy_ratio,
        }
        return RunResult(
            scene=config.scene,
            config=config,
            status=STATUS_SUCCESS,
            message=f"the {self.name} theory",
            values=values,
            errors=dict.fromkeys(values, 0.0),
            wall_s=time.perf_counter() - t0,
            cost={},
            dataset=xr.Dataset(attrs=metadata(config, **values)),
        )

    def model_error(self, result: RunResult, observable: str) -> float:
        # |theory - DSMC| <= |theory - NS| + |NS - DSMC|, with |NS| <= |theory| + the first
        scene, value = result.scene, float(result.values[observable])
        to_ns = measured_bound(scene, theory_model_error(self.name, scene, observable), value)
        ns = ns_model_error(scene, observable)
        if not math.isfinite(ns) or not math.isfinite(to_ns):
            return to_ns
        return to_ns + bound_from_relative(ns, abs(value) + to_ns)


#: The paper's small-amplitude theory.
PAPER = TheoryModel("paper")
#: The consistent weakly nonlinear theory.
WNL = TheoryModel("wnl")
