r"""The granular Navier-Stokes models as :class:`~ns_granular.core.model.Model` s.

``newton`` solves the steady 1D equations (spectral, with error bounds),
``evolve-1d`` and ``evolve-2d`` integrate them in time from the scene's initial
condition (HCS + noise by default) until the state is steady.  Their grids come from
the fidelity presets (``data/fidelity.json``); their model error, shared (they solve
the same equations), is their distance from the DSMC where the DSMC measured it
(``data/ns_vs_dsmc.json``), and unknown elsewhere.

Importing this module imports neither py-pde nor numba: each model imports its solver
when it runs.
"""

from __future__ import annotations

import math
import time
from typing import Any, ClassVar

from ns_granular.core.accuracy import measured_bound, ns_model_error, presets
from ns_granular.core.model import QUIET, Model, Request, RunControl
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene

__all__ = [
    "EVOLVE_1D",
    "EVOLVE_2D",
    "EVOLVE_BUDGET_SHARE",
    "EVOLVE_GROWTH_TIMES",
    "NEWTON",
    "EvolveModel",
    "NewtonModel",
    "evolve_s_max",
]

#: Share of a budget given to the time integration itself (the compilation, the set-up
#: and the error estimates take the rest).
EVOLVE_BUDGET_SHARE = 0.5
#: Growth times 1/sigma of the shear mode a time integration is given to reach the
#: steady state: ln(A / noise) ~ 5 to grow, and ln(1e9)/2 ~ 10 to settle to the
#: residual tolerance at the relaxation rate 2 sigma.
EVOLVE_GROWTH_TIMES = 20.0
#: The rheology of the Navier-Stokes equations themselves (no normal-stress closure).
NEWTONIAN = "newtonian"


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


class _NavierStokes(Model):
    """What the Navier-Stokes models share: the presets, the model error."""

    equations: ClassVar[str] = "navier-stokes"

    def _grid(self, request: Request) -> int:
        return int(presets()[self.name][request.fidelity]["grid"])

    def cost_s(self, config: Any) -> float:
        fidelity = {int(p["grid"]): p for p in presets()[self.name].values()}
        preset = fidelity.get(int(config.grid), presets()[self.name]["accurate"])
        return float(preset["cost_s"])

    def model_error(self, result: RunResult, observable: str) -> float:
        """Navier-Stokes' distance from the DSMC where it was measured; unknown for a
        normal-stress closure's values (no closure was measured against the DSMC)."""
        if result.config.rheology != NEWTONIAN:
            return math.nan
        value = float(result.values[observable])
        return measured_bound(result.scene, ns_model_error(result.scene, observable), value)


class NewtonModel(_NavierStokes):
    """Full 1D Navier-Stokes, steady, by Newton (spectral)."""

    name: ClassVar[str] = "newton"
    options: ClassVar[tuple[str, ...]] = ("scheme", "grid", "tol", "max_iter", "rheology")

    def configure(self, scene: Scene, request: Request) -> Any:
        from ns_granular.navier_stokes.newton import SteadyConfig

        self.check_options(request)
        return SteadyConfig(scene, **{"grid": self._grid(request), **request.option_dict})

    def run(self, config: Any, control: RunControl = QUIET) -> RunResult:
        from ns_granular.navier_stokes.newton import solve_steady

        return solve_steady(config)


class EvolveModel(_NavierStokes):
    """Time integration of the Navier-Stokes equations in 1D or 2D until steady."""

    options: ClassVar[tuple[str, ...]] = (
        "scheme",
        "grid",
        "s_max",
        "solver",
        "dt",
        "steady_tol",
        "rheology",
    )

    def __init__(self, geometry: str) -> None:
        self.geometry = geometry
        self.name = f"evolve-{geometry}"  # type: ignore[misc]
        if geometry == "2d":
            self.asks = ("final", "transient", "field")  # type: ignore[misc]
            self.one_dimensional = False  # type: ignore[misc]
            self.options = tuple(o for o in EvolveModel.options if o != "rheology")  # type: ignore[misc]
        else:
            self.asks = ("final", "transient")  # type: ignore[misc]

    def refusal(self, scene: Scene, request: Request) -> str | None:
        """The default refusals, and the 2D geometry's: hard disks only."""
        if self.geometry == "2d" and scene.dim != 2:
            return f"the 2d geometry is for hard disks (d = 2), not d = {scene.dim}"
        return super().refusal(scene, request)

    def configure(self, scene: Scene, request: Request) -> Any:
        from ns_granular.navier_stokes.evolve import EvolveConfig

        self.check_options(request)
        fields: dict[str, Any] = {"grid": self._grid(request), **request.option_dict}
        if request.budget_s is not None:
            # the integration's own budget; compilation and the error estimate come on top
            fields.setdefault("wall_budget_s", EVOLVE_BUDGET_SHARE * request.budget_s)
        fields.setdefault("s_max", evolve_s_max(scene))
        return EvolveConfig(scene, geometry=self.geometry, **fields)

    def run(self, config: Any, control: RunControl = QUIET) -> RunResult:
        from ns_granular.navier_stokes.evolve import evolve
        from ns_granular.navier_stokes.trackers import SimulationBlowUp

        t0 = time.perf_counter()
        try:
            return evolve(config, progress=control.progress)
        except SimulationBlowUp as err:
            return RunResult.failed(config, str(err), time.perf_counter() - t0)


#: Newton on the steady 1D equations.
NEWTON = NewtonModel()
#: Time integration in 1D.
EVOLVE_1D = EvolveModel("1d")
#: Time integration in 2D.
EVOLVE_2D = EvolveModel("2d")
