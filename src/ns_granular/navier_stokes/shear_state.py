r"""The one post-processing of a converged 1D free shear state, for Newton and time
integration alike: its values, the closure correction, and an error bound on each value.

A run hands over its state as a 1D profile at the solver's phase (a 2D run's fields
averaged along the flow: :func:`solver_profile`) together with the values it measured.
:func:`report_shear_state` then

1. applies the normal-stress closure, if any (:mod:`ns_granular.navier_stokes.closures`),
   to the run's own state;
2. polishes the profile by Newton on the run's grid to ``tol`` (:math:`z^*`, residual
   :math:`r^*`), takes one more Newton step (:math:`z^* + \delta`) and solves again on
   the coarser grids (:func:`coarse_grids`);
3. bounds the error of every value Q by

   .. math::
       |Q_\text{run} - Q(z^*)|
       + s_N\,\bigl(\|J^{-T}\nabla Q\|_1\,(\|r^*\|_\infty + \|r(z^* + \delta)\|_\infty)
       + \Delta_\text{closure}\bigr)
       + \max_c \epsilon_h\bigl(Q(z^*), Q_c\bigr) + 4N\,u\,|Q| ,

   the run's distance from the discrete fixed point; the largest change of Q that the
   residual left at :math:`z^*` can make, whatever its sign pattern
   (:func:`residual_sensitivity`), with the residual's floating-point floor (what one
   more Newton step leaves); a closure's linear solve, by the change over its last
   refinement step (:func:`ns_granular.navier_stokes.problem.linear_response`;
   :data:`SOLVER_SAFETY` :math:`= s_N` on both first-order estimates); the
   discretisation error, the largest estimate from the fine/coarse pairs
   (:func:`error_from_pair`); and the round-off of evaluating Q
   from the :math:`4N` field values (:data:`EVALUATION_ROUNDOFF` :math:`= u`, the unit
   round-off).

   No term is a constant tuned to a machine: the solver's tolerance, the conditioning
   of the Jacobian and the residual's round-off enter as computed on the machine that
   runs, so the bound holds on another processor, BLAS or SIMD width.

Every value is evaluated by the same function (:func:`state_values`) on every state, so
a closure-corrected value carries the error of the corrected quantity, not that of
the Navier-Stokes state it corrects.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ns_granular.core.observables import ShearObservables
from ns_granular.core.results import ERROR_KEYS
from ns_granular.navier_stokes.closures import (
    NORMAL_STRESS_KEYS,
    Rheology,
    corrected_values,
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
    "EVALUATION_ROUNDOFF",
    "RICHARDSON_SAFETY",
    "SOLVER_SAFETY",
    "SPECTRAL_SAFETY",
    "ShearStateReport",
    "StateValues",
    "coarse_grids",
    "error_from_pair",
    "report_shear_state",
    "residual_sensitivity",
    "solver_profile",
    "state_values",
]

logger = logging.getLogger(__name__)

Array = NDArray[Any]

#: Safety factor on a two-grid Richardson estimate of a finite-order scheme (Roache's
#: grid convergence index uses 1.25 with an observed order; the order here is known).
RICHARDSON_SAFETY = 1.25
#: A spectral scheme's error is estimated by the grids of these many fewer points, whose
#: errors are typically ten to a hundred times the fine grid's: spectral errors
#: oscillate in sign with the number of points, so that one coarse grid can fall near
#: a zero of its error (alpha 0.97, L/L_c 1.5: the cooling ratio's error is 3.9e-10 on
#: 13 points, 6.7e-10 on 17, 3.3e-8 on 15), and the two together bound it ...
SPECTRAL_COARSE_STEPS = (2, 4)
#: ... times this safety factor on the difference: spectral errors may change sign
#: between grids, so the difference alone can fall short of the coarse grid's error.
SPECTRAL_SAFETY = 2.0
#: Fewest points of any grid (as :meth:`ns_granular.navier_stokes.schemes.Scheme.check_points`).
MIN_POINTS = 8
#: Factor on the change of a value under one more Newton step: the step estimates the
#: distance from the exact discrete solution to first order only.
SOLVER_SAFETY = 2.0
#: Round-off of evaluating a value from its 4N fields, relative, per field value: the
#: unit round-off of double precision, as in the summation bound :math:`n u |Q|`.
EVALUATION_ROUNDOFF = float(np.finfo(float).eps) / 2
#: Relative step of the one-sided gradient of the values in :func:`residual_sensitivity`
#: (a bound's magnitude needs a few digits only).
GRADIENT_STEP = 1e-6


def coarse_grids(scheme: str, points: int) -> tuple[int, ...]:
    """The coarser grids of the error estimate: half the points (fd2), or 2 and 4
    points fewer (spectral, ``SPECTRAL_COARSE_STEPS``).

    Empty when no valid coarser grid exists (fewer than 8 points, or an even one for
    a spectral scheme): the error is then unknown, not zero.
    """
    sch = get_scheme(scheme)
    smallest = MIN_POINTS + 1 if sch.odd_points else MIN_POINTS
    candidates = (
        [points - step for step in SPECTRAL_COARSE_STEPS] if sch.odd_points else [points // 2]
    )
    return tuple(sorted({max(c, smallest) for c in candidates if max(c, smallest) < points}))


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


class StateValues(NamedTuple):
    """The reported values of a 1D state (:func:`state_values`)."""

    #: The observables (and ``NORMAL_STRESS_KEYS`` with a closure).
    values: dict[str, Any]
    #: The reported fields ``(4, N)``.
    fields: Array
    beta: float
    observables: ShearObservables
    #: Each value's change over the closure solve's last refinement step (zero for
    #: Navier-Stokes).
    solve_change: dict[str, float]


def state_values(
    problem: SteadyProblem,
    fields: Array,
    R: float,
    rheology: Rheology,
    *,
    jac: Array | None = None,
) -> StateValues:
    """The reported values of a 1D state, closure-corrected for a non-Newtonian rheology
    (``jac``: the steady Jacobian at ``fields``, where the caller has it already)."""
    obs, beta = problem.observables(fields, R)
    values: dict[str, Any] = obs.values()
    if rheology.newtonian:
        zero = dict.fromkeys(values, 0.0)
        return StateValues(values, np.reshape(fields, (4, -1)), beta, obs, zero)
    corr = normal_stress_correction(problem, fields, R, rheology, jac=jac)
    values.update(corr.values)
    return StateValues(values, corr.fields, corr.beta, corr.observables, corr.solve_change)


@dataclass(frozen=True)
class ShearStateReport:
    """What a 1D route reports of a converged shear state.

    Attributes
    ----------
    values
        The observables (and the closure's normal stresses).
    errors
        An absolute error bound of each value in ``error_keys`` (NaN: unknown).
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
        """The values and ``<key>_numerical_error`` bounds, flat, for a dataset's
        attributes (``<key>_error`` is the total, numerical plus model: the CLI adds it
        where the model error is known)."""
        return {**self.values, **{f"{k}_numerical_error": v for k, v in self.errors.items()}}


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
    values, fields, beta, obs, _ = state_values(problem, profile, R, rh)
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
    grids = coarse_grids(scheme, problem.grid)
    if not grids:
        logger.info("no error estimate: no grid coarser than %d points", problem.grid)
        return {k: math.nan for k in keys}
    try:
        polished, _ = newton_polish(problem, profile, R, tol)
        z = np.concatenate([polished, [0.0, 0.0]])
        jac = problem.jacobian(z, R)
        r_star = problem.residual(z, R)
        stepped = z + np.linalg.solve(jac, -r_star)
        on_coarse = [_coarse_values(problem, polished, R, rheology, tol, nc) for nc in grids]
    except (NewtonError, np.linalg.LinAlgError) as err:
        logger.warning("no error estimate: %s", err)
        return {k: math.nan for k in keys}
    fixed_point = state_values(problem, polished, R, rheology, jac=jac)
    # the residual left at z*, plus its floating-point floor: what one more Newton step
    # leaves is round-off (and the second order of the step)
    residual = float(np.max(np.abs(r_star))) + float(np.max(np.abs(problem.residual(stepped, R))))
    delta = np.ravel(fixed_point.fields) - polished
    sensitivity = residual_sensitivity(problem, polished, R, rheology, delta, jac, keys)
    out = {}
    for k in keys:
        q = float(fixed_point.values[k])
        out[k] = (
            abs(float(values[k]) - q)
            + SOLVER_SAFETY * (sensitivity[k] * residual + fixed_point.solve_change[k])
            + max(
                error_from_pair(scheme, q, float(c[k]), problem.grid / nc)
                for nc, c in zip(grids, on_coarse, strict=True)
            )
            + EVALUATION_ROUNDOFF * problem.size * abs(q)
        )
    return out


def _coarse_values(
    problem: SteadyProblem, fields: Array, R: float, rheology: Rheology, tol: float, points: int
) -> dict[str, Any]:
    """The values of the same state solved on ``points`` points."""
    coarse = problem.on_grid(points)
    guess = resample_profile(fields.reshape(4, -1), points, problem.l_M(R)).ravel()
    solved, _ = newton_polish(coarse, guess, R, tol)
    return state_values(coarse, solved, R, rheology).values


def residual_sensitivity(
    problem: SteadyProblem,
    fields: Array,
    R: float,
    rheology: Rheology,
    delta: Array,
    jac: Array,
    keys: tuple[str, ...],
) -> dict[str, float]:
    r"""The largest first-order change of each value per unit max-norm residual:
    :math:`\|J^{-T}\nabla Q\|_1`.

    A state whose residual is :math:`r` lies :math:`-J^{-1}r` from the exact discrete
    solution, so :math:`Q` is off by :math:`-\nabla Q^T J^{-1} r`, at most this times
    :math:`\|r\|_\infty` whatever the residual's sign pattern (which the processor's
    round-off decides).  A closure's correction ``delta`` is held fixed: its own
    dependence on the state is of the closure's order relative to this one.
    """

    def evaluate(f: Array) -> dict[str, Any]:
        if rheology.newtonian:
            return problem.observables(f, R)[0].values()
        return corrected_values(problem, f, f + delta, R, rheology)[0]

    base = evaluate(fields)
    grad = np.zeros((len(keys), jac.shape[0]))
    for j in range(fields.size):
        h = GRADIENT_STEP * max(1.0, abs(fields[j]))
        shifted = fields.copy()
        shifted[j] += h
        moved = evaluate(shifted)
        grad[:, j] = [(float(moved[k]) - float(base[k])) / h for k in keys]
    weights = np.linalg.solve(jac.T, grad.T)
    return {k: float(np.abs(weights[:, i]).sum()) for i, k in enumerate(keys)}
