"""Time integration of the rescaled granular Navier-Stokes equations to a steady state.

Scaled units throughout (see :mod:`ns_granular.pde`): time ``s``, lengths ``l``.  The
box is given as ``L/L_c`` and converted with the critical size of the chosen
coefficient set.  :func:`evolve` runs one :class:`EvolveConfig` and returns an
:class:`EvolveResult` whose ``dataset`` holds the observables as time series over ``s``
(with ``tau_approx = (2+d) s / 2``, exact only in the HCS) and field snapshots.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray
from pde import FieldCollection
from pde.fields.base import FieldBase
from pde.solvers import (
    Controller,
    EulerSolver,
    ImplicitSolver,
    RungeKuttaSolver,
    ScipySolver,
    SolverBase,
)
from pde.trackers import ProgressTracker
from pde.trackers.base import TrackerBase

from ns_granular._validate import check_alpha, check_dim, check_positive
from ns_granular.initial import hcs_with_noise
from ns_granular.io import metadata
from ns_granular.observables import ShearObservables, shear_observables
from ns_granular.pde import (
    FIELD_NAMES,
    GranularNavierStokes,
    GranularNS1D,
    GranularNS2D,
    make_grid,
)
from ns_granular.theory import (
    FreeShearTheory,
    critical_length_for,
    free_shear_state,
    longitudinal_critical_length_for,
)
from ns_granular.trackers import (
    BudgetTracker,
    ConservationTracker,
    GuardTracker,
    SimulationBlowUp,
    SteadyStateTracker,
)
from ns_granular.transport import transport_coefficients
from ns_granular.units import l_per_lambda, tau_from_s

__all__ = [
    "MODELS",
    "SOLVERS",
    "EvolveConfig",
    "EvolveResult",
    "evolve",
    "make_model",
    "stable_time_step",
]

logger = logging.getLogger(__name__)

#: PDE models by name.
MODELS: dict[str, type[GranularNavierStokes]] = {"1d": GranularNS1D, "2d": GranularNS2D}


@dataclass(frozen=True)
class SolverSpec:
    """A py-pde solver with its options; ``stability`` is the explicit scheme's real-axis
    stability bound (``None`` for schemes that pick or do not need a step)."""

    factory: Callable[[GranularNavierStokes], SolverBase]
    stability: float | None
    adaptive: bool


#: Time integrators by name.  ``stability`` bounds ``dt * |lambda|`` on the negative
#: real axis (2 for Euler, 2.785 for classical RK4).  The steady state is a fixed point
#: of the spatial discretisation, independent of the integrator, so the cheapest stable
#: scheme (forward Euler, one evaluation per step) is the default; see
#: ``benchmarks/pde_solvers.py``.  Use ``rk4`` for accurate transients.
SOLVERS: dict[str, SolverSpec] = {
    "rk4": SolverSpec(lambda eq: RungeKuttaSolver(eq, backend="numba"), 2.785, False),
    "rk45-adaptive": SolverSpec(
        lambda eq: RungeKuttaSolver(eq, backend="numba", adaptive=True, tolerance=1e-6),
        None,
        True,
    ),
    "euler": SolverSpec(lambda eq: EulerSolver(eq, backend="numba"), 2.0, False),
    "euler-adaptive": SolverSpec(
        lambda eq: EulerSolver(eq, backend="numba", adaptive=True, tolerance=1e-5),
        None,
        True,
    ),
    "implicit": SolverSpec(lambda eq: ImplicitSolver(eq, backend="numba"), None, False),
    "scipy-bdf": SolverSpec(
        lambda eq: ScipySolver(eq, backend="numba", method="BDF", rtol=1e-8, atol=1e-10),
        None,
        True,
    ),
}

#: Fraction of the explicit stability limit used when no time step is given.
DT_SAFETY = 0.7
#: Time step (s) for the implicit solver when none is given.
IMPLICIT_DT = 0.05
#: Number of progress-bar updates over s_max.
PROGRESS_UPDATES = 200


def _lookup(registry: dict[str, Any], name: str, kind: str) -> Any:
    try:
        return registry[name]
    except KeyError:
        msg = f"unknown {kind} {name!r}; registered: {sorted(registry)}"
        raise ValueError(msg) from None


@dataclass(frozen=True)
class EvolveConfig:
    """One time integration.

    Attributes
    ----------
    alpha, dim, L_over_Lc
        Physical parameters: restitution coefficient, dimension, box over critical size.
    model
        ``"1d"`` or ``"2d"`` (see :data:`MODELS`).
    grid
        Cells per side.
    noise
        Rms amplitude of the seeded initial noise around the HCS.
    seed
        Seed of the initial noise.
    s_max
        Largest scaled time to integrate to.
    solver
        Name in :data:`SOLVERS`.
    dt
        Time step (s units); ``None`` picks :data:`DT_SAFETY` of the stability limit.
    steady_tol
        Max-norm of the evolution rate at which the run counts as steady.
    sample_interval
        Interval in s between recorded observables (and steady-state checks).
    snapshots
        Number of field snapshots to keep, spread over the run by ``snapshot_interval``.
    snapshot_interval
        Interval in s between field snapshots.
    wall_budget_s
        Wall-time budget in seconds after which the run stops.
    max_steps
        Step budget of fixed-step solvers: the run ends at ``min(s_max, max_steps dt)``
        (adaptive solvers are bounded by the wall-time budget and py-pde's ``dt_min``).
    coefficients
        Transport-coefficient set, ``"granular"`` or ``"elastic"``.
    """

    alpha: float
    dim: int
    L_over_Lc: float
    model: str = "1d"
    grid: int = 64
    noise: float = 1e-3
    seed: int = 0
    s_max: float = 5000.0
    solver: str = "euler"
    dt: float | None = None
    steady_tol: float = 1e-9
    sample_interval: float = 10.0
    snapshot_interval: float = 250.0
    wall_budget_s: float = 600.0
    max_steps: int = 10_000_000
    coefficients: str = "granular"

    def __post_init__(self) -> None:
        check_alpha(self.alpha)
        check_dim(self.dim)
        check_positive(self.L_over_Lc, "L_over_Lc")
        _lookup(MODELS, self.model, "model")
        _lookup(SOLVERS, self.solver, "solver")
        if self.model == "2d" and self.dim != 2:
            msg = f"the 2d model is for hard disks: dim must be 2, got {self.dim}"
            raise ValueError(msg)
        for name in (
            "s_max",
            "steady_tol",
            "sample_interval",
            "snapshot_interval",
            "wall_budget_s",
            "max_steps",
        ):
            check_positive(getattr(self, name), name)
        if self.dt is not None:
            check_positive(self.dt, "dt")
        if self.noise < 0:
            msg = f"noise must be >= 0, got {self.noise}"
            raise ValueError(msg)

    @property
    def L(self) -> float:
        """Box side in mean free paths."""
        coeff = transport_coefficients(self.alpha, self.dim, model=self.coefficients)
        return self.L_over_Lc * critical_length_for(coeff)

    @property
    def l_M(self) -> float:
        """Box side in scaled units."""
        return self.L * l_per_lambda(self.dim)


def make_model(config: EvolveConfig) -> GranularNavierStokes:
    """The PDE object for a configuration."""
    cls = _lookup(MODELS, config.model, "model")
    return cls(config.alpha, config.dim, coefficients=config.coefficients)


def stable_time_step(eq: GranularNavierStokes, state: FieldCollection, solver: str) -> float:
    """Estimate of the largest stable step of an explicit scheme at ``state``.

    The fastest modes are the grid-scale diffusive ones, with rate
    :math:`4 D \\sum_i h_i^{-2}` for the largest diffusivity D (heat conduction
    :math:`c\\kappa^*\\sqrt T/n`, viscosity, or the pressure smoothing
    :math:`\\tau_p T`), and sound plus advection at the grid
    scale, with rate :math:`(c_s + |u|)\\sum_i h_i^{-1}`.
    """
    spec = _lookup(SOLVERS, solver, "solver")
    bound = spec.stability if spec.stability is not None else 2.785
    c = eq.coefficients
    d = eq.dim
    n, ux, uy, T = state.data
    h = np.asarray(state.grid.discretization, dtype=float)
    heat = (d + 2) / (2 * (d - 1))
    diff = max(
        max(heat * c.kappa_star, c.eta_star) * float(np.max(np.sqrt(T) / n)),
        eq.pressure_smoothing * float(np.max(T)),
    )
    lam_diff = 4 * diff * float(np.sum(1 / h**2))
    speed = float(np.max(np.sqrt((d + 2) / d * T) + np.sqrt(ux**2 + uy**2)))
    lam_adv = speed * float(np.sum(1 / h))
    return bound / math.hypot(lam_diff, lam_adv)


def _observe(
    data: NDArray[Any], config: EvolveConfig, beta: float, zeta_star: float
) -> ShearObservables:
    n, ux, uy, T = data
    return shear_observables(n, ux, uy, T, config.l_M, config.dim, beta=beta, zeta_star=zeta_star)


class ObservableRecorder(TrackerBase):
    """Record the shear observables, conservation data and field snapshots."""

    name = "observables"

    def __init__(
        self,
        config: EvolveConfig,
        beta: Callable[[NDArray[Any]], float],
        zeta_star: float,
        interrupts: float,
    ):
        super().__init__(interrupts=interrupts)
        self.config = config
        self.beta = beta
        self.zeta_star = zeta_star
        self.rows: list[dict[str, Any]] = []
        self.snap_times: list[float] = []
        self.snaps: list[NDArray[Any]] = []
        self._next_snap = 0.0

    def handle(self, field: FieldBase, t: float) -> None:
        data = field.data
        beta = float(self.beta(data))
        obs = _observe(data, self.config, beta, self.zeta_star)
        n, ux, uy, T = data
        self.rows.append(
            {
                "s": t,
                **obs.as_dict(),
                "beta": beta,
                "mass": float(n.mean()),
                "momentum_x": float((n * ux).mean()),
                "momentum_y": float((n * uy).mean()),
                "mean_nT": float((n * T).mean()),
            }
        )
        if t >= self._next_snap - 1e-9:
            self.snap_times.append(t)
            self.snaps.append(np.array(data, copy=True))
            self._next_snap = t + self.config.snapshot_interval


@dataclass
class EvolveResult:
    """Outcome of :func:`evolve`, with diagnostics (like scipy's ``OdeResult``).

    Attributes
    ----------
    config
        The run configuration.
    state
        Final fields.
    observables
        Observables of the final state.
    theory
        Small-amplitude predictions, ``None`` below threshold.
    dataset
        Time series and snapshots, with attrs for every parameter.
    converged
        Whether the steady-state criterion was met.
    stop_reason
        Why the run ended.
    s_final, steps, wall_s, residual
        Final scaled time, solver steps, wall time of the integration (compilation of
        the right-hand side excluded, see ``compile_s``), final max-norm residual.
    """

    config: EvolveConfig
    state: FieldCollection
    observables: ShearObservables
    theory: FreeShearTheory | None
    dataset: xr.Dataset
    converged: bool
    stop_reason: str
    s_final: float
    steps: int
    wall_s: float
    compile_s: float
    residual: float
    beta: float
    extra: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """Flat dictionary of the main numbers (the CLI's JSON)."""
        o = self.observables
        return {
            "A_n": o.A_n,
            "A_T": o.A_T,
            "omega_tilde": o.omega_tilde,
            "cooling_ratio": o.cooling_ratio,
            "energy_ratio": o.energy_ratio,
            "state": o.state,
            "direction": o.direction,
            "converged": self.converged,
            "stop_reason": self.stop_reason,
            "residual": self.residual,
            "s_final": self.s_final,
            "steps": self.steps,
            "wall_s": self.wall_s,
            "compile_s": self.compile_s,
        }


def _clustering_ratio(config: EvolveConfig) -> float | None:
    """L_c of the clustering instability over the shear L_c, or None if none exists."""
    coeff = transport_coefficients(config.alpha, config.dim, model=config.coefficients)
    long = longitudinal_critical_length_for(coeff)
    return None if long is None else long / critical_length_for(coeff)


def _theory_or_none(config: EvolveConfig) -> FreeShearTheory | None:
    try:
        return free_shear_state(
            config.alpha, config.dim, L_over_Lc=config.L_over_Lc, model=config.coefficients
        )
    except ValueError:
        return None


def _build_dataset(
    config: EvolveConfig,
    rec: ObservableRecorder,
    state: FieldCollection,
    attrs: dict[str, Any],
) -> xr.Dataset:
    rows = rec.rows
    s = np.array([r["s"] for r in rows])
    data_vars: dict[str, Any] = {}
    for key in rows[0]:
        if key == "s":
            continue
        data_vars[key] = ("s", np.array([r[key] for r in rows]))
    coords: dict[str, Any] = {"s": s, "tau_approx": ("s", np.asarray(tau_from_s(s, config.dim)))}
    axes = ["x"] if state.grid.dim == 1 else ["x", "y"]
    for ax, c in zip(axes, state.grid.axes_coords, strict=True):
        coords[ax] = c
    coords["field"] = list(FIELD_NAMES)
    coords["snapshot_s"] = np.array(rec.snap_times)
    data_vars["snapshots"] = (("snapshot_s", "field", *axes), np.array(rec.snaps))
    data_vars["final"] = (("field", *axes), np.array(state.data))
    ds = xr.Dataset(data_vars, coords=coords, attrs=attrs)
    ds["s"].attrs.update(long_name="scaled time s (eq. 3.2)")
    ds["tau_approx"].attrs.update(
        long_name="collisions per particle, approximate: (2+d) s / 2, exact only in the HCS"
    )
    for ax in axes:
        ds[ax].attrs.update(units="scaled length l (eq. 3.1)")
    return ds


def evolve(
    config: EvolveConfig,
    *,
    initial_state: FieldCollection | None = None,
    progress: bool = False,
) -> EvolveResult:
    """Integrate from HCS + noise (or ``initial_state``) until steady or out of budget.

    Raises
    ------
    ValueError
        For an invalid configuration or a ``dt`` above the explicit stability limit.
    ns_granular.trackers.SimulationBlowUp
        If the fields become NaN or non-positive.
    """
    eq = make_model(config)
    grid = make_grid(config.l_M, config.grid, eq.grid_dim)
    state = (
        hcs_with_noise(grid, config.noise, config.seed)
        if initial_state is None
        else initial_state.copy()
    )
    eq.check_state(state)
    if state.grid.shape != grid.shape or not np.allclose(state.grid.axes_bounds, grid.axes_bounds):
        msg = f"initial_state grid {state.grid!r} does not match the configuration's {grid!r}"
        raise ValueError(msg)
    spec: SolverSpec = _lookup(SOLVERS, config.solver, "solver")
    dt_limit = stable_time_step(eq, state, config.solver)
    if spec.stability is not None and config.dt is not None and config.dt > dt_limit:
        msg = (
            f"dt = {config.dt:g} exceeds the {config.solver} stability limit "
            f"{dt_limit:.4g} (s units) for grid = {config.grid}; use dt <= "
            f"{DT_SAFETY * dt_limit:.4g} or leave dt unset"
        )
        raise ValueError(msg)
    default_dt = IMPLICIT_DT if config.solver == "implicit" else DT_SAFETY * dt_limit
    dt = config.dt if config.dt is not None else default_dt

    t0 = time.perf_counter()
    rhs, beta_fn = eq.make_compiled(state)
    rhs(state.data, 0.0)
    beta_fn(state.data)
    compile_s = time.perf_counter() - t0

    interval = config.sample_interval
    steady = SteadyStateTracker(rhs, config.steady_tol, interrupts=interval)
    guard = GuardTracker(grid.cell_coords, interrupts=interval)
    conservation = ConservationTracker(interrupts=interval)
    budget = BudgetTracker(config.wall_budget_s, interrupts=interval)
    recorder = ObservableRecorder(config, beta_fn, eq.coefficients.zeta_star, interval)
    trackers: list[TrackerBase] = [guard, recorder, conservation, steady, budget]
    if progress:
        trackers.append(ProgressTracker(interrupts=config.s_max / PROGRESS_UPDATES))

    solver = spec.factory(eq)
    s_end = config.s_max
    if not spec.adaptive:
        s_end = min(config.s_max, config.max_steps * dt)
    controller = Controller(solver, t_range=s_end, tracker=trackers)
    clustering = _clustering_ratio(config)
    if clustering is not None and config.L_over_Lc > clustering:
        logger.warning(
            "L/L_c = %.4g exceeds the clustering threshold %.4g: the density mode is "
            "linearly unstable and the free shear state is not expected",
            config.L_over_Lc,
            clustering,
        )
    t1 = time.perf_counter()
    try:
        final = controller.run(state, dt=dt)
    except SimulationBlowUp as err:
        if clustering is not None and config.L_over_Lc > clustering:
            msg = (
                f"{err} Note: L/L_c = {config.L_over_Lc:.4g} exceeds the clustering "
                f"threshold L_c,long/L_c = {clustering:.4g} (alpha = {config.alpha}), where "
                f"the Navier-Stokes density field collapses; choose L/L_c < {clustering:.4g}"
            )
            raise SimulationBlowUp(msg) from err
        raise
    wall_s = time.perf_counter() - t1
    assert final is not None
    info = controller.info
    s_final = float(info.get("t_final", recorder.rows[-1]["s"]))
    steps = int(solver.info.get("steps", 0))
    if steady.reached_at is not None:
        stop_reason = "steady"
    elif budget.exhausted:
        stop_reason = "wall_budget"
    elif s_end < config.s_max:
        stop_reason = "step_budget"
    else:
        stop_reason = "s_max"
    residual = float(np.max(np.abs(rhs(final.data, 0.0))))
    beta = float(beta_fn(final.data))
    obs = _observe(final.data, config, beta, eq.coefficients.zeta_star)
    theory = _theory_or_none(config)
    attrs = metadata(
        config,
        L=config.L,
        l_M=config.l_M,
        dt=dt,
        stop_reason=stop_reason,
        converged=stop_reason == "steady",
        steps=steps,
        mass_drift=conservation.mass_drift(),
    )
    ds = _build_dataset(config, recorder, final, attrs)
    if stop_reason != "steady":
        logger.warning(
            "run stopped before the steady state (%s) at s = %.6g, residual %.3g",
            stop_reason,
            s_final,
            residual,
        )
    return EvolveResult(
        config=config,
        state=final,
        observables=obs,
        theory=theory,
        dataset=ds,
        converged=stop_reason == "steady",
        stop_reason=stop_reason,
        s_final=s_final,
        steps=steps,
        wall_s=wall_s,
        compile_s=compile_s,
        residual=residual,
        beta=beta,
        extra={"dt": dt, "mass_drift": conservation.mass_drift()},
    )
