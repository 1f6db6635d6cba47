r"""The free shear state of a kinetic model: a steady state of the theta-rescaled frame.

The iteration is preconditioned pseudo-time stepping,

.. math::
    f \leftarrow f + \Delta s\,(1 + \Delta s\,(i k c_x + \bar R))^{-1}
        \big[\mathcal R_0(f) + \beta\,\mathcal D(f)\big],

where :math:`\mathcal R_0` is the right-hand side at :math:`\beta = 0`, :math:`\mathcal D`
its :math:`\beta` derivative (the frame's dilation) and :math:`\bar R` the largest local
relaxation rate: streaming and relaxation are inverted exactly in Fourier space, the rest
is explicit.  Each step takes the :math:`\beta` that puts
:math:`\langle\tilde n\tilde T\rangle` at one exactly, and removes the total momentum
(which the frame anti-damps).  A fixed point is a steady state of the kinetic equation
whatever :math:`\Delta s`; convergence is declared on the largest residual of the
right-hand side.  Anderson mixing of the last iterates accelerates the slow modes
(the shear mode's own relaxation is slow near :math:`L_c`).

Lengths are in the scaled length of eq. (3.1), times in :math:`s` of eq. (3.2).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from ns_granular.core.interrupts import RunInterrupted
from ns_granular.core.io import annotate, metadata
from ns_granular.core.observables import shear_observables
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene
from ns_granular.core.theory import free_shear_state
from ns_granular.core.validate import ParameterError
from ns_granular.kinetic.kernels import derivative_matrix, local_terms
from ns_granular.kinetic.model import (
    KineticModel,
    Moments,
    PhaseGrid,
    conserved,
    fields,
    kinetic_model,
    streaming,
)

__all__ = ["KineticConfig", "KineticResult", "solve_kinetic"]

logger = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: Cos(2 k_m x) amplitudes and means of the normal stresses, beside the shear observables.
STRESS_KEYS = ("a_xx", "a_yy", "Txx_over_T", "Tyy_over_T")
#: Observables a kinetic result reports, each with an error.
VALUE_KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio", *STRESS_KEYS)


@dataclass(frozen=True)
class KineticConfig:
    """A steady kinetic solve of one scene.

    Parameters
    ----------
    scene
        The physical set-up (its ``L``; the model's ``L_c`` is the scene's, since the
        kinetic models have Appendix A's :math:`\\eta^*` and :math:`\\zeta^*`).
    model
        Name in :data:`~ns_granular.kinetic.model.KINETIC_MODELS`.
    nx
        Spatial points (odd).
    nv
        Velocity points per axis.
    c_max
        Velocity cut-off in units of :math:`\\sqrt{\\theta/m}`.
    dt
        Pseudo-time step of the iteration (changes the path, not the fixed point).
    tol
        Largest residual of the right-hand side, relative to the largest value of f.
    max_iter
        Iterations before giving up.
    anderson
        Iterates mixed by Anderson acceleration (0: plain iteration).
    estimate_error
        Also solve on coarser grids in x and in v, and report the differences as the
        numerical error.

    Examples
    --------
    >>> from ns_granular.core.scene import Scene
    >>> KineticConfig(Scene(0.95, 2, L_over_Lc=1.2)).model
    'shakhov'
    """

    scene: Scene
    model: str = "shakhov"
    nx: int = 15
    nv: int = 40
    c_max: float = 9.0
    dt: float = 4.0
    tol: float = 1e-11
    max_iter: int = 20_000
    anderson: int = 8
    estimate_error: bool = True
    kinetic: KineticModel = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "kinetic", kinetic_model(self.model, self.scene.alpha, self.scene.dim)
        )
        if not self.dt > 0:
            raise ParameterError(f"{{dt}} = {self.dt}: must be positive", "dt")
        if not 0 < self.tol < 1:
            raise ParameterError(f"{{tol}} = {self.tol}: must lie in (0, 1)", "tol")
        if self.max_iter < 1 or self.anderson < 0:
            msg = f"{{max_iter}} = {self.max_iter}, {{anderson}} = {self.anderson}: need >= 1, >= 0"
            raise ParameterError(msg, "max_iter", "anderson")
        PhaseGrid(self.scene.dim, self.scene.l_M, self.nx, self.nv, self.c_max)  # validates

    @property
    def grid(self) -> PhaseGrid:
        """The phase-space grid of this configuration."""
        return PhaseGrid(self.scene.dim, self.scene.l_M, self.nx, self.nv, self.c_max)

    def coarser(self) -> tuple[KineticConfig, KineticConfig]:
        """The configurations of the error estimate: coarser in x, coarser in v."""
        nx = max(3, (self.nx * 2 // 3) | 1)
        # the velocity error falls like exp(-(pi/h)^2 / 2): six points fewer make it
        # hundreds of times larger, so the difference bounds the finer grid's error
        nv = max(8, self.nv - 6)
        return (
            replace(self, nx=nx, estimate_error=False),
            replace(self, nv=nv, estimate_error=False),
        )


@dataclass
class KineticResult(RunResult):
    """A kinetic steady state: :class:`RunResult` plus the converged distribution.

    Attributes
    ----------
    f
        The distribution on :attr:`grid`, shape ``grid.shape``.
    grid
        The phase-space grid.
    beta
        :math:`d\\ln\\theta/ds` of the state.
    """

    f: Array | None = None
    grid: PhaseGrid | None = None
    beta: float = math.nan


def initial_state(config: KineticConfig) -> Array:
    """Local Maxwellians of the small-amplitude theory with the model's coefficients."""
    scene, grid = config.scene, config.grid
    th = free_shear_state(scene.alpha, scene.dim, L=scene.L, model=config.model)
    p = th.profiles(grid.x)
    return grid.state(p["n"], np.stack([p["ux"], p["uy"]], axis=1), p["T"])


def thermal_energy(q: Array, dim: int) -> float:
    r""":math:`\langle \tilde n\tilde T\rangle` from the conserved densities ``q``
    (:func:`~ns_granular.kinetic.model.conserved`)."""
    return float(2 / dim * np.mean(q[3] - (q[1] ** 2 + q[2] ** 2) / (2 * q[0])))


class _Iteration:
    """The preconditioned pseudo-time map of the module docstring."""

    def __init__(self, config: KineticConfig) -> None:
        self.model = config.kinetic
        self.grid = config.grid
        self.dt = config.dt
        g = self.grid
        self.derivative = derivative_matrix(g.nv, g.h)
        self.local = np.empty(g.shape)
        self.dilation = np.empty(g.shape)
        self.kc = g.k[None, :, None, None] * g.c[None, None, :, None]
        w = np.exp(-(g.c[:, None] ** 2 + g.c[None, :] ** 2) / 2)
        cx, cy = np.meshgrid(g.c, g.c, indexing="ij")
        # shapes that carry unit momentum and no mass or energy (the grid is symmetric)
        self.momentum_shapes = [cx * w / (g.weight * np.sum(cx**2 * w)), cy * w]
        self.momentum_shapes[1] = cy * w / (g.weight * np.sum(cy**2 * w))

    def step(self, f: Array) -> tuple[Array, float, float]:
        """One step: the new state, the step's beta and the residual at ``f``."""
        g, dt, m = self.grid, self.dt, self.model
        local, dilation = self.local, self.dilation
        local_terms(
            f, g.c, self.derivative, m.nu_star, m.zeta_star, m.prandtl, g.dim, local, dilation
        )
        r0 = streaming(f, g) + local
        mom = Moments.of(f, g)
        rbar = 2 * self.model.nu_star * float(np.max(mom.n * np.sqrt(mom.T)))
        inverse = 1 / (1 + dt * (1j * self.kc + rbar))

        def precondition(F: Array) -> Array:
            return np.fft.irfft(inverse * np.fft.rfft(F, axis=1), n=g.nx, axis=1)

        d0, d1 = precondition(r0), precondition(dilation)
        beta = self._beta(f + dt * d0, dt * d1)
        residual = float(np.max(np.abs(r0 + beta * dilation)) / np.max(np.abs(f)))
        new = f + dt * (d0 + beta * d1)
        total = conserved(new, g)[1:3].mean(axis=1)
        for shape, p in zip(self.momentum_shapes, total, strict=True):
            new[0] -= p * shape
        return new, beta, residual

    def _beta(self, f0: Array, df: Array) -> float:
        """The beta with <n T>(f0 + beta df) = 1: the moments are linear in beta, so
        Newton runs on their sums (a smooth scalar function, a few steps)."""
        g = self.grid
        q0, dq = conserved(f0, g), conserved(df, g)
        beta = -2 * self.model.zeta_star
        for _ in range(20):
            w0 = thermal_energy(q0 + beta * dq, g.dim) - 1
            slope = (thermal_energy(q0 + (beta + 1e-4) * dq, g.dim) - 1 - w0) / 1e-4
            beta -= w0 / slope
            if abs(w0) < 1e-15:
                break
        return beta


class _Anderson:
    """Anderson's mixing of the last ``depth + 1`` iterates x with their images g:
    the combination of the images whose residuals g - x combine to the least norm."""

    def __init__(self, depth: int) -> None:
        self.depth = depth
        self.xs: list[Array] = []
        self.gs: list[Array] = []

    def clear(self) -> None:
        self.xs.clear()
        self.gs.clear()

    def mix(self, x: Array, g: Array) -> Array:
        self.xs.append(x.ravel())
        self.gs.append(g.ravel())
        del self.xs[: -self.depth - 1], self.gs[: -self.depth - 1]
        if len(self.xs) < 2:
            return g
        G = np.array(self.gs)
        F = G - np.array(self.xs)
        dF, dG = np.diff(F, axis=0), np.diff(G, axis=0)
        gram = dF @ dF.T
        # a small ridge keeps the normal equations regular when iterates align
        gram += 1e-12 * np.trace(gram) * np.eye(len(gram))
        gamma = np.linalg.solve(gram, dF @ F[-1])
        return (G[-1] - gamma @ dG).reshape(g.shape)


def _iterate(config: KineticConfig) -> tuple[Array, float, float, int, bool]:
    """Iterate from the theory's state; return (f, beta, residual, steps, converged)."""
    it = _Iteration(config)
    f = initial_state(config)
    mixer = _Anderson(config.anderson)
    beta, residual = math.nan, math.inf
    for n in range(1, config.max_iter + 1):
        new, beta, residual = it.step(f)
        if residual < config.tol:
            return f, beta, residual, n, True
        if config.anderson:
            new = mixer.mix(f, new)
            if np.min(new[0]) < -1e-3 * np.max(new[0]):  # mixing left the physical set
                mixer.clear()
                new = it.step(f)[0]
        f = new
    return f, beta, residual, config.max_iter, False


def _values(f: Array, grid: PhaseGrid, beta: float, model: KineticModel) -> dict[str, Any]:
    """The shear-state observables and normal stresses of a converged state."""
    fl = fields(f, grid)
    # the frame's theta is one only to the iteration's tolerance: read beta in it
    beta_true = beta / math.sqrt(fl["theta"])
    obs = shear_observables(
        fl["n"], fl["ux"], fl["uy"], fl["T"], grid.l_M, grid.dim,
        beta=beta_true, zeta_star=model.zeta_star,
    )  # fmt: skip
    cos2 = np.cos(4 * math.pi * (grid.x - obs.phase) / grid.l_M)
    p = fl["n"] * fl["T"]
    txx, tyy = fl["Txx"] / fl["T"], fl["Tyy"] / fl["T"]
    values: dict[str, Any] = obs.values()
    values.update(
        a_xx=2 * float(np.mean((txx - 1) * cos2)),
        a_yy=2 * float(np.mean((tyy - 1) * cos2)),
        Txx_over_T=float(np.mean(p * txx) / np.mean(p)),
        Tyy_over_T=float(np.mean(p * tyy) / np.mean(p)),
        phase=obs.phase,
    )
    return values


def solve_kinetic(config: KineticConfig) -> KineticResult:
    """The kinetic model's free shear state, with its numerical error.

    The error of each value is the sum of its differences from the solves on a grid
    coarser in x and on one coarser in v (:meth:`KineticConfig.coarser`), plus the
    iteration's residual; :func:`tests` check it against a much finer grid.
    """
    t0 = time.perf_counter()
    try:
        f, beta, residual, steps, ok = _iterate(config)
    except KeyboardInterrupt:
        msg = "kinetic solve interrupted; nothing was kept"
        raise RunInterrupted(msg, checkpoint=None, tau=math.nan) from None
    grid, model = config.grid, config.kinetic
    values = _values(f, grid, beta, model)
    errors = {k: math.nan for k in VALUE_KEYS}
    cost: dict[str, Any] = {"iterations": steps, "residual": residual}
    if ok and config.estimate_error:
        coarse = [solve_kinetic(c) for c in config.coarser()]
        errors = {
            k: sum(abs(values[k] - c.values[k]) for c in coarse) + residual for k in VALUE_KEYS
        }
        cost["coarse_iterations"] = [c.cost["iterations"] for c in coarse]
    state = values["state"]
    success = ok and state == "shear"
    message = (
        f"steady after {steps} iterations (residual {residual:.1e}), state {state!r}"
        if ok
        else f"not steady after {steps} iterations (residual {residual:.1e} > {config.tol})"
    )
    flat = {k: values[k] for k in (*VALUE_KEYS, "state", "phase")}
    flat.update({f"{k}_error": v for k, v in errors.items()})
    res = KineticResult(
        scene=config.scene,
        config=config,
        success=success,
        message=message,
        values={k: values[k] for k in (*VALUE_KEYS, "state", "direction")},
        errors=errors,
        wall_s=time.perf_counter() - t0,
        cost=cost,
        dataset=_dataset(config, f, beta, flat),
        extra={"beta": beta},
        f=f,
        grid=grid,
        beta=beta,
    )
    return res


def _dataset(config: KineticConfig, f: Array, beta: float, flat: dict[str, Any]) -> xr.Dataset:
    """The profiles of a kinetic state, with its values, errors and parameters."""
    grid = config.grid
    fl = fields(f, grid)
    data = {k: ("x", np.asarray(fl[k])) for k in ("n", "ux", "uy", "T")}
    data["txx"] = ("x", fl["Txx"] / fl["T"])
    data["tyy"] = ("x", fl["Tyy"] / fl["T"])
    ds = xr.Dataset(data, coords={"x": grid.x}, attrs=metadata(config, beta=beta, **flat))
    annotate(ds)
    return ds
