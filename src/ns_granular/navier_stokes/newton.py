"""Steady free shear states of the 1D Navier-Stokes model by Newton's method.

The discrete problem and the Newton iteration are :mod:`ns_granular.navier_stokes.problem`;
values, closure correction and error bounds come from
:func:`ns_granular.navier_stokes.shear_state.report_shear_state`, as for time
integration.

Examples
--------
>>> from ns_granular import Scene, SteadyConfig, solve_steady
>>> res = solve_steady(SteadyConfig(Scene(0.95, 2, L_over_Lc=1.2)))
>>> res.success, res.errors["A_n"] < 1e-6
(True, True)
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from ns_granular.core.io import annotate, metadata
from ns_granular.core.observables import ShearObservables
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene
from ns_granular.core.status import STATUS_SUCCESS
from ns_granular.core.theory import FreeShearTheory
from ns_granular.core.validate import check_alpha, check_integer, check_positive
from ns_granular.navier_stokes.closures import get_rheology
from ns_granular.navier_stokes.problem import (
    NewtonError,
    SteadyProblem,
    newton_iterate,
)
from ns_granular.navier_stokes.schemes import DEFAULT_SCHEME, get_scheme
from ns_granular.navier_stokes.shear_state import ShearStateReport, report_shear_state

__all__ = ["SteadyConfig", "SteadyResult", "solve_steady"]

Array = NDArray[Any]


@dataclass(frozen=True)
class SteadyConfig:
    """A steady solve of the 1D model.

    Attributes
    ----------
    scene
        Gas and box; ``L_over_Lc`` must exceed one.  Its initial condition is not used
        (Newton starts from the analytic theory or a given state).
    scheme
        Spatial discretisation (:data:`ns_granular.navier_stokes.schemes.SCHEMES`).
    grid
        Number of points; ``None`` takes the scheme's default.
    tol
        Max-norm of the residual at convergence.
    max_iter
        Newton iteration budget.
    error_estimate
        Also solve on a coarser grid and report the discretisation error.
    rheology
        Normal-stress closure (:data:`ns_granular.navier_stokes.closures.RHEOLOGIES`), evaluated to
        first order on the Navier-Stokes state; ``newtonian`` is Navier-Stokes.
    """

    scene: Scene
    _: dataclasses.KW_ONLY
    scheme: str = DEFAULT_SCHEME
    grid: int | None = None
    tol: float = 1e-11
    max_iter: int = 30
    error_estimate: bool = True
    rheology: str = "newtonian"

    def __post_init__(self) -> None:
        if not isinstance(self.scene, Scene):
            msg = f"SteadyConfig needs a Scene, got {self.scene!r}"
            raise ValueError(msg)
        check_alpha(self.scene.alpha, inelastic=True)
        self.scene.require_shear_box()
        scheme = get_scheme(self.scheme)
        grid = scheme.default_grid if self.grid is None else self.grid
        object.__setattr__(self, "grid", scheme.check_points(grid))
        check_positive(self.tol, "tol")
        check_integer(self.max_iter, "max_iter", minimum=1)
        get_rheology(self.rheology)

    @property
    def L_over_Lc(self) -> float:
        return self.scene.ratio()

    @property
    def points(self) -> int:
        assert self.grid is not None
        return self.grid


@dataclass(kw_only=True)
class SteadyResult(RunResult):
    """A steady state (the common :class:`~ns_granular.core.results.RunResult`).

    A failed solve (Newton did not converge, or converged to a state that is not a
    shear state) has ``status`` :data:`~ns_granular.core.status.STATUS_FAILED`, the
    reason in ``message``, no values and ``None`` for the state's attributes.

    Attributes
    ----------
    fields
        (4, N) array of n, u_x, u_y, T.
    beta
        :math:`d\\ln\\theta/ds = -2\\zeta^*_S`.
    observables
        Shear observables of the state.
    theory
        The paper's small-amplitude predictions for the same scene.
    residual_history
        The max-norm residual after each Newton iteration (``cost`` holds their
        number, ``extra`` the last).
    """

    fields: Array | None
    beta: float
    observables: ShearObservables | None
    theory: FreeShearTheory
    residual_history: list[float]

    @property
    def residual(self) -> float:
        """Final max-norm residual (NaN for a failed solve)."""
        return self.residual_history[-1] if self.residual_history else math.nan

    @property
    def iterations(self) -> int:
        """Newton iterations."""
        return int(self.cost["iterations"])


def solve_steady(
    config: SteadyConfig,
    *,
    initial: Array | None = None,
    problem: SteadyProblem | None = None,
) -> SteadyResult:
    """Newton solve of the steady free shear state of the 1D model.

    Parameters
    ----------
    config
        What to solve.
    initial
        Initial fields (4N values, e.g. a neighbouring solution); the analytic theory by
        default.
    problem
        A :class:`~ns_granular.navier_stokes.problem.SteadyProblem` to reuse (same
        alpha, dim, grid, scheme).

    Returns
    -------
    SteadyResult
        With ``status`` :data:`~ns_granular.core.status.STATUS_FAILED` when Newton does
        not converge, or converges to a state that is not a shear state.

    Raises
    ------
    ValueError
        When ``initial`` has the wrong size.
    """
    t0 = time.perf_counter()
    scene = config.scene
    prob = problem or SteadyProblem.for_scene(scene, config.points, scheme=config.scheme)
    R = config.L_over_Lc
    guess = prob.theory_guess(R) if initial is None else np.asarray(initial, float).ravel()
    if guess.size != prob.size:
        msg = f"initial fields must have {prob.size} values (4 x grid), got {guess.size}"
        raise ValueError(msg)
    theory = scene.theory("paper")
    try:
        z, hist = newton_iterate(
            lambda z: prob.residual(z, R),
            lambda z: prob.jacobian(z, R),
            np.concatenate([guess, [0.0, 0.0]]),
            tol=config.tol,
            max_iter=config.max_iter,
            what=f"L/L_c = {R}",
        )
    except NewtonError as err:
        return _failed(config, str(err), theory, t0)
    fields = z[: prob.size]
    obs, _ = prob.observables(fields, R)
    if obs.state != "shear":
        msg = (
            f"Newton converged to a '{obs.state}' state, not a shear state, at "
            f"L/L_c = {R}; start from a shear-state guess"
        )
        return _failed(config, msg, theory, t0, iterations=len(hist) - 1)
    report = report_shear_state(
        prob,
        fields,
        R,
        rheology=config.rheology,
        tol=config.tol,
        error_estimate=config.error_estimate,
    )
    wall_s = time.perf_counter() - t0
    return SteadyResult(
        scene=scene,
        config=config,
        status=STATUS_SUCCESS,
        message=f"converged in {len(hist) - 1} Newton iterations",
        values=report.values,
        errors=report.errors,
        wall_s=wall_s,
        cost={"iterations": len(hist) - 1},
        dataset=_steady_dataset(config, prob, report, wall_s),
        extra={"beta": report.beta, "residual": hist[-1], **report.extra},
        fields=report.fields,
        beta=report.beta,
        observables=report.observables,
        theory=theory,
        residual_history=hist,
    )


def _failed(
    config: SteadyConfig, message: str, theory: FreeShearTheory, t0: float, iterations: int = 0
) -> SteadyResult:
    """The result of a solve that found no shear state: the reason, no values."""
    return SteadyResult.failed(
        config,
        message,
        time.perf_counter() - t0,
        cost={"iterations": iterations},
        fields=None,
        beta=math.nan,
        observables=None,
        theory=theory,
        residual_history=[],
    )


def _steady_dataset(
    config: SteadyConfig, prob: SteadyProblem, report: ShearStateReport, wall_s: float
) -> xr.Dataset:
    R = config.L_over_Lc
    ds = xr.Dataset(
        {"fields": (("field", "x"), report.fields)},
        coords={"field": list(prob.eq.field_names), "x": prob.x(R)},
        attrs=metadata(
            config,
            beta=report.beta,
            wall_s=wall_s,
            **{**report.observables.as_dict(), **report.attrs()},
        ),
    )
    annotate(ds)
    return ds
