r"""The kinetic descriptions as :class:`~ns_granular.core.model.Model` objects:
``kinetic``, the Shakhov equation solved deterministically for its steady shear state
(:mod:`ns_granular.kinetic.steady`), and ``boltzmann``, the inelastic Boltzmann equation
of hard disks itself (:mod:`ns_granular.kinetic.boltzmann_steady`).

The Shakhov model's model error is its distance from the DSMC where the DSMC measured it
(``data/kinetic_vs_dsmc.json``, ``studies/kinetic_vs_dsmc.py``), for the Shakhov model
only; it is known before the run, so a request whose ``rtol`` it cannot meet is refused
without solving.  The Boltzmann equation is the DSMC's limit, with no free parameter:
its model error is zero, and its numerical error is its error against that equation.
Importing this module imports no numba.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from ns_granular.core.accuracy import kinetic_model_error, measured_bound
from ns_granular.core.model import QUIET, Model, Request, RunControl
from ns_granular.core.names import SOLVE_OBSERVABLE_NAMES
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene

__all__ = ["BOLTZMANN", "KINETIC", "BoltzmannModel", "KineticModel"]

#: Share of a budget given to the kinetic iteration itself (the error estimate's two
#: coarser solves take the rest).
KINETIC_BUDGET_SHARE = 0.5
#: The smallest relative numerical error of the Boltzmann solve's default grid, by
#: observable, over the 21 points with an error estimate of
#: ``studies/kinetic_vs_dsmc.py compute --models boltzmann`` (alpha 0.9-0.97, L/L_c
#: 1.05-1.5): an ``rtol`` below it is out of the default grid's reach.
BOLTZMANN_LEAST_RELATIVE_ERROR = {
    "A_n": 1.3e-3, "A_T": 9e-4, "omega_tilde": 5e-5, "cooling_ratio": 1.8e-5,
    "energy_ratio": 1.4e-5, "a_xx": 4e-4,
}  # fmt: skip
#: The Boltzmann solve's options that change its grid.
BOLTZMANN_GRID_OPTIONS = ("nx", "nv", "c_max", "angles", "phi_points")
#: The kinetic model whose model error was measured against the DSMC.
MEASURED_KINETIC_MODEL = "shakhov"


class _SteadyKinetic(Model):
    """What the steady kinetic solves share: a fixed typical cost, and a budget of
    which the iteration gets its share."""

    #: Typical wall time on the project's 2-core machine, in seconds.
    typical_cost_s: ClassVar[float]

    def config_fields(self, request: Request) -> dict[str, Any]:
        """The request's options, checked, with the iteration's share of the budget."""
        self.check_options(request)
        fields = request.option_dict
        if request.budget_s is not None:
            fields.setdefault("wall_budget_s", KINETIC_BUDGET_SHARE * request.budget_s)
        return fields

    def cost_s(self, config: Any) -> float:
        return self.typical_cost_s


class KineticModel(_SteadyKinetic):
    """The Shakhov kinetic model, steady, deterministic."""

    name: ClassVar[str] = "kinetic"
    equations: ClassVar[str] = "kinetic"
    reports: ClassVar[tuple[str, ...]] = SOLVE_OBSERVABLE_NAMES
    options: ClassVar[tuple[str, ...]] = ("model", "nx", "nv", "c_max", "tol", "max_iter")
    typical_cost_s: ClassVar[float] = 20.0

    def refusal(self, scene: Scene, request: Request) -> str | None:
        """The default refusals, and an ``rtol`` that its measured model error alone
        exceeds (``e / (1 - e)`` relative), or where that error is unknown."""
        reason = super().refusal(scene, request)
        if reason is not None or request.rtol is None:
            return reason
        if request.option_dict.get("model", MEASURED_KINETIC_MODEL) != MEASURED_KINETIC_MODEL:
            return "the model error of this kinetic model is unknown (not measured)"
        for key in request.observables:
            e = kinetic_model_error(scene, key)
            if not math.isfinite(e):
                return f"the model error of {key} is unknown here (not measured against the DSMC)"
            if e >= 1 or e / (1 - e) > request.rtol:
                return f"{key} model error {e:.2g} > rtol {request.rtol:g} (before solving)"
        return None

    def configure(self, scene: Scene, request: Request) -> Any:
        from ns_granular.kinetic.steady import KineticConfig

        return KineticConfig(scene, **self.config_fields(request))

    def run(self, config: Any, control: RunControl = QUIET) -> RunResult:
        from ns_granular.kinetic.steady import solve_kinetic

        return solve_kinetic(config)

    def model_error(self, result: RunResult, observable: str) -> float:
        if result.config.model != MEASURED_KINETIC_MODEL:
            return math.nan
        value = float(result.values[observable])
        return measured_bound(result.scene, kinetic_model_error(result.scene, observable), value)


#: The Shakhov kinetic model.
KINETIC = KineticModel()


class BoltzmannModel(_SteadyKinetic):
    """The inelastic Boltzmann equation of hard disks, steady, deterministic."""

    name: ClassVar[str] = "boltzmann"
    equations: ClassVar[str] = "boltzmann"
    reports: ClassVar[tuple[str, ...]] = SOLVE_OBSERVABLE_NAMES
    options: ClassVar[tuple[str, ...]] = (
        "nx", "nv", "c_max", "angles", "phi_points", "tol", "max_iter",
    )  # fmt: skip
    #: Error estimate included (``benchmarks/boltzmann_speed.py``): 50-60 s at L/L_c
    #: 1.2, minutes at 1.5.
    typical_cost_s: ClassVar[float] = 90.0

    def refusal(self, scene: Scene, request: Request) -> str | None:
        """The default refusals, a gas other than disks, and on the default grid an
        ``rtol`` below its smallest measured numerical error (before solving)."""
        if scene.dim != 2:
            return f"the Boltzmann solver is built for hard disks (d = 2), not d = {scene.dim}"
        reason = super().refusal(scene, request)
        options = request.option_dict
        if reason is not None or request.rtol is None:
            return reason
        if any(k in options for k in BOLTZMANN_GRID_OPTIONS):
            return None
        for key in request.observables:
            least = BOLTZMANN_LEAST_RELATIVE_ERROR[key]
            if least > request.rtol:
                return (
                    f"{key}: the default grid's numerical error is at least {least:.2g} "
                    f"relative (measured over the sweep), above rtol {request.rtol:g} "
                    f"(before solving; options nx, nv, c_max refine it)"
                )
        return None

    def configure(self, scene: Scene, request: Request) -> Any:
        from ns_granular.kinetic.boltzmann_steady import BoltzmannConfig

        return BoltzmannConfig(scene, **self.config_fields(request))

    def run(self, config: Any, control: RunControl = QUIET) -> RunResult:
        from ns_granular.kinetic.boltzmann_steady import solve_boltzmann

        return solve_boltzmann(config, progress=control.progress)

    def model_error(self, result: RunResult, observable: str) -> float:
        return 0.0  # the DSMC's limit itself: its error is all numerical


#: The inelastic Boltzmann equation of hard disks.
BOLTZMANN = BoltzmannModel()
