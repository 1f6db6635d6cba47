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

from ns_granular._validate import check_alpha, check_dim, check_positive
from ns_granular.io import metadata
from ns_granular.observables import ShearObservables, shear_observables
from ns_granular.pde import FIELD_NAMES, GranularNS1D, _rhs_kernel
from ns_granular.theory import FreeShearTheory, critical_length_for, free_shear_state
from ns_granular.units import l_per_lambda

__all__ = [
    "BranchConfig",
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


class NewtonError(RuntimeError):
    """Newton's method did not converge within its budget."""


@dataclass(frozen=True)
class SteadyConfig:
    """A steady solve of the 1D model.

    Attributes
    ----------
    alpha, dim, L_over_Lc
        Restitution coefficient, dimension, box size over the shear critical size (> 1).
    grid
        Number of cells.
    coefficients
        Transport-coefficient set.
    tol
        Max-norm of the residual at convergence.
    max_iter
        Newton iteration budget.
    """

    alpha: float
    dim: int
    L_over_Lc: float
    grid: int = 64
    coefficients: str = "granular"
    tol: float = 1e-11
    max_iter: int = 30

    def __post_init__(self) -> None:
        check_alpha(self.alpha, inelastic=True)
        check_dim(self.dim)
        check_positive(self.L_over_Lc, "L_over_Lc")
        if self.L_over_Lc <= 1:
            msg = (
                f"only the HCS exists at L/L_c = {self.L_over_Lc} <= 1 (the shear mode is "
                f"stable); use L/L_c > 1 for a free shear state"
            )
            raise ValueError(msg)
        if self.grid < 8:
            msg = f"grid must have at least 8 cells, got {self.grid}"
            raise ValueError(msg)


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

    def __init__(self, alpha: float, dim: int, grid: int, *, coefficients: str = "granular"):
        self.eq = GranularNS1D(alpha, dim, coefficients=coefficients)
        self.alpha, self.dim, self.grid = float(alpha), int(dim), int(grid)
        self.params = np.array(self.eq._params())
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
        h = self.l_M(R) / self.grid
        data = np.ascontiguousarray(fields.reshape(4, self.grid, 1))
        beta = _rhs_kernel(data, self._out, h, 1.0, self.params)
        return self._out.reshape(-1).copy(), float(beta)

    def _ddx(self, fields: Array, R: float) -> Array:
        h = self.l_M(R) / self.grid
        f = fields.reshape(4, self.grid)
        return ((np.roll(f, -1, axis=1) - np.roll(f, 1, axis=1)) / (2 * h)).reshape(-1)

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
        return np.concatenate([prof[k] for k in FIELD_NAMES])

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
    """Damped Newton iteration (backtracking on the max-norm); raises NewtonError."""
    z = z0.copy()
    r = fun(z)
    history = [float(np.max(np.abs(r)))]
    for _ in range(max_iter):
        if history[-1] < tol:
            return z, history
        step = np.linalg.solve(jac(z), -r)
        lam = 1.0
        while True:
            z_new = z + lam * step
            r_new = fun(z_new)
            norm = float(np.max(np.abs(r_new)))
            if np.isfinite(norm) and (norm < history[-1] or lam < 1 / 64):
                break
            lam /= 2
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


@dataclass
class SteadyResult:
    """A converged steady state with its diagnostics.

    Attributes
    ----------
    fields
        (4, N) array of n, u_x, u_y, T.
    beta
        :math:`d\\ln\\theta/ds = -2\\zeta^*_S`.
    observables
        Shear observables of the state.
    residual, iterations, residual_history
        Final max-norm residual, Newton iterations and the residual after each.
    converged
        Always true: a failed solve raises :class:`NewtonError` instead.
    """

    config: SteadyConfig
    fields: Array
    beta: float
    observables: ShearObservables
    theory: FreeShearTheory
    residual: float
    iterations: int
    residual_history: list[float]
    converged: bool
    wall_s: float

    def summary(self) -> dict[str, Any]:
        o = self.observables
        return {
            "L_over_Lc": self.config.L_over_Lc,
            "A_n": o.A_n,
            "A_T": o.A_T,
            "omega_tilde": o.omega_tilde,
            "cooling_ratio": o.cooling_ratio,
            "energy_ratio": o.energy_ratio,
            "beta": self.beta,
            "residual": self.residual,
            "iterations": self.iterations,
            "converged": self.converged,
            "wall_s": self.wall_s,
        }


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
        A :class:`SteadyProblem` to reuse (same alpha, dim, grid).
    """
    t0 = time.perf_counter()
    prob = problem or SteadyProblem(
        config.alpha, config.dim, config.grid, coefficients=config.coefficients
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
    th = free_shear_state(config.alpha, config.dim, L_over_Lc=R, model=config.coefficients)
    return SteadyResult(
        config=config,
        fields=fields.reshape(4, -1),
        beta=beta,
        observables=obs,
        theory=th,
        residual=hist[-1],
        iterations=len(hist) - 1,
        residual_history=hist,
        converged=True,
        wall_s=time.perf_counter() - t0,
    )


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
    alpha, dim
        Physical parameters.
    R_from, R_to
        Range of L/L_c; the branch starts at the bifurcation (R_from must be <= it).
    grid
        Number of cells.
    ds, ds_min, ds_max
        Initial, smallest and largest arclength step.
    max_points
        Budget of branch points.
    eigenvalues
        Number of leading eigenvalues stored per point.
    """

    alpha: float
    dim: int
    R_from: float = 1.0
    R_to: float = 2.0
    grid: int = 64
    coefficients: str = "granular"
    ds: float = 0.05
    ds_min: float = 1e-4
    ds_max: float = 0.2
    max_points: int = 200
    eigenvalues: int = 4
    tol: float = 1e-11

    def __post_init__(self) -> None:
        check_alpha(self.alpha, inelastic=True)
        check_dim(self.dim)
        if not self.R_to > self.R_from > 0:
            msg = f"need 0 < R_from < R_to, got {self.R_from}, {self.R_to}"
            raise ValueError(msg)


def continue_branch(config: BranchConfig, *, progress: bool = False) -> xr.Dataset:
    """Follow the free-shear branch from its bifurcation to ``R_to`` (or a fold or end).

    Returns a Dataset over the point index with L_over_Lc, the observables, beta, the
    leading eigenvalues and a stability flag, and the critical ratio in attrs.
    """
    t0 = time.perf_counter()
    prob = SteadyProblem(config.alpha, config.dim, config.grid, coefficients=config.coefficients)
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
    bar = tqdm(total=config.R_to - R_c, disable=not progress, unit="L/Lc", leave=False)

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

    while len(points) < config.max_points:
        Zp = Z.copy()
        pred = Z + ds * tangent
        land = pred[-1] > config.R_to and len(points) > 0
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
                logger.warning("continuation stopped: step below ds_min at L/L_c = %.6g", Z[-1])
                break
            continue
        # new tangent: null vector of [G_z G_R], oriented along the old one
        Jz = prob.jacobian(Znew[:-1], Znew[-1], with_R=True)
        t_new = np.linalg.solve(np.vstack([Jz, (w * tangent)[None, :]]), e_R)
        t_new /= math.sqrt(t_new @ (w * t_new))
        Z, tangent = Znew, t_new
        R = float(Z[-1])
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
        bar.update(max(0.0, min(R, config.R_to) - R_c - bar.n))
        if tangent[-1] < 0 and len(points) > 1:  # dR/ds changed sign: a fold
            logger.warning("the branch folds at L/L_c ~ %.6g; continuation stops there", R)
            fold = R
            break
        if land or R >= config.R_to:
            break
        ds = min(config.ds_max, ds * (1.5 if len(hist) <= 4 else 0.7))
    bar.close()
    if not points:
        msg = "continuation produced no branch point; reduce ds"
        raise NewtonError(msg)
    ds_out = _branch_dataset(config, points, R_c, time.perf_counter() - t0)
    ds_out.attrs["fold_at"] = "none" if fold is None else fold
    return ds_out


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
    return ds
