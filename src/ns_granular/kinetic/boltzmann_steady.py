r"""The free shear state of the inelastic Boltzmann equation for hard disks, solved
deterministically: a steady state of the theta-rescaled frame.

The equation is that of :mod:`.boltzmann`, with the streaming of the kinetic models,

.. math::
    \partial_s\tilde f + c_x\,\partial_x\tilde f = \tilde Q(\tilde f, \tilde f)
        - \sigma(c)\,(\tilde f - \tilde f_M) - \beta\,\mathcal D(\tilde f),

in the units of :mod:`.steady` (lengths in the scaled length of eq. (3.1), times in
:math:`s` of eq. (3.2)), :math:`\mathcal D` the frame's dilation
(``boltzmann.dilation``) and :math:`\sigma` the sponge (:func:`~.boltzmann.sponge`)
that damps the velocities beyond the truncated operator's reach towards the local
Maxwellian, without touching mass, momentum or the energy loss.  The steady state is
the fixed point of the pseudo-time map of :mod:`.steady`, preconditioned with the exact
inverse of streaming plus the largest loss frequency (:func:`~.boltzmann.precondition_rate`),
accelerated by Anderson mixing, from the Shakhov model's shear state on the same grid.

The numerical error of each value is the sum of its differences from five variant
solves, each started from the converged state: fewer points in x, a coarser velocity
spacing, one velocity point more (the other parity), a box one thermal speed smaller,
and the operator's angular and radial rules at two thirds of their points; plus the
residual.  The variants iterate to a tenth of the solve's tolerance: started from its
state, they would otherwise stop before their difference from it has developed.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import ClassVar

from ns_granular.core.interrupts import RunInterrupted
from ns_granular.core.scene import Scene
from ns_granular.core.theory import free_shear_state
from ns_granular.core.transport import zeta_star
from ns_granular.core.validate import ParameterError
from ns_granular.kinetic.boltzmann import (
    CUTOFF_OVER_HALF_PERIOD,
    SPONGE_MARGIN,
    BoltzmannOperator,
    local_terms,
    precondition_rate,
    sponge,
)
from ns_granular.kinetic.model import PhaseGrid
from ns_granular.kinetic.steady import (
    FLOW_MARGIN,
    Array,
    KineticConfig,
    KineticResult,
    PseudoTimeIteration,
    check_iteration,
    check_start,
    iterate,
    shear_values,
    solve_kinetic,
    start_from,
    steady_result,
)

__all__ = ["BoltzmannConfig", "BoltzmannIteration", "shakhov_start", "solve_boltzmann"]

logger = logging.getLogger(__name__)

#: Default velocity spacing, in thermal speeds.
BOLTZMANN_SPACING = 0.5
#: Thermal speeds between the largest flow velocity and the sponge.
SPONGE_WIDTHS = 5.0
#: Smallest default cut-off, in thermal speeds: the error estimate's box variant, one
#: thermal speed smaller, keeps its sponge beyond 5.7 thermal speeds (closer, the
#: iteration stalls above 1e-6: at alpha 0.97, L/L_c 1.05, a cut-off of 7.9).
MIN_CUTOFF = 10.0
#: Residual of the Shakhov start.
START_TOL = 1e-7
#: The quadrature variant's share of the operator's angular and radial points.
QUADRATURE_SHARE = 2 / 3
#: Thermal speeds the box variant's cut-off is below the solve's.
BOX_STEP = 1.0
#: The variants' tolerance over the solve's: they start from the solve's state, so that
#: at the solve's own tolerance their difference from it has not developed (omega~'s
#: from the coarser velocity grid at alpha 0.95, L/L_c 1.2: 8.3e-5 at 1e-6, 1.1e-4 at
#: 1e-7).
VARIANT_TOL_SHARE = 0.1
#: The residual, over ``tol``, below which a variant that stalls counts as converged (a
#: coarser grid's floor lies higher: 3-7e-7 at alpha 0.9, more at L/L_c 1.5), and the
#: stall window of the variants (they start at their floor's doorstep).
VARIANT_FLOOR_FACTOR = 10.0
VARIANT_STALL_WINDOW = 50
#: Points per axis fewer of the velocity variant, at the same cut-off.
VELOCITY_STEP = 6


@dataclass(frozen=True)
class BoltzmannConfig:
    """A steady Boltzmann solve of one scene (hard disks, d = 2).

    Parameters
    ----------
    scene
        The physical set-up; its ``L`` and mass (mean density one) set the box in mean
        free paths.
    nx
        Spatial points (odd).
    nv
        Velocity points per axis; None: a spacing of ``BOLTZMANN_SPACING``.
    c_max
        Velocity cut-off in units of :math:`\\sqrt{\\theta/m}`; None: the sponge starts
        ``SPONGE_WIDTHS`` thermal speeds beyond the theory's flow amplitude (times
        ``FLOW_MARGIN``), and the cut-off is at least ``MIN_CUTOFF``.
    angles, phi_points
        Points of the operator's angular and radial rules; None: the operator's
        defaults (:class:`~.boltzmann.BoltzmannOperator`).
    dt
        Pseudo-time step of the iteration (changes the path, not the fixed point).
    tol
        Largest residual of the right-hand side, relative to the largest value of f.
    max_iter
        Iterations before giving up.
    stall_window
        Iterations over which the residual must fall by a tenth, or the solve stops
        (the residual's floor, 1e-8 to 1e-6, is the discretisation's).
    stall_tol
        A residual below which a solve that stalls counts as converged (0: none; the
        error estimate's variants take ``VARIANT_FLOOR_FACTOR`` times ``tol``).
    anderson
        Iterates mixed by Anderson acceleration (0: plain iteration).
    estimate_error
        Also solve the five variants of the module docstring, and report the sum of
        the differences as the numerical error.
    wall_budget_s
        Wall-time budget in seconds of the iteration from the start (the variants come
        on top); past it the solve stops unconverged and says so.

    Examples
    --------
    >>> from ns_granular.core.scene import Scene
    >>> c = BoltzmannConfig(Scene(0.95, 2, L_over_Lc=1.2))
    >>> c.nv, c.c_max
    (41, 10.0)
    """

    scene: Scene
    nx: int = 15
    nv: int | None = None
    c_max: float | None = None
    angles: int | None = None
    phi_points: int | None = None
    dt: float = 4.0
    tol: float = 1e-6
    max_iter: int = 2000
    stall_window: int = 200
    stall_tol: float = 0.0
    anderson: int = 16
    estimate_error: bool = True
    wall_budget_s: float = math.inf
    #: Names of the error estimate's solves, in the order of :meth:`coarser`.
    variants: ClassVar[tuple[str, ...]] = ("coarse_x", "coarse_v", "parity", "box", "quadrature")

    def __post_init__(self) -> None:
        if self.scene.dim != 2:
            msg = f"{{dim}} = {self.scene.dim}: the Boltzmann solver is built for disks (d = 2)"
            raise ParameterError(msg, "dim")
        if self.c_max is None:
            th = free_shear_state(self.scene.alpha, 2, L=self.scene.L, warn=False)
            flow = FLOW_MARGIN * math.sqrt(2) * th.omega_tilde
            reach = flow + SPONGE_WIDTHS * math.sqrt(1 + th.A) + SPONGE_MARGIN
            # the operator's cut-off is its share of the half period, c_max + h/2
            c_max = reach / CUTOFF_OVER_HALF_PERIOD - BOLTZMANN_SPACING / 2
            object.__setattr__(self, "c_max", max(MIN_CUTOFF, round(c_max, 1)))
        if self.nv is None:
            nv = math.ceil(2 * float(self.c_max) / BOLTZMANN_SPACING) + 1  # type: ignore[arg-type]
            object.__setattr__(self, "nv", nv)
        check_iteration(self)
        if self.stall_window < 1:
            msg = f"{{stall_window}} = {self.stall_window}: at least one iteration"
            raise ParameterError(msg, "stall_window")
        for name in ("angles", "phi_points"):
            value = getattr(self, name)
            if value is not None and value < 4:
                msg = f"{{{name}}} = {value}: at least 4 points (None: the operator's default)"
                raise ParameterError(msg, name)
        g = self.grid  # validates nx, nv and c_max; the operator its own parameters
        BoltzmannOperator(
            self.scene.alpha, g.nv, g.h, angles=self.angles, phi_points=self.phi_points
        )

    @property
    def grid(self) -> PhaseGrid:
        """The phase-space grid of this configuration."""
        assert self.nv is not None and self.c_max is not None  # resolved in __post_init__
        return PhaseGrid(2, self.scene.l_M, self.nx, self.nv, self.c_max)

    @property
    def operator(self) -> BoltzmannOperator:
        """The collision operator on the grid (built once per velocity grid and rules)."""
        g = self.grid
        return _operator(self.scene.alpha, g.nv, g.h, self.angles, self.phi_points)

    def coarser(self) -> tuple[BoltzmannConfig, ...]:
        """The configurations of the error estimate, in the order of ``variants``: the
        velocity grid changes twice, coarser at the same parity, and by one point (a
        point at c = 0 or not: the state moves by up to 1e-4 between neighbours in nv,
        more than the spacing's own trend)."""
        g, op = self.grid, self.operator
        nx = max(3, (self.nx * 2 // 3) | 1)
        box = round(2 * BOX_STEP / g.h)
        quadrature = {
            "angles": max(4, round(QUADRATURE_SHARE * int(op.angles))),  # type: ignore[arg-type]
            "phi_points": max(4, round(QUADRATURE_SHARE * int(op.phi_points))),  # type: ignore[arg-type]
        }
        variant = replace(
            self,
            estimate_error=False,
            tol=VARIANT_TOL_SHARE * self.tol,
            stall_tol=VARIANT_FLOOR_FACTOR * self.tol,
            stall_window=VARIANT_STALL_WINDOW,
        )
        return tuple(
            replace(variant, **fields)
            for fields in (
                {"nx": nx},
                {"nv": g.nv - VELOCITY_STEP},
                {"nv": g.nv + 1},
                {"nv": g.nv - box, "c_max": g.c_max - box * g.h / 2},
                quadrature,
            )
        )


@lru_cache(maxsize=8)
def _operator(
    alpha: float, nv: int, h: float, angles: int | None, phi_points: int | None
) -> BoltzmannOperator:
    op = BoltzmannOperator(alpha, nv, h, angles=angles, phi_points=phi_points)
    _ = op.weights  # the grid's one expensive set-up, kept with the operator
    return op


class BoltzmannIteration(PseudoTimeIteration):
    """The pseudo-time map of the module docstring on ``config``'s grid, from a first
    guess of ``beta``."""

    def __init__(self, config: BoltzmannConfig, beta: float) -> None:
        super().__init__(config.grid, config.dt, beta)
        self.operator = config.operator
        self.damping = sponge(self.operator, self.grid)

    def terms(self, f: Array) -> tuple[Array, Array]:
        """The collision operator with the sponge, and the dilation
        (:func:`~ns_granular.kinetic.boltzmann.local_terms`)."""
        return local_terms(f, self.operator, self.grid, self.damping)

    def relaxation(self, f: Array) -> Array:
        """The loss frequency's rate with the sponge's
        (:func:`~ns_granular.kinetic.boltzmann.precondition_rate`)."""
        rate = precondition_rate(f, self.operator, self.grid, self.beta, self.damping)
        return rate[None, None]


def solve_boltzmann(
    config: BoltzmannConfig, *, initial: Array | None = None, progress: bool = False
) -> KineticResult:
    """The free shear state of the Boltzmann equation for ``config``'s scene.

    Parameters
    ----------
    config
        The solve's configuration.
    initial
        A start on ``config.grid`` (None: the Shakhov model's shear state there).
    progress
        Show a progress bar of the iteration.

    Returns
    -------
    KineticResult
        The state, its observables and their numerical errors (``<key>_error``): the
        error against the Boltzmann equation of hard disks.  The cooling ratio is over
        Appendix A's :math:`\\zeta^*`, as the DSMC's.
    """
    t0 = time.perf_counter()
    zeta = float(zeta_star(config.scene.alpha, 2))
    try:
        check_start(initial, config.grid)
        beta = -2 * zeta
        if initial is None:
            initial, beta = shakhov_start(config)
        it = BoltzmannIteration(config, beta)
        damped = it.damping > 0
        desc = "boltzmann" if progress else None
        f, beta, residual, steps, stop = iterate(
            config, it, initial, plain=damped, progress=desc,
            stall_window=config.stall_window, stall_tol=config.stall_tol,
        )  # fmt: skip
    except KeyboardInterrupt:
        msg = "Boltzmann solve interrupted; nothing was kept"
        raise RunInterrupted(msg, checkpoint=None, tau=math.nan) from None
    coarse: list[KineticResult] = []
    if (
        stop == "converged"
        and config.estimate_error
        and shear_values(f, config.grid, beta, zeta)["state"] == "shear"
    ):
        for name, c in zip(config.variants, config.coarser(), strict=True):
            logger.info("error estimate: the %s solve", name)
            start = start_from(f, config.grid, c.grid)
            coarse.append(solve_boltzmann(c, initial=start, progress=progress))
    return steady_result(config, f, beta, residual, steps, stop, zeta, coarse, t0)


def shakhov_start(config: BoltzmannConfig) -> tuple[Array, float]:
    """The Shakhov model's shear state on the solve's grid, and its beta."""
    shakhov = KineticConfig(
        config.scene,
        nx=config.nx,
        nv=config.nv,
        c_max=config.c_max,
        tol=START_TOL,
        estimate_error=False,
    )
    start = solve_kinetic(shakhov)
    if start.f is None or not math.isfinite(start.beta):
        msg = f"the Shakhov start did not converge: {start.message}"
        raise RuntimeError(msg)
    logger.info("Shakhov start: %s", start.message)
    return start.f, start.beta
