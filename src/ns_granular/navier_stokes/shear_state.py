r"""The one post-processing of a converged 1D free shear state, for Newton and time
integration alike: its values, the closure correction, and an error bound on each value.

A run hands over its state as a 1D profile at the solver's phase (a 2D run's fields
averaged along the flow: :func:`solver_profile`) together with the values it measured.
:func:`report_shear_state` then

1. applies the normal-stress closure, if any (:mod:`ns_granular.navier_stokes.closures`),
   to the run's own state;
2. polishes the profile by Newton on the run's grid to ``tol`` (:math:`z^*`), takes one
   more Newton step (:math:`z^* + \delta`) and solves again on a coarser grid
   (:func:`coarse_grid`);
3. bounds the error of every value Q by

   .. math::
       |Q_\text{run} - Q(z^*)| + s_N\,|Q(z^*) - Q(z^* + \delta)|
       + \epsilon_h\bigl(Q(z^*), Q_\text{coarse}\bigr) + \epsilon_\text{fp}\,|Q| ,

   the run's distance from the discrete fixed point, the nonlinear solver's own
   tolerance (one Newton step estimates the distance of :math:`z^*` from the exact
   discrete solution; :data:`SOLVER_SAFETY` :math:`= s_N`), the discretisation error
   (:func:`error_from_pair`) and a floating-point floor (:data:`ROUNDOFF`).

Every value is evaluated by the same function (:func:`state_values`) on every state, so
a closure-corrected value carries the error of the corrected quantity, not that of
the Navier-Stokes state it corrects.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ns_granular.core.observables import ShearObservables
from ns_granular.core.results import ERROR_KEYS
from ns_granular.navier_stokes.closures import (
    NORMAL_STRESS_KEYS,
    Rheology,
    get_rheology,
    normal_stress_correction,
)
from ns_granular.navier_stokes.problem import (
    NewtonError,
    SteadyProblem,
    newton_polish,
    resample_profile,
)
from ns_granular.navier_stokes.schemes import get_scheme

__all__ = [
    "RICHARDSON_SAFETY",
    "ROUNDOFF",
    "SOLVER_SAFETY",
    "SPECTRAL_SAFETY",
    "ShearStateReport",
    "coarse_grid",
    "error_from_pair",
    "report_shear_state",
    "solver_profile",
    "state_values",
]

logger = logging.getLogger(__name__)

Array = NDArray[Any]

#: Safety factor on a two-grid Richardson estimate of a finite-order scheme (Roache's
#: grid convergence index uses 1.25 with an observed order; the order here is known).
RICHARDSON_SAFETY = 1.25
#: A spectral scheme's error is estimated by a grid of this many fewer points, whose
#: error is about a hundred times the fine grid's ...
SPECTRAL_COARSE_STEP = 4
#: ... times this safety factor on the difference: spectral errors may change sign
#: between grids, so the difference alone can fall short of the coarse grid's error.
SPECTRAL_SAFETY = 2.0
#: Fewest points of any grid (as :meth:`ns_granular.navier_stokes.schemes.Scheme.check_points`).
MIN_POINTS = 8
#: Factor on the change of a value under one more Newton step: the step estimates the
#: distance from the exact discrete solution to first order only.
SOLVER_SAFETY = 2.0
#: Relative floor of every error: double-precision round-off (2.2e-16) amplified by the
#: conditioning of the dense steady Jacobian (about 1e2 to 1e3 on the default grids).
ROUNDOFF = 1e-13


def coarse_grid(scheme: str, points: int) -> int | None:
    """The coarser grid of the error estimate: half (fd2) or 4 points fewer (spectral).

    ``None`` when no valid coarser grid exists (fewer than 8 points, or an even one for
    a spectral scheme): the error is then unknown, not zero.
    """
    sch = get_scheme(scheme)
    coarse = points - SPECTRAL_COARSE_STEP if sch.odd_points else points // 2
    coarse = max(coarse, MIN_POINTS + 1 if sch.odd_points else MIN_POINTS)
    return coarse if coarse < points else None


def error_from_pair(scheme: str, fine: float, coarse: float, ratio: float) -> float:
    """Absolute error estimate of the fine-grid value from a fine/coarse pair.

    ``ratio`` is the ratio of the grids' points (fine over coarse).
    """
    order = get_scheme(scheme).order
    if math.isinf(order):
        return SPECTRAL_SAFETY * abs(fine - coarse)  # the coarse grid's error, bounded
    return RICHARDSON_SAFETY * abs(fine - coarse) / (ratio**order - 1)


def solver_profile(data: Array, obs: ShearObservables, points: int, length: float) -> Array:
    """A run's fields (1D or 2D, ``(4, points, ...)``) as the 1D profile of the steady
    solver: averaged along the flow, u_x and u_y exchanged for a flow along x, shifted
    to the solver's phase (:math:`u_y \\propto \\sin k_m x`).  Returns ``(4, points)``."""
    f = np.asarray(data, float).reshape(4, data.shape[1], -1)
    if obs.direction == "x":  # flow along x: gradients along y, u_x plays u_y's part
        prof = np.stack([f[0].mean(0), f[2].mean(0), f[1].mean(0), f[3].mean(0)])
    else:
        prof = f.mean(axis=2)
    return resample_profile(prof, points, length, shift=obs.phase)


def state_values(
    problem: SteadyProblem, fields: Array, R: float, rheology: Rheology
) -> tuple[dict[str, Any], Array, float, ShearObservables]:
    """The reported values of a 1D state, closure-corrected for a non-Newtonian rheology.

    Returns the values (the observables, and :data:`NORMAL_STRESS_KEYS` with a closure),
    the reported fields ``(4, N)``, beta and the shear observables of those fields.
    """
    obs, beta = problem.observables(fields, R)
    values: dict[str, Any] = obs.values()
    if rheology.newtonian:
        return values, np.reshape(fields, (4, -1)), beta, obs
    corr = normal_stress_correction(problem, fields, R, rheology)
    values.update(corr.values)
    return values, corr.fields, corr.beta, corr.observables


@dataclass(frozen=True)
class ShearStateReport:
    """What a 1D route reports of a converged shear state.

    Attributes
    ----------
    values
        The observables (and the closure's normal stresses).
    errors
        An absolute error bound of each value in :attr:`error_keys` (NaN: unknown).
    fields, beta, observables
        The reported state ``(4, N)`` (closure-corrected with a closure), its
        :math:`d\\ln\\theta/ds` and its shear observables.
    extra
        ``rheology`` and the Navier-Stokes values ``<key>_newtonian`` with a closure.
    """

    values: dict[str, Any]
    errors: dict[str, float]
    fields: Array
    beta: float
    observables: ShearObservables
    extra: dict[str, Any] = field(default_factory=dict)

    def attrs(self) -> dict[str, Any]:
        """The values and ``<key>_error`` bounds, flat, for a dataset's attributes."""
        return {**self.values, **{f"{k}_error": v for k, v in self.errors.items()}}


def error_keys(rheology: Rheology) -> tuple[str, ...]:
    """The values that get an error bound under ``rheology``."""
    return ERROR_KEYS if rheology.newtonian else (*ERROR_KEYS, *NORMAL_STRESS_KEYS)


def report_shear_state(
    problem: SteadyProblem,
    profile: Array,
    R: float,
    *,
    rheology: str = "newtonian",
    tol: float = 1e-11,
    error_estimate: bool = True,
    measured: dict[str, Any] | None = None,
) -> ShearStateReport:
    """Values, closure correction and error bounds of a converged 1D shear state.

    Parameters
    ----------
    problem
        The discrete steady problem on the run's grid.
    profile
        The run's state as 1D fields at the solver's phase (4N values or ``(4, N)``).
    R
        L/L_c.
    rheology
        Normal-stress closure (:data:`ns_granular.navier_stokes.closures.RHEOLOGIES`).
    tol
        Max-norm residual of the polishing Newton solves.
    error_estimate
        Bound the errors (three Newton solves and one step); NaN bounds otherwise.
    measured
        The Navier-Stokes observables the run measured on its own fields (a 2D run's);
        by default those of ``profile``.
    """
    rh = get_rheology(rheology)
    profile = np.asarray(profile, float).reshape(-1)
    values, fields, beta, obs = state_values(problem, profile, R, rh)
    extra: dict[str, Any] = {}
    if rh.newtonian:
        if measured is not None:
            values.update({k: measured[k] for k in values})
    else:
        ns_values = (
            measured if measured is not None else problem.observables(profile, R)[0].values()
        )
        extra.update({f"{k}_newtonian": ns_values[k] for k in ERROR_KEYS})
        extra["rheology"] = rh.name
    keys = error_keys(rh)
    errors = {k: math.nan for k in keys}
    if error_estimate:
        errors = _error_bounds(problem, profile, R, rh, values, tol)
    return ShearStateReport(values, errors, fields, beta, obs, extra)


def _error_bounds(
    problem: SteadyProblem,
    profile: Array,
    R: float,
    rheology: Rheology,
    values: dict[str, Any],
    tol: float,
) -> dict[str, float]:
    keys = error_keys(rheology)
    scheme = problem.eq.scheme.name
    nc = coarse_grid(scheme, problem.grid)
    if nc is None:
        logger.info("no error estimate: no grid coarser than %d points", problem.grid)
        return {k: math.nan for k in keys}
    try:
        polished, _ = newton_polish(problem, profile, R, tol)
        z = np.concatenate([polished, [0.0, 0.0]])
        refined = (z + np.linalg.solve(problem.jacobian(z, R), -problem.residual(z, R)))[
            : problem.size
        ]
        cprob = SteadyProblem(
            problem.alpha,
            problem.dim,
            nc,
            coefficients=problem.eq.coefficients.model,
            scheme=scheme,
        )
        cguess = resample_profile(polished.reshape(4, -1), nc, problem.l_M(R)).ravel()
        coarse, _ = newton_polish(cprob, cguess, R, tol)
    except (NewtonError, np.linalg.LinAlgError) as err:
        logger.warning("no error estimate: %s", err)
        return {k: math.nan for k in keys}
    at_fixed_point = state_values(problem, polished, R, rheology)[0]
    after_step = state_values(problem, refined, R, rheology)[0]
    on_coarse = state_values(cprob, coarse, R, rheology)[0]
    out = {}
    for k in keys:
        q = float(at_fixed_point[k])
        out[k] = (
            abs(float(values[k]) - q)
            + SOLVER_SAFETY * abs(q - float(after_step[k]))
            + error_from_pair(scheme, q, float(on_coarse[k]), problem.grid / nc)
            + ROUNDOFF * abs(q)
        )
    return out
