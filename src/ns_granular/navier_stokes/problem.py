r"""The discrete steady problem of the 1D Navier-Stokes model, and Newton's method on it.

Non-dimensionalisation as in :mod:`ns_granular.navier_stokes.pde` (scaled length ``l``,
scaled time ``s``, theta-rescaled fields).  The discrete equations are exactly those
integrated by :func:`ns_granular.navier_stokes.evolve.evolve` (same compiled kernel,
same grid), so a converged Newton state is the long-time limit of the time integration
on the same grid.

The unknowns are the fields :math:`z = (\tilde n, \tilde u_x, \tilde u_y, \tilde T)` on
``N`` cells plus two auxiliary scalars, a mass source :math:`m` and a drift speed
:math:`c`; :math:`\beta` follows from the constraint :math:`\langle\tilde n\tilde
T\rangle = 1` built into the right-hand side ``F``.  The equations are

.. math::
    F(z; R) + m\,e_n + c\,D_x z = 0, \qquad \langle\tilde n\rangle = 1, \qquad
    \langle \tilde u_y \cos k_m x\rangle = 0 ,

where :math:`e_n` is one in every density row and :math:`D_x` the scheme's derivative.
The mass and the translation of a steady state are free (two neutral directions); the
two extra equations fix them and the two extra unknowns make the system square, and
both vanish at a solution.  The Jacobian is dense (the constraint terms couple all
cells) and formed by central finite differences of the compiled right-hand side:
``4N`` evaluations, cheap for the 1D grids used here.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ns_granular.core.observables import ShearObservables, shear_observables
from ns_granular.core.scene import Scene
from ns_granular.core.theory import critical_length_for, free_shear_state
from ns_granular.core.units import l_per_lambda
from ns_granular.core.validate import check_memory
from ns_granular.navier_stokes.pde import GranularNS1D

__all__ = [
    "NewtonError",
    "SteadyProblem",
    "directional_derivative",
    "fd_jacobian",
    "linear_response",
    "newton_iterate",
    "newton_polish",
    "resample_profile",
]

logger = logging.getLogger(__name__)

Array = NDArray[Any]

#: Relative step of the finite-difference Jacobian (central differences).
FD_STEP = 1e-6
#: Relative step of the fourth-order directional derivative of :func:`linear_response`:
#: its truncation error (step**4) and its round-off (eps / step) balance near 1e-3.
JVP_STEP = 1e-3
#: Refinement steps of :func:`linear_response`; each contracts the error of the
#: finite-difference Jacobian's solve (relative error about eps / FD_STEP, amplified
#: by the conditioning) by that same factor.
REFINE_STEPS = 2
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
        scheme: str,
    ):
        self.eq = GranularNS1D(alpha, dim, coefficients=coefficients, scheme=scheme)
        self.alpha, self.dim = float(alpha), int(dim)
        self.grid = self.eq.scheme.check_points(grid)
        unknowns = 4 * self.grid + 3
        check_memory(
            JACOBIAN_COPIES * 8 * unknowns**2, f"Newton on {grid} points", "reduce {grid}", "grid"
        )
        self.params = self.eq.kernel_params()
        self._kernel = self.eq.scheme.kernel
        self.Lc = critical_length_for(self.eq.coefficients)
        self._out = np.empty((4, grid, 1))
        i = np.arange(grid)
        self._phase = np.cos(2 * math.pi * (i + 0.5) / grid) / grid

    @classmethod
    def for_scene(cls, scene: Scene, grid: int, *, scheme: str) -> SteadyProblem:
        """The problem of a scene's gas (alpha, dimension, coefficient set): the one place
        a model builds it from a scene."""
        return cls(scene.alpha, scene.dim, grid, coefficients=scene.coefficients, scheme=scheme)

    def on_grid(self, grid: int) -> SteadyProblem:
        """The same gas and scheme on ``grid`` points."""
        return SteadyProblem(
            self.alpha,
            self.dim,
            grid,
            coefficients=self.eq.coefficients.model,
            scheme=self.eq.scheme.name,
        )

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
        J = fd_jacobian(lambda zz: self.residual(zz, R), z)
        if with_R:
            dR = FD_STEP * R
            col = (self.residual(z, R + dR) - self.residual(z, R - dR)) / (2 * dR)
            J = np.hstack([J, col[:, None]])
        return J

    def time_jacobian(self, fields: Array, R: float) -> Array:
        """Jacobian of the time-dependent right-hand side with respect to the fields."""
        return fd_jacobian(lambda f: self.rhs(f, R)[0], fields)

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


def fd_jacobian(fun: Any, z: Array) -> Array:
    """Dense central-difference Jacobian of ``fun`` at ``z``, one column per unknown."""
    J = np.empty((fun(z).size, z.size))
    for j in range(z.size):
        dz = FD_STEP * max(1.0, abs(z[j]))
        zp, zm = z.copy(), z.copy()
        zp[j] += dz
        zm[j] -= dz
        J[:, j] = (fun(zp) - fun(zm)) / (2 * dz)
    return J


def directional_derivative(fun: Any, z: Array, v: Array, step: float = JVP_STEP) -> Array:
    """Fourth-order central difference of ``fun`` at ``z`` along ``v``: :math:`F'(z)v`."""
    vmax = float(np.max(np.abs(v)))
    if vmax == 0.0:
        return np.zeros_like(fun(z))
    h = step * max(1.0, float(np.max(np.abs(z)))) / vmax
    near = fun(z + h * v) - fun(z - h * v)
    far = fun(z + 2 * h * v) - fun(z - 2 * h * v)
    return (8 * near - far) / (12 * h)


def linear_response(fun: Any, jac: Array, z: Array, b: Array) -> tuple[Array, Array]:
    r"""The solution x of :math:`F'(z)\,x = b`, accurate beyond the finite-difference
    Jacobian ``jac``.

    The solve with ``jac`` alone inherits its relative error (round-off over
    ``FD_STEP``, about 1e-10, times the conditioning), which differs between
    processors in its last bits.  Iterative refinement with the fourth-order
    :func:`directional_derivative` removes it.  The steps before the last use half the
    stencil's step (twice its round-off), so the last step's size also measures the
    derivative's own error, the limit of the solve.

    Returns the solution and the iterate before the last step: their difference
    bounds the solve's remaining error.
    """
    lu = scipy.linalg.lu_factor(jac)
    x = scipy.linalg.lu_solve(lu, b)
    previous = x
    steps = [JVP_STEP / 2] * (REFINE_STEPS - 1) + [JVP_STEP]
    for step in steps:
        previous = x
        x = x + scipy.linalg.lu_solve(lu, b - directional_derivative(fun, z, x, step))
    return x, previous


def newton_iterate(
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
    ``MAX_BACKTRACK`` halvings of the step.  A non-finite residual (at the start,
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


def newton_polish(
    prob: SteadyProblem, guess: Array, R: float, tol: float
) -> tuple[Array, list[float]]:
    """Newton on ``prob`` at L/L_c = R from ``guess`` (4N fields): the fields and the
    residual history (the mass source and drift start, and end, at zero)."""
    z, hist = newton_iterate(
        lambda z: prob.residual(z, R),
        lambda z: prob.jacobian(z, R),
        np.concatenate([guess, [0.0, 0.0]]),
        tol=tol,
        max_iter=MAX_NEWTON_ITER,
        what=f"L/L_c = {R} on {prob.grid} points",
    )
    return z[: prob.size], hist
