r"""Steady free shear states of the 1D model by Newton's method, and their branch in L/L_c.

Non-dimensionalisation as in :mod:`ns_granular.pde` (scaled length ``l``, scaled time
``s``, theta-rescaled fields).  The discrete equations are exactly those integrated by
:func:`ns_granular.evolve.evolve` (same compiled kernel, same grid), so a converged
Newton state is the long-time limit of the time integration on the same grid.

The steady problem
------------------
The unknowns are the fields :math:`z = (\tilde n, \tilde u_x, \tilde u_y, \tilde T)` on
``N`` cells plus two auxiliary scalars, a mass source :math:`m` and a drift speed
:math:`c`; :math:`\beta` follows from the constraint :math:`\langle\tilde n\tilde
T\rangle = 1` built into the right-hand side ``F``.  The equations are

.. math::
    F(z; R) + m\,e_n + c\,D_x z = 0, \qquad \langle\tilde n\rangle = 1, \qquad
    \langle \tilde u_y \cos k_m x\rangle = 0 ,

where :math:`e_n` is one in every density row and :math:`D_x` the central difference.
The mass and the translation of a steady state are free (two neutral directions); the
two extra equations fix them and the two extra unknowns make the system square, and
both vanish at a solution.  The Jacobian is dense (the constraint terms couple all
cells) and formed by central finite differences of the compiled right-hand side:
``4N`` evaluations, cheap for the 1D grids used here.

Continuation
------------
Pseudo-arclength continuation in :math:`R = L/L_c` starts at the discrete bifurcation
point of the HCS, where the transverse mode :math:`\tilde u_y \propto \sin k_m x` is
neutral; the pitchfork's tangent is that eigenvector with :math:`dR = 0`.  Each point
gets the leading eigenvalues of the time-dependent Jacobian :math:`\partial F/\partial z`
(with u_x perturbations), the two neutral modes (mass, translation) removed.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray
from scipy.optimize import brentq
from tqdm.auto import tqdm

from ns_granular._validate import check_alpha, check_integer, check_memory, check_positive
from ns_granular.io import annotate, metadata
from ns_granular.observables import ShearObservables, shear_observables
from ns_granular.pde import GranularNS1D
from ns_granular.results import ERROR_KEYS, STATUS_NOT_CONVERGED, STATUS_SUCCESS, RunResult
from ns_granular.rheology import NORMAL_STRESS_KEYS, get_rheology, normal_stress_correction
from ns_granular.scene import Scene
from ns_granular.schemes import get_scheme
from ns_granular.theory import FreeShearTheory, critical_length_for, free_shear_state
from ns_granular.units import l_per_lambda

__all__ = [
    "BranchConfig",
    "BranchResult",
    "NewtonError",
    "SteadyConfig",
    "SteadyProblem",
    "SteadyResult",
    "continue_branch",
    "critical_ratio",
    "solve_steady",
]

logger = logging.getLogger(__name__)

Array = NDArray[Any]

#: Relative step of the finite-difference Jacobian (central differences).
FD_STEP = 1e-6
#: Eigenvalues with modulus below this are the neutral modes (mass, translation).
NEUTRAL_EIG = 1e-7
#: Leading eigenvalue above which a point counts as unstable.
STABILITY_TOL = 1e-9
#: Step halvings per Newton step before the step is taken anyway (or, if the residual
#: is not finite, the solve fails).
MAX_BACKTRACK = 8
#: Dense Jacobians (and their LU or eigen-decomposition) held at once: memory estimate.
JACOBIAN_COPIES = 4
#: Newton iteration budget of the polishing solves of the error estimate.
MAX_NEWTON_ITER = 30


class NewtonError(RuntimeError):
    """Newton's method did not converge within its budget."""


#: Default spatial scheme of the steady solver: exponential convergence, 1e-9 at 17 points.
DEFAULT_SCHEME = "spectral"
#: Safety factor on a two-grid Richardson estimate of a finite-order scheme (Roache's
#: grid convergence index uses 1.25 with an observed order; the order here is known).
RICHARDSON_SAFETY = 1.25
#: A spectral scheme's error is estimated by a grid of this many fewer points (its
#: error is about 100 times the fine grid's here: 4e-6, 1e-9 at 13, 17 points) ...
SPECTRAL_COARSE_STEP = 4
#: ... times this safety factor on the difference: spectral errors may change sign
#: between grids (measured: at 11 vs 9 points the cooling-ratio difference was 0.9 of
#: the 11-point error).
SPECTRAL_SAFETY = 2.0
#: Fewest points of any grid (as :meth:`ns_granular.schemes.Scheme.check_points`).
MIN_POINTS = 8


@dataclass(frozen=True)
class SteadyConfig:
    """A steady solve of the 1D model.

    Attributes
    ----------
    scene
        Gas and box; ``L_over_Lc`` must exceed one.  Its initial condition is not used
        (Newton starts from the analytic theory or a given state).
    scheme
        Spatial discretisation (:data:`ns_granular.schemes.SCHEMES`).
    grid
        Number of points; ``None`` takes the scheme's default.
    tol
        Max-norm of the residual at convergence.
    max_iter
        Newton iteration budget.
    error_estimate
        Also solve on a coarser grid and report the discretisation error.
    rheology
        Normal-stress closure (:data:`ns_granular.rheology.RHEOLOGIES`), evaluated to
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


def coarse_grid(scheme: str, points: int) -> int | None:
    """The coarser grid of the error estimate: half (fd2) or 4 points fewer (spectral).

    ``None`` when no valid coarser grid exists (fewer than 8 points, or an even one for
    a spectral scheme): the error is then unknown, not zero.
    """
    sch = get_scheme(scheme)
    coarse = points - SPECTRAL_COARSE_STEP if sch.odd_points else points // 2
    coarse = max(coarse, MIN_POINTS + 1 if sch.odd_points else MIN_POINTS)
    return coarse if coarse < points else None


def _error_from_pair(scheme: str, fine: float, coarse: float, ratio: float) -> float:
    """Absolute error estimate of the fine-grid value from a fine/coarse pair."""
    order = get_scheme(scheme).order
    if math.isinf(order):
        return SPECTRAL_SAFETY * abs(fine - coarse)  # the coarse grid's error, bounded
    return RICHARDSON_SAFETY * abs(fine - coarse) / (ratio**order - 1)


class SteadyProblem:
    """The discrete steady equations of the 1D model on ``grid`` cells, as functions of R.

    Parameters
    ----------
    alpha, dim
        Physical parameters.
    grid
        Number of cells.
    coefficients
        Transport-coefficient set.
    """

    def __init__(
        self,
        alpha: float,
        dim: int,
        grid: int,
        *,
        coefficients: str = "granular",
        scheme: str = "fd2",
    ):
        self.eq = GranularNS1D(alpha, dim, coefficients=coefficients, scheme=scheme)
        self.alpha, self.dim = float(alpha), int(dim)
        self.grid = self.eq.scheme.check_points(grid)
        unknowns = 4 * self.grid + 3
        check_memory(JACOBIAN_COPIES * 8 * unknowns**2, f"Newton on {grid} points", "--grid")
        self.params = self.eq.kernel_params()
        self._kernel = self.eq.scheme.kernel
        self.Lc = critical_length_for(self.eq.coefficients)
        self._out = np.empty((4, grid, 1))
        i = np.arange(grid)
        self._phase = np.cos(2 * math.pi * (i + 0.5) / grid) / grid

    @property
    def size(self) -> int:
        return 4 * self.grid

    def l_M(self, R: float) -> float:
        """Box side in scaled units at L/L_c = R."""
        return R * self.Lc * l_per_lambda(self.dim)

    def x(self, R: float) -> Array:
        """Cell-centre positions (scaled units)."""
        h = self.l_M(R) / self.grid
        return (np.arange(self.grid) + 0.5) * h

    def rhs(self, fields: Array, R: float) -> tuple[Array, float]:
        """Time-dependent right-hand side F and beta at (fields, R)."""
        data = np.ascontiguousarray(fields.reshape(4, self.grid, 1))
        beta = self._kernel(data, self._out, self.l_M(R), 1.0, self.params)
        return self._out.reshape(-1).copy(), float(beta)

    def _ddx(self, fields: Array, R: float) -> Array:
        return self.eq.x_derivative(fields.reshape(4, self.grid, 1), self.l_M(R)).reshape(-1)

    def residual(self, z: Array, R: float) -> Array:
        """Extended residual of ``z = (fields, m, c)``: 4N + 2 equations."""
        nf = self.size
        fields, m, c = z[:nf], z[nf], z[nf + 1]
        F, _ = self.rhs(fields, R)
        F[: self.grid] += m
        F += c * self._ddx(fields, R)
        n = fields[: self.grid]
        uy = fields[2 * self.grid : 3 * self.grid]
        return np.concatenate([F, [n.mean() - 1.0, float(self._phase @ uy)]])

    def jacobian(self, z: Array, R: float, *, with_R: bool = False) -> Array:
        """Dense finite-difference Jacobian of :meth:`residual` (and its R column)."""
        J = _fd_jacobian(lambda zz: self.residual(zz, R), z)
        if with_R:
            dR = FD_STEP * R
            col = (self.residual(z, R + dR) - self.residual(z, R - dR)) / (2 * dR)
            J = np.hstack([J, col[:, None]])
        return J

    def time_jacobian(self, fields: Array, R: float) -> Array:
        """Jacobian of the time-dependent right-hand side with respect to the fields."""
        return _fd_jacobian(lambda f: self.rhs(f, R)[0], fields)

    def leading_eigenvalues(self, fields: Array, R: float, count: int = 4) -> Array:
        """Largest-real-part eigenvalues of the time Jacobian, neutral modes removed."""
        ev = np.linalg.eigvals(self.time_jacobian(fields, R))
        neutral = np.abs(ev) < NEUTRAL_EIG
        if neutral.sum() != 2:
            logger.warning(
                "expected 2 neutral modes (mass, translation), found %d at R = %.6g",
                int(neutral.sum()),
                R,
            )
        ev = ev[~neutral]
        return ev[np.argsort(-ev.real)][:count]

    def hcs(self) -> Array:
        """The HCS fields (n = T = 1, u = 0)."""
        f = np.zeros(self.size)
        f[: self.grid] = 1.0
        f[3 * self.grid :] = 1.0
        return f

    def theory_guess(self, R: float) -> Array:
        """Fields of the paper's small-amplitude state at L/L_c = R (initial guess)."""
        th = free_shear_state(self.alpha, self.dim, L_over_Lc=R, model=self.eq.coefficients.model)
        prof = th.profiles(self.x(R))
        return np.concatenate([prof[k] for k in self.eq.field_names])

    def observables(self, fields: Array, R: float) -> tuple[ShearObservables, float]:
        """Shear observables and beta of a steady state."""
        _, beta = self.rhs(fields, R)
        n, ux, uy, T = fields.reshape(4, self.grid)
        obs = shear_observables(
            n, ux, uy, T, self.l_M(R), self.dim, beta=beta, zeta_star=self.eq.coefficients.zeta_star
        )
        return obs, beta


def _fd_jacobian(fun: Any, z: Array) -> Array:
    """Dense central-difference Jacobian of ``fun`` at ``z``, one column per unknown."""
    J = np.empty((fun(z).size, z.size))
    for j in range(z.size):
        dz = FD_STEP * max(1.0, abs(z[j]))
        zp, zm = z.copy(), z.copy()
        zp[j] += dz
        zm[j] -= dz
        J[:, j] = (fun(zp) - fun(zm)) / (2 * dz)
    return J


def _newton(
    fun: Any,
    jac: Any,
    z0: Array,
    *,
    tol: float,
    max_iter: int,
    what: str,
) -> tuple[Array, list[float]]:
    """Damped Newton iteration (backtracking on the max-norm); raises NewtonError.

    Every loop is bounded: at most ``max_iter`` Newton steps, each with at most
    :data:`MAX_BACKTRACK` halvings of the step.  A non-finite residual (at the start,
    or after every halving) or a singular Jacobian ends the solve with a
    :class:`NewtonError` that says so.
    """
    z = z0.copy()
    r = fun(z)
    history = [float(np.max(np.abs(r)))]
    if not np.isfinite(history[-1]):
        msg = (
            f"Newton cannot start for {what}: the residual of the initial guess is not "
            f"finite (negative density or temperature in the guess?); start from a "
            f"neighbouring solution (continuation) or a smaller L/L_c"
        )
        raise NewtonError(msg)
    for _ in range(max_iter):
        if history[-1] < tol:
            return z, history
        try:
            step = np.linalg.solve(jac(z), -r)
        except (np.linalg.LinAlgError, FloatingPointError) as err:
            msg = f"Newton failed for {what}: singular Jacobian ({err})"
            raise NewtonError(msg) from None
        lam = 1.0
        for _ in range(MAX_BACKTRACK):
            z_new = z + lam * step
            with np.errstate(all="ignore"):
                r_new = fun(z_new)
            norm = float(np.max(np.abs(r_new)))
            if np.isfinite(norm) and norm < history[-1]:
                break
            lam /= 2
        if not np.isfinite(norm):
            msg = (
                f"Newton failed for {what}: the residual stays non-finite after "
                f"{MAX_BACKTRACK} step halvings (the step leaves the physical region)"
            )
            raise NewtonError(msg)
        z, r = z_new, r_new
        history.append(norm)
    if history[-1] < tol:
        return z, history
    shown = ", ".join(f"{h:.2e}" for h in history)
    msg = (
        f"Newton did not converge for {what} after {max_iter} iterations; residual "
        f"history: {shown}. Try a better initial guess (continue from a neighbouring "
        f"solution), a smaller continuation step or a finer grid"
    )
    raise NewtonError(msg)


@dataclass(kw_only=True)
class SteadyResult(RunResult):
    """A converged steady state (the common :class:`~ns_granular.results.RunResult`).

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
    residual, iterations, residual_history
        Final max-norm residual, Newton iterations and the residual after each.
    converged
        Always true: a failed solve raises :class:`NewtonError` instead.
    """

    fields: Array
    beta: float
    observables: ShearObservables
    theory: FreeShearTheory
    residual: float
    iterations: int
    residual_history: list[float]
    converged: bool


def resample_profile(f: Array, points: int, length: float, *, shift: float = 0.0) -> Array:
    """Trigonometric interpolation of cell-centred samples onto ``points`` cells.

    Evaluates the interpolant of ``f`` (last axis: N samples at ``(i + 1/2) L/N``) at
    ``(j + 1/2) L/points + shift``; modes beyond either grid's band (and a Nyquist
    mode) are dropped.
    """
    f = np.asarray(f, float)
    n = f.shape[-1]
    band = (min(n, points) - 1) // 2
    q = np.arange(-band, band + 1)
    k = 2 * math.pi * q / length
    x = (np.arange(n) + 0.5) * length / n
    y = (np.arange(points) + 0.5) * length / points + shift
    coef = np.exp(-1j * np.outer(x, k))  # (n, modes)
    c = f @ coef / n
    return (c @ np.exp(1j * np.outer(k, y))).real


def _newton_from(
    prob: SteadyProblem, guess: Array, R: float, tol: float
) -> tuple[Array, list[float]]:
    z, hist = _newton(
        lambda z: prob.residual(z, R),
        lambda z: prob.jacobian(z, R),
        np.concatenate([guess, [0.0, 0.0]]),
        tol=tol,
        max_iter=MAX_NEWTON_ITER,
        what=f"L/L_c = {R} on {prob.grid} points",
    )
    return z[: prob.size], hist


def discretisation_error(
    scene: Scene,
    scheme: str,
    points: int,
    data: Array,
    obs: ShearObservables,
    *,
    direction: str = "y",
    tol: float = 1e-11,
) -> dict[str, float]:
    """Absolute error estimates of A_n, omega~ and the cooling ratio of a shear state.

    The state (1D or 2D fields, flow along ``direction``) is averaged along the flow,
    shifted to the solver's phase and polished by Newton on the same grid; the
    difference between the given values and that fixed point is the unconverged part.
    A second Newton solve on :func:`coarse_grid` points gives the discretisation part,
    by Richardson extrapolation (fd2, with :data:`RICHARDSON_SAFETY`) or as the
    coarse grid's difference (spectral).  Returns NaN for every key if a solve fails.
    """
    f = np.asarray(data, float).reshape(4, data.shape[1], -1)
    if direction == "x":  # flow along x: gradients along y, u_x plays u_y's part
        prof = np.stack([f[0].mean(0), f[2].mean(0), f[1].mean(0), f[3].mean(0)])
    else:
        prof = f.mean(axis=2)
    R = scene.require_shear_box()
    prob = SteadyProblem(
        scene.alpha, scene.dim, points, coefficients=scene.coefficients, scheme=scheme
    )
    length = prob.l_M(R)
    shift = obs.phase  # u_y ~ sin k_m (x - phase): shift to the solver's phase
    try:
        guess = resample_profile(prof, points, length, shift=shift).ravel()
        fine, _ = _newton_from(prob, guess, R, tol)
        fine_obs, _ = prob.observables(fine, R)
        nc = coarse_grid(scheme, points)
        if nc is None:
            logger.info("no error estimate: no grid coarser than %d points", points)
            return {k: math.nan for k in ERROR_KEYS}
        cprob = SteadyProblem(
            scene.alpha, scene.dim, nc, coefficients=scene.coefficients, scheme=scheme
        )
        cguess = resample_profile(fine.reshape(4, points), nc, length).ravel()
        coarse, _ = _newton_from(cprob, cguess, R, tol)
        coarse_obs, _ = cprob.observables(coarse, R)
    except NewtonError as err:
        logger.warning("no error estimate: %s", err)
        return {k: math.nan for k in ERROR_KEYS}
    out = {}
    for key in ERROR_KEYS:
        given, f_val, c_val = (getattr(o, key) for o in (obs, fine_obs, coarse_obs))
        out[key] = abs(given - f_val) + _error_from_pair(scheme, f_val, c_val, points / nc)
    return out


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
        A :class:`SteadyProblem` to reuse (same alpha, dim, grid, scheme).
    """
    t0 = time.perf_counter()
    scene = config.scene
    prob = problem or SteadyProblem(
        scene.alpha,
        scene.dim,
        config.points,
        coefficients=scene.coefficients,
        scheme=config.scheme,
    )
    R = config.L_over_Lc
    guess = prob.theory_guess(R) if initial is None else np.asarray(initial, float).ravel()
    if guess.size != prob.size:
        msg = f"initial fields must have {prob.size} values (4 x grid), got {guess.size}"
        raise ValueError(msg)
    z0 = np.concatenate([guess, [0.0, 0.0]])
    z, hist = _newton(
        lambda z: prob.residual(z, R),
        lambda z: prob.jacobian(z, R),
        z0,
        tol=config.tol,
        max_iter=config.max_iter,
        what=f"L/L_c = {R}",
    )
    fields = z[: prob.size]
    obs, beta = prob.observables(fields, R)
    if obs.state != "shear":
        msg = (
            f"Newton converged to a '{obs.state}' state, not a shear state, at "
            f"L/L_c = {R}; start from a shear-state guess"
        )
        raise NewtonError(msg)
    errors = {k: math.nan for k in ERROR_KEYS}
    if config.error_estimate:
        errors = discretisation_error(
            scene, config.scheme, config.points, fields.reshape(4, -1), obs, tol=config.tol
        )
    th = free_shear_state(scene.alpha, scene.dim, L_over_Lc=R, model=scene.coefficients)
    values: dict[str, Any] = obs.values()
    extra: dict[str, Any] = {"beta": beta, "residual": hist[-1], "converged": True}
    rheology = get_rheology(config.rheology)
    if not rheology.newtonian:
        corr = normal_stress_correction(prob, fields, R, rheology)
        extra.update({f"{k}_newtonian": values[k] for k in ERROR_KEYS})
        extra["rheology"] = rheology.name
        values.update(corr.values)
        if config.error_estimate:
            errors = _corrected_errors(config, prob, fields, corr.values, errors, rheology)
        fields, beta, obs = corr.fields.reshape(-1), corr.beta, corr.observables
        extra["beta"] = beta
    wall_s = time.perf_counter() - t0
    return SteadyResult(
        scene=scene,
        config=config,
        success=True,
        status=STATUS_SUCCESS,
        message=f"converged in {len(hist) - 1} Newton iterations",
        values=values,
        errors=errors,
        wall_s=wall_s,
        cost={"iterations": len(hist) - 1},
        dataset=_steady_dataset(config, prob, fields, obs, values, beta, errors, wall_s),
        extra=extra,
        fields=fields.reshape(4, -1),
        beta=beta,
        observables=obs,
        theory=th,
        residual=hist[-1],
        iterations=len(hist) - 1,
        residual_history=hist,
        converged=True,
    )


def _corrected_errors(
    config: SteadyConfig,
    prob: SteadyProblem,
    fields: Array,
    corrected: dict[str, Any],
    errors: dict[str, float],
    rheology: Any,
) -> dict[str, float]:
    """Errors of the closure-corrected values: the Navier-Stokes state's, plus the
    grid dependence of the correction (the same rule as the state's own estimate)."""
    scene, R = config.scene, config.L_over_Lc
    nc = coarse_grid(config.scheme, config.points)
    out = {k: math.nan for k in (*ERROR_KEYS, *NORMAL_STRESS_KEYS)}
    if nc is None:
        return out
    cprob = SteadyProblem(
        scene.alpha, scene.dim, nc, coefficients=scene.coefficients, scheme=config.scheme
    )
    try:
        guess = resample_profile(fields.reshape(4, -1), nc, prob.l_M(R)).ravel()
        coarse, _ = _newton_from(cprob, guess, R, config.tol)
    except NewtonError as err:
        logger.warning("no error estimate for the closure: %s", err)
        return out
    cvals = normal_stress_correction(cprob, coarse, R, rheology).values
    for k in out:
        pair = _error_from_pair(config.scheme, corrected[k], cvals[k], config.points / nc)
        out[k] = errors.get(k, 0.0) + pair
    return out


def _steady_dataset(
    config: SteadyConfig,
    prob: SteadyProblem,
    fields: Array,
    obs: ShearObservables,
    values: dict[str, Any],
    beta: float,
    errors: dict[str, float],
    wall_s: float,
) -> xr.Dataset:
    R = config.L_over_Lc
    names = list(prob.eq.field_names)
    ds = xr.Dataset(
        {"fields": (("field", "x"), fields.reshape(4, -1))},
        coords={"field": names, "x": prob.x(R)},
        attrs=metadata(
            config,
            beta=beta,
            wall_s=wall_s,
            **{**obs.as_dict(), **values},
            **{f"{k}_error": v for k, v in errors.items()},
        ),
    )
    annotate(ds)
    return ds


def critical_ratio(problem: SteadyProblem, *, bracket: tuple[float, float] = (0.9, 1.1)) -> float:
    """L/L_c where the HCS transverse mode sin(k_m x) of the discrete model is neutral.

    At the HCS the u_y block of the time Jacobian decouples; its leading eigenvalue is
    found numerically and its zero located by Brent's method.
    """
    g = problem.grid
    sl = slice(2 * g, 3 * g)
    hcs = problem.hcs()

    def lead(R: float) -> float:
        J = problem.time_jacobian(hcs, R)[sl, sl]
        return float(np.max(np.linalg.eigvals(J).real))

    return float(brentq(lead, *bracket, xtol=1e-14, rtol=1e-14))


@dataclass(frozen=True)
class BranchConfig:
    """Pseudo-arclength continuation of the shear branch in L/L_c.

    Attributes
    ----------
    scene
        The gas (alpha, d, coefficients), without a box: the branch spans boxes.
    R_from, R_to
        Range of L/L_c that is recorded.  The continuation always starts at the
        discrete bifurcation (just below one); points below ``R_from`` are computed but
        not recorded.
    scheme, grid
        Spatial discretisation and its number of points (``None``: the default).
    ds, ds_min, ds_max
        Initial, smallest and largest arclength step (rms field change), positive.
    max_points
        Budget of branch points.
    eigenvalues
        Number of leading eigenvalues stored per point.
    tol
        Max-norm of the residual at convergence of each point.
    """

    scene: Scene
    _: dataclasses.KW_ONLY
    R_from: float = 1.0
    R_to: float = 2.0
    scheme: str = DEFAULT_SCHEME
    grid: int | None = None
    ds: float = 0.05
    ds_min: float = 1e-4
    ds_max: float = 0.2
    max_points: int = 200
    eigenvalues: int = 4
    tol: float = 1e-11

    def __post_init__(self) -> None:
        if not isinstance(self.scene, Scene):
            msg = f"BranchConfig needs a Scene, got {self.scene!r}"
            raise ValueError(msg)
        if self.scene.has_box:
            msg = (
                f"a branch spans box sizes: give the scene without L or L_over_Lc and "
                f"set the range with R_from/R_to (--from/--to), got {self.scene.describe()}"
            )
            raise ValueError(msg)
        check_alpha(self.scene.alpha, inelastic=True)
        check_positive(self.R_from, "--from")
        check_positive(self.R_to, "--to")
        if not self.R_to > self.R_from:
            msg = f"--to must exceed --from, got --from {self.R_from}, --to {self.R_to}"
            raise ValueError(msg)
        if self.R_to <= 1:
            msg = (
                f"the shear branch exists only above L/L_c = 1 (the bifurcation); "
                f"got --to {self.R_to}: use --to > 1"
            )
            raise ValueError(msg)
        for name, option in (("ds", "--ds"), ("ds_min", "--ds-min"), ("ds_max", "--ds-max")):
            check_positive(getattr(self, name), option)
        if not self.ds_min <= self.ds <= self.ds_max:
            msg = (
                f"need ds_min <= ds <= ds_max, got {self.ds_min}, {self.ds}, {self.ds_max}; "
                f"raise --ds-max"
            )
            raise ValueError(msg)
        check_integer(self.max_points, "max_points", minimum=1)
        check_integer(self.eigenvalues, "eigenvalues", minimum=1)
        scheme = get_scheme(self.scheme)
        grid = scheme.default_grid if self.grid is None else self.grid
        object.__setattr__(self, "grid", scheme.check_points(grid))

    @property
    def points(self) -> int:
        assert self.grid is not None
        return self.grid


@dataclass(kw_only=True)
class BranchResult(RunResult):
    """The branch (the common :class:`~ns_granular.results.RunResult`).

    ``dataset`` holds, over the point index, L_over_Lc, the observables, beta, the
    leading eigenvalues and a stability flag; ``values`` holds the last point's
    observables.

    Attributes
    ----------
    critical_ratio
        The discrete bifurcation point (L/L_c where the HCS shear mode is neutral).
    fold_at
        L/L_c of a fold where the continuation stopped, or ``None``.
    stop_reason
        ``reached`` (R_to), ``interrupted`` (Ctrl-C: the points so far are kept), or
        why the continuation ended early.
    """

    critical_ratio: float
    fold_at: float | None
    stop_reason: str = "reached"

    #: Columns of :meth:`table`.
    TABLE_KEYS = ("L_over_Lc", "A_n", "A_T", "omega_tilde", "cooling_ratio", "leading_eigenvalue")

    def summary(self) -> dict[str, Any]:
        """The configuration, the outcome and one row per point (``--json``)."""
        cfg = self.config
        return {
            "alpha": self.scene.alpha,
            "dim": self.scene.dim,
            "R_from": cfg.R_from,
            "R_to": cfg.R_to,
            "scheme": cfg.scheme,
            "grid": cfg.grid,
            "critical_ratio": self.critical_ratio,
            "fold_at": self.fold_at,
            "success": self.success,
            "status": self.status,
            "message": self.message,
            **self.cost,
            "wall_s": self.wall_s,
            "points": self.points(),
        }

    def table(self) -> list[str]:
        """The branch as a text table (the CLI without ``--json``)."""
        cfg = self.config
        lines = [
            f"Shear branch, {self.scene.describe()}, {cfg.scheme} on {cfg.grid} points; "
            f"bifurcation at L/L_c = {self.critical_ratio:.10f} (discrete)",
            "  " + "".join(f"{k:>19}" for k in [*self.TABLE_KEYS, "stable"]),
        ]
        for r in self.points():
            cells = "".join(f"{r[k]:>19.10g}" for k in self.TABLE_KEYS)
            lines.append(f"  {cells}{r['stable']!s:>19}")
        return lines

    def points(self) -> list[dict[str, Any]]:
        """One dictionary per recorded point (the CLI's JSON rows)."""
        ds = self.dataset
        keys = [str(k) for k in ds.data_vars if ds[k].dims == ("point",)]
        rows = []
        for i in range(ds.sizes["point"]):
            row = {k: ds[k].values[i].item() for k in keys}
            row["leading_eigenvalue"] = float(ds["eig_real"].values[i, 0])
            rows.append(row)
        return rows


def continue_branch(config: BranchConfig, *, progress: bool = False) -> BranchResult:
    """Follow the free-shear branch from its bifurcation to ``R_to`` (or a fold or end).

    Records the points from ``R_from`` on.  ``success`` is false (status
    :data:`~ns_granular.results.STATUS_NOT_CONVERGED`) when the continuation ended
    before ``R_to`` (a fold, the point budget or a step below ``ds_min``).
    """
    t0 = time.perf_counter()
    scene = config.scene
    prob = SteadyProblem(
        scene.alpha,
        scene.dim,
        config.points,
        coefficients=scene.coefficients,
        scheme=config.scheme,
    )
    nf = prob.size
    R_c = critical_ratio(prob)
    # arclength metric: fields weighted 1/N (rms changes), m, c and R weighted one
    w = np.ones(nf + 3)
    w[:nf] = 1.0 / prob.grid
    # pitchfork: tangent along the critical eigenvector sin(k_m x) in u_y, dR = 0
    v = np.zeros(nf + 3)
    v[2 * prob.grid : 3 * prob.grid] = math.sqrt(2) * np.sin(
        2 * math.pi * (np.arange(prob.grid) + 0.5) / prob.grid
    )
    v /= math.sqrt(v @ (w * v))
    Z = np.concatenate([prob.hcs(), [0.0, 0.0, R_c]])
    tangent = v
    ds = config.ds
    points: list[dict[str, Any]] = []
    computed = 0
    bar = tqdm(total=config.R_to - R_c, disable=not progress, unit="L/Lc", leave=False)
    stop = "reached R_to"

    e_R = np.zeros(nf + 3)
    e_R[-1] = 1.0
    land = False  # last step: R = R_to instead of the arclength condition
    fold: float | None = None

    def ext_residual(Zc: Array, Zp: Array, t: Array) -> Array:
        last = Zc[-1] - config.R_to if land else (w * t) @ (Zc - Zp) - ds
        return np.concatenate([prob.residual(Zc[:-1], Zc[-1]), [last]])

    def ext_jac(Zc: Array, t: Array) -> Array:
        row = e_R if land else w * t
        return np.vstack([prob.jacobian(Zc[:-1], Zc[-1], with_R=True), row[None, :]])

    interrupted = False
    try:
        while computed < config.max_points:
            Zp = Z.copy()
            pred = Z + ds * tangent
            land = pred[-1] > config.R_to and computed > 0
            try:
                Znew, hist = _newton(
                    lambda Zc, Zp=Zp, t=tangent: ext_residual(Zc, Zp, t),
                    lambda Zc, t=tangent: ext_jac(Zc, t),
                    pred,
                    tol=config.tol,
                    max_iter=12,
                    what=f"continuation step at L/L_c ~ {pred[-1]:.5g}",
                )
            except NewtonError:
                ds /= 2
                if ds < config.ds_min:
                    stop = f"step below ds_min at L/L_c = {Z[-1]:.6g}"
                    logger.warning("continuation stopped: %s", stop)
                    break
                continue
            # new tangent: null vector of [G_z G_R], oriented along the old one
            Jz = prob.jacobian(Znew[:-1], Znew[-1], with_R=True)
            t_new = np.linalg.solve(np.vstack([Jz, (w * tangent)[None, :]]), e_R)
            t_new /= math.sqrt(t_new @ (w * t_new))
            Z, tangent = Znew, t_new
            R = float(Z[-1])
            computed += 1
            bar.update(max(0.0, min(R, config.R_to) - R_c - bar.n))
            folded = tangent[-1] < 0 and computed > 1  # dR/ds changed sign: a fold
            if R < config.R_from and not folded:
                ds = min(config.ds_max, ds * (1.5 if len(hist) <= 4 else 0.7))
                continue
            fields = Z[:nf]
            obs, beta = prob.observables(fields, R)
            ev = prob.leading_eigenvalues(fields, R, config.eigenvalues)
            points.append(
                {
                    "L_over_Lc": R,
                    **obs.as_dict(),
                    "beta": beta,
                    "residual": hist[-1],
                    "eig_real": ev.real,
                    "eig_imag": ev.imag,
                    "stable": bool(ev[0].real < STABILITY_TOL),
                    "tangent_R": float(tangent[-1]),
                }
            )
            if folded:
                logger.warning("the branch folds at L/L_c ~ %.6g; continuation stops there", R)
                fold = R
                stop = f"fold at L/L_c ~ {R:.6g}"
                break
            if land or R >= config.R_to:
                break
            ds = min(config.ds_max, ds * (1.5 if len(hist) <= 4 else 0.7))
        else:
            stop = f"point budget max_points = {config.max_points} used up"
    except KeyboardInterrupt:  # keep the points computed so far
        interrupted = True
        stop = f"interrupted (Ctrl-C) after {len(points)} points"
    bar.close()
    if interrupted and not points:
        raise KeyboardInterrupt
    if not points:
        msg = (
            f"continuation recorded no branch point in [{config.R_from}, {config.R_to}] "
            f"({stop}); reduce --ds-max or widen the range"
        )
        raise NewtonError(msg)
    wall_s = time.perf_counter() - t0
    ds_out = _branch_dataset(config, points, R_c, wall_s)
    ds_out.attrs["fold_at"] = "none" if fold is None else fold
    done = points[-1]["L_over_Lc"] >= config.R_to * (1 - 1e-12)
    last = {k: points[-1][k] for k in ("L_over_Lc", "A_n", "A_T", "omega_tilde", "cooling_ratio")}
    return BranchResult(
        scene=scene,
        config=config,
        success=done,
        status=STATUS_SUCCESS if done else STATUS_NOT_CONVERGED,
        message=stop,
        values=last,
        errors={},
        wall_s=wall_s,
        cost={"points": len(points), "computed_points": computed},
        dataset=ds_out,
        extra={"critical_ratio": R_c, "fold_at": fold},
        critical_ratio=R_c,
        fold_at=fold,
        stop_reason="interrupted" if interrupted else ("reached" if done else stop),
    )


def _branch_dataset(
    config: BranchConfig, points: list[dict[str, Any]], R_c: float, wall_s: float
) -> xr.Dataset:
    idx = np.arange(len(points))
    scalar_keys = [
        k
        for k, v in points[0].items()
        if not isinstance(v, np.ndarray) and k not in ("direction", "state")
    ]
    data: dict[str, Any] = {k: ("point", np.array([p[k] for p in points])) for k in scalar_keys}
    data["state"] = ("point", np.array([p["state"] for p in points]))
    for k in ("eig_real", "eig_imag"):
        data[k] = (("point", "mode"), np.array([p[k] for p in points]))
    ds = xr.Dataset(data, coords={"point": idx})
    ds.attrs.update(metadata(config, critical_ratio=R_c, wall_s=wall_s, points=len(points)))
    annotate(ds)
    return ds
