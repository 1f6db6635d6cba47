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
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np
import xarray as xr
from numpy.typing import NDArray
from tqdm.auto import tqdm

from ns_granular.core.interrupts import RunInterrupted
from ns_granular.core.io import annotate, metadata
from ns_granular.core.observables import shear_observables
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene
from ns_granular.core.status import STATUS_FAILED, STATUS_STOPPED, STATUS_SUCCESS
from ns_granular.core.theory import free_shear_state
from ns_granular.core.validate import ParameterError
from ns_granular.kinetic.kernels import derivative_matrix, local_terms
from ns_granular.kinetic.model import (
    DRIFT_MARGIN,
    KineticModel,
    Moments,
    PhaseGrid,
    conserved,
    fields,
    kinetic_model,
    resample,
    streaming,
)

__all__ = [
    "KineticBranch",
    "KineticConfig",
    "KineticResult",
    "PseudoTimeIteration",
    "check_iteration",
    "check_start",
    "continue_kinetic",
    "iterate",
    "shear_values",
    "solve_kinetic",
    "start_from",
    "steady_result",
]

logger = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: Default velocity spacing: the velocity error falls like exp(-(pi/h)^2/2), about 1e-8
#: at this spacing (benchmarks/kinetic_convergence.py).
VELOCITY_SPACING = 0.46
#: Thermal speeds between the largest flow velocity and the default cut-off.
THERMAL_WIDTHS = 7.0
#: The shear state's flow exceeds the small-amplitude theory's by up to this factor.
FLOW_MARGIN = 1.2
#: Smallest default cut-off, in thermal speeds.
MIN_CUTOFF = 9.0
#: Largest difference of two points' phases (fractions of the box) that the secant
#: predictor combines.
PHASE_AGREEMENT = 1e-3
#: Largest value, relative to its peak, of a converged state's Maxwellian envelope at the
#: cut-off (6.8 thermal speeds).
CUTOFF_TOLERANCE = 1e-10
#: How far below the plain step's minimum, relative to its peak, a mixed iterate may
#: reach before the mixing is restarted.
MIXING_NEGATIVITY = 1e-3
#: The least fall of the residual, as a factor, over a stall window of :func:`iterate`.
STALL_FALL = 0.9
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
        Velocity points per axis; None: a spacing of ``VELOCITY_SPACING``.
    c_max
        Velocity cut-off in units of :math:`\\sqrt{\\theta/m}`; None: the theory's
        flow amplitude plus ``THERMAL_WIDTHS`` thermal speeds (at least 9).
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
    wall_budget_s
        Wall-time budget in seconds of the iteration from the start; past it the solve
        stops unconverged and says so (the error estimate's coarser solves, which start
        from the converged state, come on top).

    Examples
    --------
    >>> from ns_granular.core.scene import Scene
    >>> KineticConfig(Scene(0.95, 2, L_over_Lc=1.2)).model
    'shakhov'
    """

    scene: Scene
    model: str = "shakhov"
    nx: int = 15
    nv: int | None = None
    c_max: float | None = None
    dt: float = 4.0
    tol: float = 1e-11
    max_iter: int = 20_000
    anderson: int = 16
    estimate_error: bool = True
    wall_budget_s: float = math.inf
    kinetic: KineticModel = field(init=False, repr=False, compare=False)
    #: Names of the error estimate's solves, in the order of :meth:`coarser`.
    variants: ClassVar[tuple[str, ...]] = ("coarse_x", "coarse_v")

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "kinetic", kinetic_model(self.model, self.scene.alpha, self.scene.dim)
        )
        if self.c_max is None:
            th = free_shear_state(
                self.scene.alpha, self.scene.dim, L=self.scene.L, model=self.model, warn=False
            )
            flow = FLOW_MARGIN * math.sqrt(2) * th.omega_tilde
            c_max = max(MIN_CUTOFF, flow + THERMAL_WIDTHS * math.sqrt(1 + th.A))
            object.__setattr__(self, "c_max", round(c_max, 1))
        if self.nv is None:
            nv = math.ceil(2 * float(self.c_max) / VELOCITY_SPACING) + 1  # type: ignore[arg-type]
            object.__setattr__(self, "nv", nv)
        check_iteration(self)
        _ = self.grid  # validates nx, nv and c_max

    @property
    def grid(self) -> PhaseGrid:
        """The phase-space grid of this configuration."""
        assert self.nv is not None and self.c_max is not None  # resolved in __post_init__
        return PhaseGrid(self.scene.dim, self.scene.l_M, self.nx, self.nv, self.c_max)

    def coarser(self) -> tuple[KineticConfig, KineticConfig]:
        """The configurations of the error estimate: coarser in x, coarser in v."""
        nx = max(3, (self.nx * 2 // 3) | 1)
        # the velocity error falls like exp(-(pi/h)^2 / 2): six points fewer make it
        # hundreds of times larger, so the difference bounds the finer grid's error
        nv = max(8, self.grid.nv - 6)
        return (
            replace(self, nx=nx, estimate_error=False),
            replace(self, nv=nv, estimate_error=False),
        )


def check_iteration(config: Any) -> None:
    """Refuse a configuration's bad ``dt``, ``tol``, ``wall_budget_s``, ``max_iter`` or
    ``anderson`` (the fields :func:`iterate` reads)."""
    c = config
    if not c.dt > 0:
        raise ParameterError(f"{{dt}} = {c.dt}: must be positive", "dt")
    if not 0 < c.tol < 1:
        raise ParameterError(f"{{tol}} = {c.tol}: must lie in (0, 1)", "tol")
    if not c.wall_budget_s > 0:
        msg = f"{{wall_budget_s}} = {c.wall_budget_s}: must be positive"
        raise ParameterError(msg, "wall_budget_s")
    if c.max_iter < 1 or c.anderson < 0:
        msg = f"{{max_iter}} = {c.max_iter}, {{anderson}} = {c.anderson}: need >= 1, >= 0"
        raise ParameterError(msg, "max_iter", "anderson")


@dataclass
class KineticResult(RunResult):
    """A kinetic steady state: a :class:`~ns_granular.core.results.RunResult` with the
    converged distribution.

    Attributes
    ----------
    f
        The distribution on ``grid``, shape ``grid.shape``.
    grid
        The phase-space grid.
    beta
        :math:`d\\ln\\theta/ds` of the state.
    """

    f: Array | None = None
    grid: PhaseGrid | None = None
    beta: float = math.nan


def cutoff_fraction(f: Array, grid: PhaseGrid) -> float:
    """The local Maxwellians' value at the velocity cut-off over their peak, at worst.

    The envelope of the distribution, from its moments: the grid-scale ringing that the
    spectral drift leaves at the 1e-8 level (without effect on the moments, see the
    convergence benchmark) does not count.
    """
    mom = Moments.of(f, grid)
    gap = grid.c_max - np.max(np.abs(mom.u), axis=1)
    return float(np.max(np.exp(-(np.maximum(gap, 0) ** 2) / (2 * mom.T))))


def initial_state(config: KineticConfig) -> Array:
    """Local Maxwellians of the small-amplitude theory with the model's coefficients."""
    scene, grid = config.scene, config.grid
    th = free_shear_state(scene.alpha, scene.dim, L=scene.L, model=config.model, warn=False)
    p = th.profiles(grid.x)
    return grid.state(p["n"], np.stack([p["ux"], p["uy"]], axis=1), p["T"])


def thermal_energy(q: Array, dim: int) -> float:
    r""":math:`\langle \tilde n\tilde T\rangle` from the conserved densities ``q``
    (:func:`~ns_granular.kinetic.model.conserved`)."""
    return float(2 / dim * np.mean(q[3] - (q[1] ** 2 + q[2] ** 2) / (2 * q[0])))


def grid_mass(f: Array, grid: PhaseGrid) -> float:
    """The mean mass density of a state (or of an update)."""
    return float(grid.weight * np.sum(f[0]) / grid.nx)


class PseudoTimeIteration(ABC):
    """The preconditioned pseudo-time map of the module docstring, for any local terms:
    a subclass gives them (:meth:`terms`) and the preconditioner's rate
    (:meth:`relaxation`).

    Parameters
    ----------
    grid
        The phase-space grid.
    dt
        Pseudo-time step.
    beta
        The first guess of beta (the HCS's).
    """

    def __init__(self, grid: PhaseGrid, dt: float, beta: float) -> None:
        self.grid = grid
        self.dt = dt
        self.beta = beta
        g = self.grid
        self.kc = g.k[None, :, None, None] * g.c[None, None, :, None]
        w = np.exp(-(g.c[:, None] ** 2 + g.c[None, :] ** 2) / 2)
        cx, cy = np.meshgrid(g.c, g.c, indexing="ij")
        # a shape of unit mass, no momentum and no energy, and shapes of unit momentum
        # and no mass or energy (the grid is symmetric)
        c2 = cx**2 + cy**2
        m0, m2, m4 = (g.weight * np.sum(c2**p * w) for p in (0, 1, 2))
        self.mass_shape = (m4 - m2 * c2) * w / (m0 * m4 - m2**2)
        self.momentum_shapes = [cx * w / (g.weight * np.sum(cx**2 * w)), cy * w]
        self.momentum_shapes[1] = cy * w / (g.weight * np.sum(cy**2 * w))

    def step(self, f: Array) -> tuple[Array, float, float]:
        """One step: the new state, the step's beta and the residual at ``f``."""
        g, dt = self.grid, self.dt
        local, dilation = self.terms(f)
        r0 = streaming(f, g) + local
        rbar = self.relaxation(f)
        inverse = 1 / (1 + dt * (1j * self.kc + rbar))

        def precondition(F: Array) -> Array:
            return np.fft.irfft(inverse * np.fft.rfft(F, axis=1), n=g.nx, axis=1)

        d0, d1 = precondition(r0), precondition(dilation)
        for d in (d0, d1):  # a velocity-dependent rate does not keep the mass by itself
            d[0] -= grid_mass(d, g) * self.mass_shape
        beta = self.beta = self._beta(f + dt * d0, dt * d1)
        residual = float(np.max(np.abs(r0 + beta * dilation)) / np.max(np.abs(f)))
        new = f + dt * (d0 + beta * d1)
        self.remove_momentum(new)
        return new, beta, residual

    def remove_momentum(self, f: Array) -> None:
        """Set the total momentum of ``f`` to zero, in place (the frame anti-damps it)."""
        total = conserved(f, self.grid)[1:3].mean(axis=1)
        for shape, p in zip(self.momentum_shapes, total, strict=True):
            f[0] -= p * shape

    def splice(self, mixed: Array, new: Array, plain: NDArray[np.bool_]) -> Array:
        """``mixed`` with ``new``'s values at the ``plain`` velocities, and with the mass
        of ``new`` and no momentum."""
        mixed[..., plain] = new[..., plain]
        mixed[0] -= (grid_mass(mixed, self.grid) - grid_mass(new, self.grid)) * self.mass_shape
        self.remove_momentum(mixed)
        return mixed

    @abstractmethod
    def terms(self, f: Array) -> tuple[Array, Array]:
        """The local terms at beta = 0 and their beta derivative (the dilation)."""

    @abstractmethod
    def relaxation(self, f: Array) -> Array:
        """The preconditioner's rate, broadcastable to the rfft of a state in l."""

    def _beta(self, f0: Array, df: Array) -> float:
        """The beta with <n T>(f0 + beta df) = 1: the moments are linear in beta, so
        Newton runs on their sums (a smooth scalar function, a few steps)."""
        g = self.grid
        q0, dq = conserved(f0, g), conserved(df, g)
        beta = self.beta
        for _ in range(20):
            w0 = thermal_energy(q0 + beta * dq, g.dim) - 1
            slope = (thermal_energy(q0 + (beta + 1e-4) * dq, g.dim) - 1 - w0) / 1e-4
            if not slope or not math.isfinite(slope):  # a degenerate state: no correction
                break
            beta -= w0 / slope
            if abs(w0) < 1e-15:
                break
        return beta


class _KineticIteration(PseudoTimeIteration):
    """The pseudo-time map of a BGK-type model (the compiled local terms)."""

    def __init__(self, config: KineticConfig) -> None:
        self.model = config.kinetic
        super().__init__(config.grid, config.dt, -2 * self.model.zeta_star)
        g = self.grid
        self.derivative = derivative_matrix(g.nv, g.h)
        self.local = np.empty(g.shape)
        self.dilation = np.empty(g.shape)

    def terms(self, f: Array) -> tuple[Array, Array]:
        g, m = self.grid, self.model
        local_terms(
            f, g.c, self.derivative, m.nu_star, m.zeta_star, m.prandtl, g.dim,
            self.local, self.dilation,
        )  # fmt: skip
        return self.local, self.dilation

    def relaxation(self, f: Array) -> Array:
        r"""The preconditioner's rate :math:`\bar R`: the largest local relaxation rate,
        raised where the explicit drift needs it.

        A drift mode of rate :math:`i\lambda` on top of a local rate :math:`R` is damped
        by the step for every :math:`\Delta s` when
        :math:`\bar R > (\lambda^2 + R^2)/(2R)`; the spectral drift reaches
        :math:`\lambda = (\pi/h)\max(|a_x| + |a_y|)` with :math:`a = Ac - B`.
        """
        g, m = self.grid, self.model
        mom = Moments.of(f, g)
        rate = mom.n * np.sqrt(mom.T)
        A = float(np.max(np.abs(self.beta / 2 + m.zeta_star * rate)))
        B = float(np.max((m.zeta_star * rate[:, None] * np.abs(mom.u)).sum(axis=1)))
        speed = np.abs(g.c)[:, None] + np.abs(g.c)[None, :]
        drift = math.pi / g.h * (A * speed + B)  # the drift's rate where a packet sits
        low, high = 2 * m.nu_star * float(np.min(rate)), 2 * m.nu_star * float(np.max(rate))
        return np.maximum(high, DRIFT_MARGIN * (drift**2 + low**2) / (2 * low))[None, None]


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


def iterate(
    config: Any,
    it: PseudoTimeIteration,
    start: Array,
    *,
    plain: NDArray[np.bool_] | None = None,
    progress: str | None = None,
    stall_window: int | None = None,
    stall_tol: float = 0.0,
) -> tuple[Array, float, float, int, str]:
    """Iterate ``it`` from ``start`` with the ``tol``, ``max_iter``, ``anderson`` and
    ``wall_budget_s`` of ``config``; return (f, beta, residual, steps, why it stopped:
    ``converged``, ``diverged``, ``stalled``, ``wall_budget`` or ``max_iter``).

    ``plain`` (nv, nv) marks the velocities that take the plain step, not the mixed
    one: a fast local relaxation there (the Boltzmann operator's sponge) converges by
    itself, and stale iterates would only feed it back.  ``progress``: the description
    of a progress bar in the residual's decades (None: no bar).  ``stall_window``: stop
    (``stalled``) when the residual has not fallen by ``STALL_FALL`` over that many
    iterations (None: never); a residual below ``stall_tol`` there counts as converged
    (the discretisation's floor)."""
    deadline = time.perf_counter() + config.wall_budget_s
    f = start.copy()
    mixer = _Anderson(config.anderson)
    beta, residual = math.nan, math.inf
    decades = -math.log10(config.tol)
    history: list[float] = []
    before = math.inf  # the least residual before the stall window
    with tqdm(
        total=round(decades, 1),
        disable=progress is None,
        desc=progress,
        leave=False,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}{postfix}",
    ) as bar:
        for n in range(1, config.max_iter + 1):
            new, beta, residual = it.step(f)
            if math.isfinite(residual) and residual > 0:
                bar.set_postfix_str(f"residual {residual:.1e}", refresh=False)
                bar.update(round(min(max(-math.log10(residual), 0.0), decades), 1) - bar.n)
            if residual < config.tol:
                return f, beta, residual, n, "converged"
            if not np.isfinite(residual):
                return f, beta, residual, n, "diverged"
            if time.perf_counter() > deadline:
                return f, beta, residual, n, "wall_budget"
            history.append(residual)
            if stall_window is not None and n > stall_window:
                before = min(before, history[n - stall_window - 1])
                if residual > STALL_FALL * before:
                    return f, beta, residual, n, "converged" if residual < stall_tol else "stalled"
            if config.anderson:
                mixed = mixer.mix(f, new)
                # a mixed iterate more negative than the plain step left the physical set
                # (a coarse grid's converged state may itself dip below zero)
                floor = min(0.0, float(np.min(new[0])))
                if np.min(mixed[0]) < floor - MIXING_NEGATIVITY * np.max(new[0]):
                    mixer.clear()
                else:
                    new = mixed if plain is None else it.splice(mixed, new, plain)
            f = new
        return f, beta, residual, config.max_iter, "max_iter"


def shear_values(f: Array, grid: PhaseGrid, beta: float, zeta_star: float) -> dict[str, Any]:
    """The shear-state observables and normal stresses of a converged state; the
    cooling ratio is over the HCS's ``zeta_star`` (Appendix A's, as the DSMC's)."""
    fl = fields(f, grid)
    # the frame's theta is one only to the iteration's tolerance: read beta in it
    beta_true = beta / math.sqrt(fl["theta"])
    obs = shear_observables(
        fl["n"], fl["ux"], fl["uy"], fl["T"], grid.l_M, grid.dim,
        beta=beta_true, zeta_star=zeta_star,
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


def solve_kinetic(config: KineticConfig, *, initial: Array | None = None) -> KineticResult:
    """The kinetic model's free shear state, with its numerical error.

    ``initial`` is a state on ``config.grid`` to start from (a neighbour on a branch);
    None starts from the small-amplitude theory with the model's coefficients.  A
    distribution that reaches the velocity cut-off (more than ``CUTOFF_TOLERANCE``
    of its peak there) is reported as a failure that names ``c_max``.

    The error of each value is the sum of its differences from the solves on a grid
    coarser in x and on one coarser in v (:meth:`KineticConfig.coarser`), plus the
    iteration's residual; tests/ns_granular/kinetic/test_kinetic_steady.py checks it against a
    much finer grid.
    """
    t0 = time.perf_counter()
    zeta = config.kinetic.zeta_star
    try:
        check_start(initial, config.grid)
        start = initial_state(config) if initial is None else initial
        f, beta, residual, steps, stop = iterate(config, _KineticIteration(config), start)
        if (
            stop == "converged"
            and config.anderson
            and shear_values(f, config.grid, beta, zeta)["state"] == "hcs"
        ):
            # mixing converges to any fixed point, the unstable HCS too; the plain
            # iteration follows the instability out of it
            logger.info("mixing reached the HCS; plain iteration from the theory's state")
            plain = replace(config, anderson=0, estimate_error=False)
            again = iterate(plain, _KineticIteration(plain), initial_state(plain))
            f, beta, residual, more, stop = again
            steps += more
    except KeyboardInterrupt:
        msg = "kinetic solve interrupted; nothing was kept"
        raise RunInterrupted(msg, checkpoint=None, tau=math.nan) from None
    coarse: list[KineticResult] = []
    values = shear_values(f, config.grid, beta, zeta)
    if stop == "converged" and config.estimate_error and values["state"] == "shear":
        # started from this state: the same fixed point, reached in fewer iterations
        for c in config.coarser():
            coarse.append(solve_kinetic(c, initial=start_from(f, config.grid, c.grid)))
    return steady_result(config, f, beta, residual, steps, stop, zeta, coarse, t0)


def check_start(initial: Array | None, grid: PhaseGrid) -> None:
    """Refuse a start that is not a state on ``grid``."""
    if initial is not None and initial.shape != grid.shape:
        msg = f"initial state of shape {initial.shape}, the grid's is {grid.shape}"
        raise ValueError(msg)


def steady_result(
    config: Any,
    f: Array,
    beta: float,
    residual: float,
    steps: int,
    stop: str,
    zeta_star: float,
    coarse: list[KineticResult],
    t0: float,
) -> KineticResult:
    """The result of an iteration that stopped for ``stop`` at ``f`` (:func:`iterate`).

    The error of each value is the sum of its differences from the ``coarse`` solves
    plus the residual (none without them).  ``config`` holds the ``scene``, ``grid``,
    ``tol``, ``dt``, ``c_max`` and ``wall_budget_s`` of the solve."""
    ok = stop == "converged"
    grid = config.grid
    values = shear_values(f, grid, beta, zeta_star)
    errors = {k: math.nan for k in VALUE_KEYS}
    cost: dict[str, Any] = {"iterations": steps, "residual": residual}
    if coarse:
        errors = {
            k: sum(abs(values[k] - c.values[k]) for c in coarse) + residual for k in VALUE_KEYS
        }
        for name, c in zip(config.variants, coarse, strict=True):
            cost[f"{name}_iterations"] = c.cost["iterations"]
            if not c.success:
                errors = {k: math.nan for k in VALUE_KEYS}
    state = values["state"]
    edge = cutoff_fraction(f, grid)
    if ok and state == "shear" and edge <= CUTOFF_TOLERANCE:
        status = STATUS_SUCCESS
    elif ok or stop == "diverged":  # steady, but not a shear state within the velocity box
        status = STATUS_FAILED
    else:
        status = STATUS_STOPPED
    message = (
        f"steady after {steps} iterations (residual {residual:.1e}), state {state!r}"
        if ok
        else f"not steady after {steps} iterations (residual {residual:.1e} > {config.tol})"
    )
    if stop == "stalled":
        message += (
            f": it stalled (the residual fell by less than {1 - STALL_FALL:.0%} over "
            f"the last {config.stall_window} iterations), a floor of the discretisation "
            f"above tol: raise tol"
        )
    if stop == "wall_budget":
        message += (
            f": stopped at the wall-time budget of {config.wall_budget_s:g} s; "
            "raise wall_budget_s (solve: budget_s)"
        )
    if stop == "diverged":
        message = (
            f"the iteration diverged at step {steps} (non-finite residual): raise c_max "
            f"and nv, or lower dt (now {config.dt:g})"
        )
    if edge > CUTOFF_TOLERANCE:
        message += (
            f"; the distribution reaches the velocity cut-off (its Maxwellian envelope is "
            f"{edge:.1e} of its peak at c_max = {config.c_max:g}): raise c_max (and nv "
            f"with it)"
        )
    if coarse and not all(c.success for c in coarse):
        failed = [n for n, c in zip(config.variants, coarse, strict=True) if not c.success]
        message += f"; no error estimate: the {', '.join(failed)} solve did not converge"
    flat = {k: values[k] for k in (*VALUE_KEYS, "state", "phase")}
    flat.update({f"{k}_error": v for k, v in errors.items()})
    return KineticResult(
        scene=config.scene,
        config=config,
        status=status,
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


def start_from(f: Array, grid: PhaseGrid, target: PhaseGrid) -> Array:
    """``f`` on the ``target`` grid, with the mass of ``f`` (the iteration keeps the mass of
    its start, and the mass sets the box in mean free paths: another mass is another
    problem)."""
    new = resample(f, grid, target)
    return new * (grid_mass(f, grid) / grid_mass(new, target))


def _dataset(config: Any, f: Array, beta: float, flat: dict[str, Any]) -> xr.Dataset:
    """The profiles of a kinetic state, with its values, errors and parameters."""
    grid = config.grid
    fl = fields(f, grid)
    data = {k: ("x", np.asarray(fl[k])) for k in ("n", "ux", "uy", "T")}
    data["txx"] = ("x", fl["Txx"] / fl["T"])
    data["tyy"] = ("x", fl["Tyy"] / fl["T"])
    ds = xr.Dataset(data, coords={"x": grid.x}, attrs=metadata(config, beta=beta, **flat))
    annotate(ds)
    return ds


def _predict(done: list[KineticResult], R: float) -> Array | None:
    """The secant predictor from the last two converged points (None: start from the
    theory, which predicts the amplitude better than a single neighbour does)."""
    good = [r for r in done if r.success and r.f is not None][-2:]
    if len(good) < 2:
        return None
    (r0, r1) = good
    R0, R1 = r0.scene.ratio(), r1.scene.ratio()
    assert r0.f is not None and r1.f is not None
    guess = r1.f + (R - R1) / (R1 - R0) * (r1.f - r0.f)
    # the phases of the two points may differ: align only when they agree
    shift = [r.dataset.attrs["phase"] / r.scene.l_M for r in good]
    return guess if abs(shift[0] - shift[1]) < PHASE_AGREEMENT else None


@dataclass(kw_only=True)
class KineticBranch(RunResult):
    """A branch of kinetic shear states in L/L_c (continuation; the common
    :class:`~ns_granular.core.results.RunResult`, whose ``values`` and ``errors`` are
    the last point's).

    Its status is the worst of its points' (failed before stopped early), and its
    message names each point that did not converge.

    Attributes
    ----------
    results
        One :class:`KineticResult` per ratio, in the order asked.
    """

    results: list[KineticResult]

    def summary(self) -> dict[str, Any]:
        """The branch as lists over L/L_c (JSON friendly), with its outcome."""
        ds = self.dataset
        out: dict[str, Any] = {"L_over_Lc": [float(x) for x in ds["L_over_Lc"].values]}
        for name in ds.data_vars:
            out[str(name)] = [v.item() for v in ds[name].values]
        out.update(status=self.status, success=self.success, message=self.message)
        out["wall_s"] = self.wall_s
        return out


def continue_kinetic(
    config: KineticConfig, ratios: Any, *, progress: bool = False
) -> KineticBranch:
    """The branch at ``ratios`` of L/L_c, each point started from the previous one.

    The previous point's distribution, on the same number of grid points, is a stretched
    version of the next one's start: the box changes, the profiles barely do.
    """
    from tqdm.auto import tqdm

    ratios = [float(R) for R in ratios]
    # one grid for the branch, wide enough for its largest flow at no coarser spacing
    top = KineticConfig(config.scene.with_box(L_over_Lc=max(ratios)), model=config.model)
    c_max = max(float(config.c_max), float(top.c_max))  # type: ignore[arg-type]
    nv = max(config.grid.nv, math.ceil(2 * c_max / config.grid.h) + 1)
    config = replace(config, c_max=c_max, nv=nv)
    results: list[KineticResult] = []
    t0 = time.perf_counter()
    for R in tqdm(ratios, desc="kinetic branch", unit="point", disable=not progress):
        cfg = replace(config, scene=config.scene.with_box(L_over_Lc=R))
        res = solve_kinetic(cfg, initial=_predict(results, R))
        results.append(res)
        logger.info("L/L_c %.4g: %s", R, res.message)
    data = {k: ("L_over_Lc", [r.values[k] for r in results]) for k in VALUE_KEYS}
    data.update({f"{k}_error": ("L_over_Lc", [r.errors[k] for r in results]) for k in VALUE_KEYS})
    data["success"] = ("L_over_Lc", [int(r.success) for r in results])
    ds = xr.Dataset(
        data,
        coords={"L_over_Lc": [float(R) for R in ratios]},
        attrs=metadata(config, wall_s=time.perf_counter() - t0, points=len(results)),
    )
    annotate(ds)
    statuses = [r.status for r in results]
    failed = "; ".join(
        f"L/L_c {r.scene.ratio():.4g}: {r.message}" for r in results if not r.success
    )
    last = results[-1]
    return KineticBranch(
        scene=last.scene,
        config=config,
        status=min(statuses) if min(statuses) < 0 else max(statuses),
        message=failed or "every point converged",
        values=dict(last.values),
        errors=dict(last.errors),
        wall_s=time.perf_counter() - t0,
        cost={"iterations": sum(int(r.cost["iterations"]) for r in results)},
        dataset=ds,
        results=results,
    )
