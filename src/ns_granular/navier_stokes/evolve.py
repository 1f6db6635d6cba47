"""Time integration of the rescaled granular Navier-Stokes equations to a steady state.

Scaled units throughout (see :mod:`ns_granular.navier_stokes.pde`): time ``s``, lengths ``l``.  The
physical set-up is a :class:`~ns_granular.core.scene.Scene` (gas, box, initial condition);
:func:`evolve` runs one :class:`EvolveConfig` and returns an
:class:`EvolveResult` whose ``dataset`` holds the observables as time series over ``s``
(with ``tau_approx = (2+d) s / 2``, exact only in the HCS) and field snapshots.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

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
from pde.trackers.base import TrackerBase

from ns_granular.core.io import annotate, metadata
from ns_granular.core.names import SOLVER_NAMES
from ns_granular.core.observables import ShearObservables, shear_observables
from ns_granular.core.registry import lookup, registry
from ns_granular.core.results import ERROR_KEYS, RunResult
from ns_granular.core.scene import Scene, SceneBacked
from ns_granular.core.status import STATUS_INTERRUPTED, STATUS_STOPPED, STATUS_SUCCESS
from ns_granular.core.theory import FreeShearTheory
from ns_granular.core.units import tau_from_s
from ns_granular.core.validate import ParameterError, check_integer, check_memory, check_positive
from ns_granular.navier_stokes.closures import get_rheology
from ns_granular.navier_stokes.initial import initial_state
from ns_granular.navier_stokes.pde import GEOMETRIES, GranularNavierStokes, make_grid
from ns_granular.navier_stokes.problem import SteadyProblem
from ns_granular.navier_stokes.schemes import DEFAULT_SCHEME, get_scheme
from ns_granular.navier_stokes.shear_state import report_shear_state, solver_profile
from ns_granular.navier_stokes.stepping import KernelSolver, euler_steps, rk4_steps
from ns_granular.navier_stokes.trackers import (
    BudgetTracker,
    ConservationTracker,
    GuardTracker,
    ResidualTracker,
    SimulationBlowUp,
)

__all__ = [
    "MIN_SAMPLES",
    "SAMPLES_PER_EFOLD",
    "SAMPLE_INTERVAL",
    "SOLVERS",
    "S_MAX",
    "EvolveConfig",
    "EvolveResult",
    "euler_disc_limit",
    "evolve",
    "make_model",
    "stable_time_step",
]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SolverSpec:
    r"""A py-pde solver with its options; ``stability`` is the explicit scheme's real-axis
    stability bound (``None`` for schemes that pick or do not need a step); ``disc``:
    its stability region is the disc :math:`|1 + z| \le 1` (forward Euler), which holds
    no part of the imaginary axis, so that weakly damped sound limits the step too."""

    factory: Callable[[GranularNavierStokes], SolverBase]
    stability: float | None
    adaptive: bool
    disc: bool = False


#: Time integrators by name.  ``stability`` bounds ``dt * |lambda|`` on the negative
#: real axis (2 for Euler, 2.785 for classical RK4).  The steady state is a fixed point
#: of the spatial discretisation, independent of the integrator, so the cheapest stable
#: scheme (forward Euler, one evaluation per step) is the default; see
#: ``benchmarks/pde_solvers.py``.  Use ``rk4`` for accurate transients.
SOLVERS: dict[str, SolverSpec] = registry(
    "solver",
    SOLVER_NAMES,
    {
        "rk4": SolverSpec(lambda eq: KernelSolver(eq, rk4_steps), 2.785, False),
        "rk45-adaptive": SolverSpec(
            lambda eq: RungeKuttaSolver(eq, backend="numba", adaptive=True, tolerance=1e-6),
            None,
            True,
        ),
        "euler": SolverSpec(lambda eq: KernelSolver(eq, euler_steps), 2.0, False, disc=True),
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
    },
)

#: Default end of a time integration in scaled time s (``EvolveConfig.s_max``).
S_MAX = 5000.0
#: Default interval (s) between recorded observables and steady-state checks ...
SAMPLE_INTERVAL = 10.0
#: ... or this many samples per e-folding time of the shear mode's linear rate where
#: that is longer (near threshold and near alpha = 1, where the runs are long and a
#: fixed interval would record thousands of near-equal samples) ...
SAMPLES_PER_EFOLD = 20
#: ... but never fewer than this many samples up to s_max.
MIN_SAMPLES = 100
#: Fraction of the explicit stability limit used when no time step is given.
DT_SAFETY = 0.7
#: Time step (s) for the implicit solver when none is given.
IMPLICIT_DT = 0.05
#: Bytes of the four fields at one grid point, and the number of such arrays a run
#: holds at once (state, stepper and kernel temporaries, snapshots): a memory estimate.
FIELD_BYTES = 4 * 8
WORK_ARRAYS = 64


@dataclass(frozen=True)
class EvolveConfig(SceneBacked):
    """One time integration of a :class:`~ns_granular.core.scene.Scene`.

    Attributes
    ----------
    scene
        Gas, box (``L_over_Lc``) and initial condition (HCS + seeded noise by default).
    geometry
        ``"1d"`` (profiles along x) or ``"2d"`` (square box, disks), see
        :data:`ns_granular.navier_stokes.pde.GEOMETRIES`.
    scheme
        Spatial discretisation, a name in :data:`ns_granular.navier_stokes.schemes.SCHEMES`.
    grid
        Points per side; ``None`` takes the scheme's default.
    s_max
        Largest scaled time to integrate to.
    solver
        Name in ``SOLVERS``.
    dt
        Time step (s units); ``None`` picks ``DT_SAFETY`` of the stability limit.
    steady_tol
        Max-norm of the evolution rate at which the run counts as steady.
    sample_interval
        Interval in s between recorded observables (and steady-state checks); ``None``
        takes ``SAMPLE_INTERVAL``, or ``SAMPLES_PER_EFOLD`` samples per
        e-folding time of the shear mode where that is longer, at least
        ``MIN_SAMPLES`` up to ``s_max``.
    snapshot_interval
        Interval in s between field snapshots.
    wall_budget_s
        Wall-time budget in seconds after which the run stops.
    max_steps
        Step budget of fixed-step solvers: the run ends at ``min(s_max, max_steps dt)``
        (adaptive solvers are bounded by the wall-time budget and py-pde's ``dt_min``).
    error_estimate
        Estimate the discretisation error of a converged shear state (two Newton
        solves of the 1D problem, milliseconds).
    rheology
        Normal-stress closure (:data:`ns_granular.navier_stokes.closures.RHEOLOGIES`), evaluated to
        first order on the converged Navier-Stokes state (1D only): the integration
        itself is Navier-Stokes, which keeps it well-posed.

    Examples
    --------
    >>> from ns_granular import EvolveConfig, Scene
    >>> cfg = EvolveConfig(Scene(0.95, 2, L_over_Lc=1.2))
    >>> cfg.geometry, cfg.scheme, cfg.grid
    ('1d', 'spectral', 21)
    """

    #: the run starts from the scene's initial condition (recorded in its metadata)
    starts_from_scene_initial: ClassVar[bool] = True

    scene: Scene
    _: dataclasses.KW_ONLY
    geometry: str = "1d"
    scheme: str = DEFAULT_SCHEME
    grid: int | None = None
    s_max: float = S_MAX
    solver: str = "euler"
    dt: float | None = None
    steady_tol: float = 1e-9
    sample_interval: float | None = None
    snapshot_interval: float = 250.0
    wall_budget_s: float = 600.0
    max_steps: int = 10_000_000
    error_estimate: bool = True
    rheology: str = "newtonian"

    def __post_init__(self) -> None:
        if not isinstance(self.scene, Scene):
            msg = f"EvolveConfig needs a Scene, got {self.scene!r}"
            raise ValueError(msg)
        if not get_rheology(self.rheology).newtonian and self.geometry != "1d":
            raise ParameterError(
                f"{{rheology}} {self.rheology} is a closure of the one-dimensional shear "
                f"state: use {{geometry}} 1d",
                "rheology",
                "geometry",
            )
        self.scene.ratio()  # a box with a defined L/L_c
        lookup(GEOMETRIES, self.geometry, "geometry")
        lookup(SOLVERS, self.solver, "solver")
        scheme = get_scheme(self.scheme)
        if self.geometry == "2d" and self.scene.dim != 2:
            msg = f"the 2d geometry is for hard disks: dim must be 2, got {self.scene.dim}"
            raise ValueError(msg)
        grid = scheme.default_grid if self.grid is None else self.grid
        object.__setattr__(self, "grid", scheme.check_points(grid))
        check_positive(self.s_max, "s_max")
        if self.sample_interval is None:
            object.__setattr__(self, "sample_interval", self._default_sample_interval())
        for name in (
            "steady_tol",
            "sample_interval",
            "snapshot_interval",
            "wall_budget_s",
        ):
            check_positive(getattr(self, name), name)
        check_integer(self.max_steps, "max_steps", minimum=1)
        cells = self.points ** (2 if self.geometry == "2d" else 1)
        check_memory(
            cells * FIELD_BYTES * WORK_ARRAYS,
            f"a grid of {self.points} per side",
            "reduce {grid}",
            "grid",
        )
        if self.dt is not None:
            check_positive(self.dt, "dt")

    def _default_sample_interval(self) -> float:
        rate = abs(self.scene.shear_rate)
        per_efold = 1 / (SAMPLES_PER_EFOLD * rate) if rate > 0 else math.inf
        longest = max(SAMPLE_INTERVAL, self.s_max / MIN_SAMPLES)
        return min(max(SAMPLE_INTERVAL, per_efold), longest)

    @property
    def L_over_Lc(self) -> float:
        return self.scene.ratio()

    @property
    def l_M(self) -> float:
        """Box side in scaled units."""
        return self.scene.l_M

    @property
    def interval(self) -> float:
        """Interval in s between samples (the resolved ``sample_interval``)."""
        assert self.sample_interval is not None
        return self.sample_interval

    @property
    def points(self) -> int:
        """Points per side (the resolved ``grid``)."""
        assert self.grid is not None
        return self.grid


def make_model(config: EvolveConfig) -> GranularNavierStokes:
    """The PDE object for a configuration."""
    cls = lookup(GEOMETRIES, config.geometry, "geometry")
    return cls(
        config.scene.alpha,
        config.scene.dim,
        coefficients=config.scene.coefficients,
        scheme=config.scheme,
    )


def stable_time_step(
    eq: GranularNavierStokes, state: FieldCollection, solver: str, *, flow: float = 0.0
) -> float:
    """Estimate of the largest stable step of an explicit scheme at ``state``.

    The fastest modes are the grid-scale diffusive ones, with rate
    :math:`4 D \\sum_i h_i^{-2}` for the largest diffusivity D (heat conduction
    :math:`c\\kappa^*\\sqrt T/n`, viscosity, or the pressure smoothing
    :math:`\\tau_p T`), and sound plus advection at the grid
    scale, with rate :math:`(c_s + |u|)\\sum_i h_i^{-1}`.  ``flow`` is the largest flow
    speed expected during the run (thermal-velocity units), when it exceeds the state's.
    """
    spec = lookup(SOLVERS, solver, "solver")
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
    lam_diff = diff * sum(eq.scheme.diffusion_eigenvalue(float(hi)) for hi in h)
    u = max(float(np.max(np.sqrt(ux**2 + uy**2))), flow)
    speed = float(np.max(np.sqrt((d + 2) / d * T))) + u
    lam_adv = speed * sum(eq.scheme.advection_eigenvalue(float(hi)) for hi in h)
    limit = bound / math.hypot(lam_diff, lam_adv)
    if spec.disc:
        limit = min(limit, euler_disc_limit(eq, state, flow=u))
    return limit


def euler_disc_limit(
    eq: GranularNavierStokes, state: FieldCollection, *, flow: float = 0.0
) -> float:
    r"""Largest stable forward-Euler step for the linear modes about the homogeneous state.

    Forward Euler is stable for a mode of rate :math:`\lambda = -a + ib` (``a > 0``)
    only if :math:`|1 + \Delta s\,\lambda| \le 1`, that is
    :math:`\Delta s \le 2a/(a^2 + b^2)`.  For sound, :math:`a = \Gamma k^2` and
    :math:`b \approx c_s k`, which gives :math:`2\Gamma/c_s^2` at small ``k`` whatever
    the grid: on coarse grids of large boxes (alpha near 1) this, not the grid-scale
    diffusion, sets the step.  The rates are the eigenvalues of
    :func:`~ns_granular.core.theory.longitudinal_matrix` at every wave vector of the grid
    (with the scheme's symbols of the first and second derivatives), and of the
    transverse mode; growing modes (the physical instabilities) are left out.  The state's
    temperature range scales the sound speed and the diffusivities, and a flow of speed
    ``flow`` along an axis Doppler-shifts each rate by :math:`\\pm i\\,u\\cdot k`.
    """
    from ns_granular.core.theory import longitudinal_matrix

    c = eq.coefficients
    n, _, _, T = state.data
    grid = state.grid
    # the symbols of -i d/dx and -d^2/dx^2 of the scheme, per axis
    ka, kd2 = [], []
    for size, h in zip(grid.shape, grid.discretization, strict=True):
        k = 2 * np.pi * np.fft.rfftfreq(size, d=float(h))[1:]
        if eq.scheme.order == 2:
            ka.append(np.sin(k * h) / h)
            kd2.append(4 * np.sin(k * h / 2) ** 2 / h**2)
        else:
            ka.append(k)
            kd2.append(k**2)
    # along the axes and, in 2D, the diagonal pairs (the isotropic operator depends on
    # |k|); the flow is along an axis (the shear flow), so it shifts a diagonal wave by
    # |u| |k| / sqrt 2 and a wave along its own axis by |u| |k|
    pairs = [(a, d, 1.0) for a, d in zip(ka, kd2, strict=True)]
    if len(ka) == 2:
        m = min(ka[0].size, ka[1].size)
        pairs.append((np.hypot(ka[0][:m], ka[1][:m]), kd2[0][:m] + kd2[1][:m], 0.5**0.5))
    hot = float(np.max(T))
    diffusive = float(np.max(np.sqrt(T) / n))
    best = math.inf
    for k_adv, k_diff, along in pairs:
        for k, k2 in zip(k_adv, k_diff, strict=True):
            rates = np.linalg.eigvals(longitudinal_matrix(k * math.sqrt(hot), c, k2=k2 * diffusive))
            rates = np.append(rates, c.zeta_star - c.eta_star * k2 * diffusive / 2)
            damped = rates[rates.real < 0]
            if damped.size:
                shifted = np.abs(damped.imag) + flow * along * k
                limit = -2 * damped.real / (damped.real**2 + shifted**2)
                best = min(best, float(np.min(limit)))
    return best


def _observe(
    data: NDArray[Any], config: EvolveConfig, beta: float, zeta_star: float
) -> ShearObservables:
    n, ux, uy, T = data
    return shear_observables(n, ux, uy, T, config.l_M, config.dim, beta=beta, zeta_star=zeta_star)


class ObservableRecorder(TrackerBase):
    """Record the shear observables, conservation data and field snapshots."""

    name = "ns_granular_observables"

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


@dataclass(kw_only=True)
class EvolveResult(RunResult):
    """Outcome of :func:`evolve` (the common :class:`~ns_granular.core.results.RunResult`).

    Attributes
    ----------
    state
        Final fields.
    observables
        Observables of the final state.
    theory
        Small-amplitude predictions, ``None`` below threshold.
    beta
        :math:`d\\ln\\theta/ds` of the final state.

    The steady-state criterion was met when ``status == 0`` (:attr:`success`); why the
    run ended is :attr:`stop_reason`; the work done is in ``cost``.
    """

    state: FieldCollection
    observables: ShearObservables
    theory: FreeShearTheory | None
    beta: float

    @property
    def stop_reason(self) -> str:
        """Why the run ended: ``steady``, ``s_max``, ``step_budget``, ``wall_budget`` or
        ``interrupted`` (Ctrl-C: the state reached so far is kept)."""
        return str(self.extra["stop_reason"])

    @property
    def residual(self) -> float:
        """Max-norm residual of the final state."""
        return float(self.extra["residual"])

    @property
    def s_final(self) -> float:
        """Final scaled time."""
        return float(self.cost["s_final"])

    @property
    def steps(self) -> int:
        """Solver steps."""
        return int(self.cost["steps"])

    @property
    def compile_s(self) -> float:
        """Compilation time before the run (the scheme kernel's and the fixed-step
        stepper's, not in ``wall_s``; py-pde's own solvers compile within ``wall_s``)."""
        return float(self.cost["compile_s"])


def _expected_flow(config: EvolveConfig) -> float:
    """Largest flow speed (thermal-velocity units) of the shear state a 2D run may reach.

    In 1D the shear flow u_y(x) is across the only axis and advects nothing, but in 2D
    it carries every wave along y: its Doppler shift can push a forward-Euler step
    chosen at the quiet initial state out of the stability disc once the flow is up.
    The paper's amplitude, :math:`\\sqrt 2\\,\\tilde\\omega`, estimates it (0 where there
    is none).
    """
    if config.geometry == "1d":
        return 0.0
    theory = config.scene.shear_theory  # None without a box, at or below L_c
    return 0.0 if theory is None else math.sqrt(2.0) * float(theory.omega_tilde)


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
    coords["field"] = list(GranularNavierStokes.field_names)
    coords["snapshot_s"] = np.array(rec.snap_times)
    data_vars["snapshots"] = (("snapshot_s", "field", *axes), np.array(rec.snaps))
    data_vars["final"] = (("field", *axes), np.array(state.data))
    ds = xr.Dataset(data_vars, coords=coords, attrs=attrs)
    annotate(ds)  # CF units and long_name of every variable
    return ds


def _initial_state(config: EvolveConfig, eq: GranularNavierStokes) -> FieldCollection:
    """The scene's initial fields on the configuration's grid, checked."""
    grid = make_grid(config.scene.l_M, config.points, eq.grid_dim)
    state = initial_state(config.scene.initial, grid, config.scene)
    eq.check_state(state)
    if state.grid.shape != grid.shape or not np.allclose(state.grid.axes_bounds, grid.axes_bounds):
        msg = f"initial_state grid {state.grid!r} does not match the configuration's {grid!r}"
        raise ValueError(msg)
    return state


def _time_step(
    config: EvolveConfig, eq: GranularNavierStokes, state: FieldCollection, spec: SolverSpec
) -> float:
    """The configured step, checked against the explicit stability limit, or the default."""
    dt_limit = stable_time_step(eq, state, config.solver, flow=_expected_flow(config))
    if spec.stability is not None and config.dt is not None and config.dt > dt_limit:
        msg = (
            f"dt = {config.dt:g} exceeds the {config.solver} stability limit "
            f"{dt_limit:.4g} (s units) for grid = {config.grid}; use dt <= "
            f"{DT_SAFETY * dt_limit:.4g} or leave dt unset"
        )
        raise ValueError(msg)
    if config.dt is not None:
        return config.dt
    return IMPLICIT_DT if config.solver == "implicit" else DT_SAFETY * dt_limit


def _integrate(
    controller: Controller, state: FieldCollection, dt: float, config: EvolveConfig
) -> FieldCollection:
    """Run the controller; a blow-up above the clustering threshold says why it happened."""
    clustering = config.scene.clustering_ratio
    R = config.L_over_Lc
    above = clustering is not None and R > clustering
    if above:
        logger.warning(
            "L/L_c = %.4g exceeds the clustering threshold %.4g: the density mode is "
            "linearly unstable and the free shear state is not expected",
            R,
            clustering,
        )
    try:
        final = controller.run(state, dt=dt)
    except SimulationBlowUp as err:
        if above:
            msg = (
                f"{err} Note: L/L_c = {R:.4g} exceeds the clustering "
                f"threshold L_c,long/L_c = {clustering:.4g} (alpha = {config.scene.alpha}), "
                f"where the Navier-Stokes density field collapses; choose L/L_c < {clustering:.4g}"
            )
            raise SimulationBlowUp(msg) from err
        raise
    assert final is not None
    return final


#: The status of a run by why it ended (the rest stopped early).
STOP_STATUS = {"steady": STATUS_SUCCESS, "interrupted": STATUS_INTERRUPTED}


def _stop_reason(
    steady: ResidualTracker, budget: BudgetTracker, info: dict[str, Any], step_limited: bool
) -> str:
    """Why the integration ended, the first cause that applies."""
    if steady.reached_at is not None:
        return "steady"
    if "interrupted" in str(info.get("stop_reason", "")).lower():  # py-pde caught Ctrl-C
        return "interrupted"
    if budget.exhausted:
        return "wall_budget"
    return "step_budget" if step_limited else "s_max"


def _stop_message(
    config: EvolveConfig, stop_reason: str, py_pde_reason: str, residual: float
) -> str:
    """The result's message: py-pde's, with the cause and the residual when not steady."""
    message = py_pde_reason or stop_reason
    if stop_reason == "steady":
        return message
    return f"{stop_reason}: {message}; residual {residual:.3g} > {config.steady_tol:g}"


def _report(
    config: EvolveConfig, final: FieldCollection, obs: ShearObservables, converged: bool
) -> tuple[dict[str, Any], dict[str, float], dict[str, Any]]:
    """Values, errors and extras of the final state: the shared shear-state report (with
    the closure's correction and the error estimate) where it converged to a shear state."""
    values: dict[str, Any] = obs.values()
    errors = {k: math.nan for k in ERROR_KEYS}
    extra: dict[str, Any] = {}
    rheology = get_rheology(config.rheology)
    shear = converged and obs.state == "shear"
    if shear and (config.error_estimate or not rheology.newtonian):
        scene = config.scene
        prob = SteadyProblem.for_scene(scene, config.points, scheme=config.scheme)
        profile = solver_profile(final.data, obs, config.points, config.l_M)
        report = report_shear_state(
            prob,
            profile,
            config.L_over_Lc,
            rheology=config.rheology,
            error_estimate=config.error_estimate,
            measured=values,
        )
        values, errors = report.values, report.errors
        extra.update(report.extra)
    elif not shear and not rheology.newtonian:
        logger.warning("no %s correction: the run did not converge to a shear state", rheology.name)
        extra["rheology"] = rheology.name
    return values, errors, extra


def evolve(config: EvolveConfig, *, progress: bool = False) -> EvolveResult:
    """Integrate the scene's initial condition until steady or out of budget.

    Raises
    ------
    ValueError
        For an invalid configuration or a ``dt`` above the explicit stability limit.
    ns_granular.navier_stokes.trackers.SimulationBlowUp
        If the fields become NaN or non-positive.
    """
    scene = config.scene
    eq = make_model(config)
    state = _initial_state(config, eq)
    spec: SolverSpec = lookup(SOLVERS, config.solver, "solver")
    dt = _time_step(config, eq, state, spec)

    t0 = time.perf_counter()
    rhs, beta_fn = eq.make_rate_functions(state)
    rhs(state.data, 0.0)
    solver = spec.factory(eq)
    if isinstance(solver, KernelSolver):
        solver.compile(state)
    compile_s = time.perf_counter() - t0

    zeta_star = eq.coefficients.zeta_star
    interval = config.interval
    steady = ResidualTracker(rhs, config.steady_tol, interrupts=interval, progress=progress)
    guard = GuardTracker(state.grid.cell_coords, interrupts=interval, field_names=eq.field_names)
    conservation = ConservationTracker(interrupts=interval)
    budget = BudgetTracker(config.wall_budget_s, interrupts=interval)
    recorder = ObservableRecorder(config, beta_fn, zeta_star, interval)
    trackers: list[TrackerBase] = [guard, recorder, conservation, steady, budget]

    s_end = config.s_max if spec.adaptive else min(config.s_max, config.max_steps * dt)
    controller = Controller(solver, t_range=s_end, tracker=trackers)
    t1 = time.perf_counter()
    final = _integrate(controller, state, dt, config)
    wall_s = time.perf_counter() - t1
    info = controller.info
    s_final = float(info.get("t_final", recorder.rows[-1]["s"]))
    steps = int(solver.info.get("steps", 0))
    stop_reason = _stop_reason(steady, budget, info, step_limited=s_end < config.s_max)
    residual = float(np.max(np.abs(rhs(final.data, 0.0))))
    beta = float(beta_fn(final.data))
    obs = _observe(final.data, config, beta, zeta_star)
    converged = stop_reason == "steady"
    values, errors, report_extra = _report(config, final, obs, converged)
    extra = {"stop_reason": stop_reason, "residual": residual}
    extra.update(report_extra)
    message = _stop_message(config, stop_reason, str(info.get("stop_reason", "")), residual)
    if not converged:
        logger.warning("run stopped before the steady state at s = %.6g: %s", s_final, message)
    attrs = metadata(
        config,
        L=config.L,
        l_M=config.l_M,
        dt=dt,
        stop_reason=stop_reason,
        converged=converged,
        steps=steps,
        mass_drift=conservation.mass_drift(),
        **{f"{k}_error": v for k, v in errors.items()},
    )
    profiler = info.get("profiler", {})
    return EvolveResult(
        scene=scene,
        config=config,
        status=STOP_STATUS.get(stop_reason, STATUS_STOPPED),
        message=message,
        values=values,
        errors=errors,
        wall_s=wall_s,
        cost={
            "steps": steps,
            "s_final": s_final,
            "compile_s": compile_s,
            # py-pde's own split of the run: stepping, and the trackers' handling
            "solver_s": float(profiler.get("solver", math.nan)),
            "tracker_s": float(profiler.get("tracker", math.nan)),
        },
        dataset=_build_dataset(config, recorder, final, attrs),
        extra=extra,
        state=final,
        observables=obs,
        theory=scene.shear_theory,
        beta=beta,
    )
