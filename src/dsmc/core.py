r"""DSMC of inelastic hard disks (d = 2) and spheres (d = 3) in a periodic box.

Units
-----
Length: the mean free path :math:`\lambda = 1/(\sqrt 2 n S_d)` of the simulated gas.
Mass: one.  The simulation keeps its kinetic energy per particle fixed at
:math:`d\,T_0/2` with :math:`T_0 = 1` by a uniform velocity rescaling after every step
(the paper's logarithmic time scale).  Simulation time is in units of
:math:`\lambda/\sqrt{T_0}`; the time step is set in mean free times
:math:`t_{mf} = \lambda/\langle v\rangle`, :math:`\langle v\rangle` the Maxwellian mean
speed at :math:`T_0`.  For hard particles, multiplying velocities by c and time by 1/c
maps trajectories onto trajectories, so with :math:`\Lambda = \prod c` (its log is
``log_scale``) the physical time advances by :math:`\Lambda\,\Delta t` per step (the
same path at 1/Lambda of the speed) and the physical temperature is
:math:`\theta = \theta_{sim}/\Lambda^2`.  A strongly inelastic gas run for thousands
of collisions per particle takes :math:`\Lambda` past the range of a double (ln
Lambda > 709): the state keeps the physical time over :math:`\Lambda`, which stays of
order one, so that its log, and the ratio to Haff's law, stay finite.  ``tau`` counts
collisions per particle, :math:`2 N_{coll}/N`, exactly.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import sys
import warnings
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from dsmc.kernels import (
    PARTNER_CELL,
    PARTNER_NEAREST,
    PARTNER_SBT,
    ROUND_CARRY,
    ROUND_POISSON,
    ROUND_RANDOM,
    apply_rescale,
    collide_blocks,
    collide_cells,
    move_and_index,
    move_and_index_parallel,
    rescale,
    rescale_factors,
    scatter_by_cell,
    scatter_by_cell_parallel,
    speed_moments,
    velocity_sums,
)
from dsmc.rng import initial_generator, make_rng_state
from ns_granular.core.names import COLLISION_NAMES, ROUNDING_NAMES
from ns_granular.core.registry import lookup, registry
from ns_granular.core.scene import Scene, SceneBacked
from ns_granular.core.validate import ParameterError, check_integer, check_memory, check_positive

__all__ = [
    "CANDIDATE_ROUNDINGS",
    "COLLISION_SCHEMES",
    "CollisionScheme",
    "DSMCConfig",
    "DSMCSimulation",
    "DSMCState",
    "get_collision_scheme",
    "mean_speed",
    "reference_frequency",
]

logger = logging.getLogger(__name__)

#: Largest time step, in mean free times, accepted without a warning: at 0.3 the
#: effective shear viscosity is about 4% high (studies/dsmc_viscosity.py).
MAX_DT_MFT = 0.3
#: Time step, in mean free times, above which a run is refused (collisions are missed).
MAX_DT_REFUSE = 1.0
#: Bytes per particle besides positions and velocities (cell index, sort buffers) and
#: per cell (counts, offsets, g_max): the up-front memory estimate.
PARTICLE_WORK_BYTES = 48
CELL_WORK_BYTES = 32
#: Largest expected mean collision separation (MCS), in mean free paths, accepted
#: without a warning: just above that of random partners in cells of lambda/2 (0.261,
#: 2D), where the effective shear viscosity is about 6% high.
MAX_MCS_LAMBDA = 0.27
#: Mean distance between two uniform random points of a unit square and a unit cube:
#: the MCS of the ``cell`` scheme over the cell side.
RANDOM_PAIR_DISTANCE = {2: 0.5214, 3: 0.6617}
#: Measured nearest-partner MCS over the ideal-gas nearest-neighbour distance (the
#: cell walls cut off neighbours): 0.050 / 0.046 in 2D, 30 per cell of lambda/2.
NEAREST_WALL_FACTOR = 1.1
#: Defaults from the viscosity study (``studies/dsmc_viscosity.py precise``, data in
#: docs/data/viscosity_per_cell.json): the setting of least work per unit time whose
#: effective viscosity is within 0.5% of the converged value.
DEFAULT_CELL = 0.16
DEFAULT_DT = 0.09
#: The mean collision separation is measured every this many steps: a statistical
#: figure, and measuring it costs a pass out of cache.
MCS_SAMPLE_EVERY = 8
#: Simulation temperature (energy per particle d T0 / 2).
T0 = 1.0
#: Largest log a double's exp can take (ln of the largest double, about 709.78).
LOG_FLOAT_MAX = math.log(sys.float_info.max)
#: Blocks of consecutive cells of a ``parallel`` run, each colliding with its own
#: random stream: enough to balance two to a few dozen threads, and fixed, so that the
#: result does not depend on the number of threads.
PARALLEL_BLOCKS = 64


@dataclass(frozen=True)
class CollisionScheme:
    """A collision-partner selection of the NTC step.

    Attributes
    ----------
    name
        Registry name.
    partner
        Kernel code (:data:`dsmc.kernels.PARTNER_CELL`, ``PARTNER_NEAREST`` or
        ``PARTNER_SBT``).
    tagged
        Whether particles carry (id, last partner) tags through the sort.
    description
        One line for help texts.
    min_per_cell
        Fewest particles per cell accepted: NTC's candidate pairs repeat in cells of few
        particles; Bernoulli trials try each pair at most once a step.
    """

    name: str
    partner: int
    tagged: bool
    description: str
    min_per_cell: float = 10.0


#: Collision-partner selections by name.  ``nearest`` is Bird's nearest-neighbour
#: selection with no immediate repeat (DSMC07; the "sophisticated DSMC" of Gallis,
#: Torczynski and Rader): the first particle is drawn at random in the cell, its partner
#: is the nearest other particle, so the mean collision separation falls well below the
#: cell size, and with it the transport error of large cells.  ``sbt`` is Stefanov's
#: simplified Bernoulli trials: each particle of a cell is tried once a step against a
#: random later particle, so that no pair is tried twice in a step.
COLLISION_SCHEMES: dict[str, CollisionScheme] = registry(
    "collision-scheme",
    COLLISION_NAMES,
    {
        "cell": CollisionScheme(
            "cell", PARTNER_CELL, False, "uniformly random partner in the cell"
        ),
        "nearest": CollisionScheme(
            "nearest", PARTNER_NEAREST, True, "nearest neighbour in the cell, no immediate repeat"
        ),
        "sbt": CollisionScheme(
            "sbt",
            PARTNER_SBT,
            False,
            "simplified Bernoulli trials: each particle once a step",
            min_per_cell=2.0,
        ),
    },
)


def get_collision_scheme(name: str) -> CollisionScheme:
    """The scheme registered as ``name``; an unknown name lists the registered ones."""
    return lookup(COLLISION_SCHEMES, name, "collision scheme")


#: Roundings of a cell's expected number of NTC candidates (a fraction) by name, to
#: kernel codes.  ``carry`` rounds down and carries the fraction to the cell's next
#: step (Bird's NTC; the default, with which the viscosity is calibrated).  ``random``
#: rounds up with probability equal to the fractional part, every step (SPARTA's
#: ``collide_modify remain no``).  ``poisson`` draws a Poisson number of that mean, so
#: that a cell's candidates arrive as a Poisson stream, as pair collisions do in
#: continuous time.  They differ only with about one candidate a cell a step or fewer,
#: and there each has its own bias (measured in the validation record).
CANDIDATE_ROUNDINGS: dict[str, int] = registry(
    "rounding",
    ROUNDING_NAMES,
    {
        "random": ROUND_RANDOM,
        "carry": ROUND_CARRY,
        "poisson": ROUND_POISSON,
    },
)
#: The rounding of a configuration that names none (the viscosity is calibrated with it).
DEFAULT_ROUNDING = "carry"


def mean_speed(temperature: float, dim: int) -> float:
    """Maxwellian mean speed: sqrt(pi T / 2) (d = 2), sqrt(8 T / pi) (d = 3)."""
    if dim == 2:
        return math.sqrt(math.pi * temperature / 2)
    return math.sqrt(8 * temperature / math.pi)


def reference_frequency(temperature: float, dim: int) -> float:
    r"""The frequency :math:`\nu = n_H\theta/\eta_0(\theta)` of eq. (3.3), lambda = 1.

    In mean-free-path units it is :math:`4\langle v\rangle/(d+2)`; the scaled time of
    eq. (3.2) advances as :math:`ds = \nu\,dt/2`.
    """
    return 4 * mean_speed(temperature, dim) / (2 + dim)


@dataclass(frozen=True)
class DSMCConfig(SceneBacked):
    """A DSMC run.

    Attributes
    ----------
    scene
        The gas and the box (:class:`ns_granular.core.scene.Scene`; ``L`` in mean free
        paths).  The default boxes of the HCS runs come from
        :meth:`~ns_granular.core.scene.Scene.hcs_box`.
    particles
        Number of simulated particles.
    cell_size
        Collision-cell side in mean free paths (rounded so the box holds whole cells).
        The default keeps the effective viscosity within 0.5% of its converged value;
        the HCS is blind to it, so HCS runs may use cells of lambda/2.
    dt
        Time step in mean free times (default: see ``cell_size``).
    seed
        Seed of the initial state and of the collision stream.
    collisions
        Collision-partner selection, a name in ``COLLISION_SCHEMES``.
    rounding
        Rounding of each cell's expected number of candidates, a name in
        ``CANDIDATE_ROUNDINGS`` (their biases at few candidates a cell a step are
        in the validation record).
    parallel
        Run the step on numba's threads (``NUMBA_NUM_THREADS`` or
        :func:`numba.set_num_threads`).  The collisions then run in
        ``PARALLEL_BLOCKS`` blocks of cells, each with its own random stream: the
        result is the same bit for bit for every number of threads, but it is another
        realisation than the serial run's with the same seed.  It pays for one large
        run (the benchmarks page); ensembles are better run one seed per core.

    Examples
    --------
    >>> from dsmc import DSMCConfig
    >>> from ns_granular import Scene
    >>> cfg = DSMCConfig(Scene(0.9, 2, L=8.0), 40_000, seed=3)
    >>> cfg.cells_per_side, round(cfg.particles_per_cell, 1)
    (50, 16.0)
    """

    scene: Scene
    particles: int
    _: dataclasses.KW_ONLY
    cell_size: float = DEFAULT_CELL
    dt: float = DEFAULT_DT
    seed: int = 0
    collisions: str = "cell"
    rounding: str = DEFAULT_ROUNDING
    parallel: bool = False

    def __post_init__(self) -> None:
        get_collision_scheme(self.collisions)
        lookup(CANDIDATE_ROUNDINGS, self.rounding, "candidate rounding")
        if not isinstance(self.scene, Scene):
            msg = f"DSMCConfig needs a Scene, got {self.scene!r}"
            raise ValueError(msg)
        if not self.scene.has_box:
            msg = "the DSMC scene needs a box: give L (mean free paths) or L_over_Lc"
            raise ValueError(msg)
        check_positive(self.cell_size, "cell_size")
        check_positive(self.dt, "dt")
        if not isinstance(self.parallel, bool):
            msg = f"parallel must be True or False, got {self.parallel!r}"
            raise ValueError(msg)
        check_integer(self.seed, "seed", minimum=0)
        if self.dt > MAX_DT_REFUSE:
            raise ParameterError(
                f"{{dt}} {self.dt} mean free times is above {MAX_DT_REFUSE}: particles cross "
                f"more than a mean free path per step and collisions are missed; use "
                f"{{dt}} <= {MAX_DT_MFT} (0.5% viscosity: {DEFAULT_DT})",
                "dt",
            )
        check_integer(self.particles, "particles", minimum=2)
        check_memory(
            self.particles * (16 * self.dim + PARTICLE_WORK_BYTES) + self.n_cells * CELL_WORK_BYTES,
            f"{self.particles} particles in {self.n_cells} cells",
            "use fewer {particles} or larger {cell_size}",
            "particles",
            "cell_size",
        )
        ppc = self.particles_per_cell
        least = get_collision_scheme(self.collisions).min_per_cell
        if ppc < least:
            raise ParameterError(
                f"{ppc:.3g} particles per cell is too few for the {self.collisions!r} "
                f"partners (need >= {least:g}): raise {{per_cell}} to {least:g} or "
                f"{{particles}} to {math.ceil(least * self.n_cells)}, or enlarge {{cell_size}}",
                "per_cell",
                "particles",
                "cell_size",
            )
        if self.dt > MAX_DT_MFT:
            warnings.warn(
                f"dt = {self.dt} mean free times exceeds {MAX_DT_MFT}: the shear viscosity "
                f"comes out several percent high; use dt <= {DEFAULT_DT} for 0.5%",
                stacklevel=3,
            )
        mcs = self.expected_mcs_over_lambda
        if mcs > MAX_MCS_LAMBDA:
            warnings.warn(
                f"the expected mean collision separation {mcs:.3g} lambda (cells of "
                f"{self.cell_length:.3g} lambda, {self.collisions!r} partners) exceeds "
                f"{MAX_MCS_LAMBDA} lambda: the shear viscosity comes out > 6% high (fine "
                f"for the HCS only); use cell_size <= {DEFAULT_CELL} for 0.5%",
                stacklevel=3,
            )

    @property
    def expected_mcs_over_lambda(self) -> float:
        r"""Mean collision separation expected before the run, in mean free paths.

        ``cell``: the mean distance of two random points of a cell.  ``nearest``: the
        mean nearest-neighbour distance of an ideal gas at the particles-per-cell
        density, :math:`\Gamma(1 + 1/d) / (n\,\omega_d)^{1/d}`, which the cell walls
        raise by about 10% (measured).  Every run records the measured value.
        """
        d = self.dim
        if self.collisions == "nearest":
            omega = math.pi if d == 2 else 4 * math.pi / 3
            density = self.particles_per_cell / self.cell_length**d
            return NEAREST_WALL_FACTOR * math.gamma(1 + 1 / d) / (density * omega) ** (1 / d)
        return RANDOM_PAIR_DISTANCE[d] * self.cell_length

    @property
    def rng_shape(self) -> tuple[int, ...]:
        """Shape of the collision generator's state: one stream, or one per block."""
        return (PARALLEL_BLOCKS, 4) if self.parallel else (4,)

    @property
    def cells_per_side(self) -> int:
        """Number of collision cells along each axis."""
        return max(1, round(self.L / self.cell_size))

    @property
    def n_cells(self) -> int:
        return int(self.cells_per_side**self.dim)

    @property
    def cell_length(self) -> float:
        """Actual cell side in mean free paths."""
        return self.L / self.cells_per_side

    @property
    def particles_per_cell(self) -> float:
        return self.particles / self.n_cells

    @property
    def cross_section(self) -> float:
        """Total cross section S_d that makes the mean free path one."""
        return 1.0 / (math.sqrt(2.0) * self.particles / self.L**self.dim)

    @property
    def time_step(self) -> float:
        """Time step in simulation time units."""
        return self.dt / mean_speed(T0, self.dim)

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly description (the scene as
        :meth:`~ns_granular.core.scene.Scene.as_dict` writes it)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["scene"] = self.scene.as_dict()
        return out

    @classmethod
    def from_per_cell(
        cls, scene: Scene, per_cell: float, *, cell_size: float = DEFAULT_CELL, **options: Any
    ) -> DSMCConfig:
        """The configuration with ``per_cell`` particles per collision cell on average."""
        check_positive(per_cell, "per_cell")
        check_positive(cell_size, "cell_size")
        cells = max(1, round(scene.box_length() / cell_size)) ** scene.dim
        return cls(scene, max(2, round(per_cell * cells)), cell_size=cell_size, **options)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DSMCConfig:
        """Inverse of :meth:`as_dict` (checkpoints)."""
        params = dict(data)
        scene = Scene.from_dict(params.pop("scene"))
        particles = params.pop("particles")
        return cls(scene, particles, **params)


@dataclass
class DSMCState:
    """Everything needed to continue a run bit for bit."""

    pos: NDArray[np.float64]
    vel: NDArray[np.float64]
    gmax: NDArray[np.float64]
    remainder: NDArray[np.float64]
    rng: NDArray[np.uint64]
    step: int = 0
    collisions: int = 0
    time: float = 0.0
    #: physical time over Lambda (finite where Lambda overflows; see the module notes)
    physical_time_over_scale: float = 0.0
    log_scale: float = 0.0
    #: (particle id, last collision partner id), sorted with the particles; (0, 2) when
    #: the collision scheme needs none
    tags: NDArray[np.int64] = dataclasses.field(
        default_factory=lambda: np.zeros((0, 2), dtype=np.int64)
    )
    #: summed distance of colliding pairs (lambda) and their number: the MCS
    separation: NDArray[np.float64] = dataclasses.field(default_factory=lambda: np.zeros(2))

    @property
    def mcs_over_lambda(self) -> float:
        """Mean collision separation over the mean free path (NaN before a collision)."""
        return float(self.separation[0] / self.separation[1]) if self.separation[1] else math.nan

    def arrays(self) -> dict[str, np.ndarray]:
        """All fields as numpy arrays (for checkpoints)."""
        scalars: dict[str, np.ndarray] = {
            "step": np.array(self.step, dtype=np.int64),
            "collisions": np.array(self.collisions, dtype=np.int64),
            "time": np.array(self.time),
            "physical_time_over_scale": np.array(self.physical_time_over_scale),
            "log_scale": np.array(self.log_scale),
        }
        return {
            "pos": self.pos,
            "vel": self.vel,
            "gmax": self.gmax,
            "remainder": self.remainder,
            "rng": self.rng,
            "tags": self.tags,
            "separation": self.separation,
            **scalars,
        }

    @classmethod
    def from_arrays(cls, data: dict[str, np.ndarray]) -> DSMCState:
        return cls(
            pos=np.array(data["pos"]),
            vel=np.array(data["vel"]),
            gmax=np.array(data["gmax"]),
            remainder=np.array(data["remainder"]),
            rng=np.array(data["rng"], dtype=np.uint64),
            step=int(data["step"]),
            collisions=int(data["collisions"]),
            time=float(data["time"]),
            physical_time_over_scale=float(data["physical_time_over_scale"]),
            log_scale=float(data["log_scale"]),
            tags=np.array(data["tags"], dtype=np.int64).reshape(-1, 2),
            separation=np.array(data["separation"], dtype=np.float64),
        )


class DSMCSimulation:
    """A DSMC run: state, buffers, and the time step.

    Parameters
    ----------
    config
        The run configuration.
    state
        State to continue from (a checkpoint); a fresh homogeneous state if omitted.
    particles
        Positions and velocities to start from instead (see :meth:`sorted_state`).
    """

    def __init__(
        self,
        config: DSMCConfig,
        state: DSMCState | None = None,
        *,
        particles: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
    ) -> None:
        self.config = config
        n, d = config.particles, config.dim
        self._pos2 = np.empty((n, d))
        self._vel2 = np.empty((n, d))
        self._cell = np.empty(n, dtype=np.int64)
        self._start = np.zeros(config.n_cells + 1, dtype=np.int64)
        self._sums = np.zeros(d + 1)
        self._scheme = get_collision_scheme(config.collisions)
        self._rounding = CANDIDATE_ROUNDINGS[config.rounding]
        self._tags2 = np.empty((n if self._scheme.tagged else 0, 2), dtype=np.int64)
        self._rate = config.cross_section * config.time_step / config.cell_length**d
        # parallel runs: per-chunk cell counts (any number of chunks sorts alike) and
        # per-block collision sums, added in block order
        self._chunk_counts = np.zeros((0, config.n_cells + 1), dtype=np.int64)
        self._block_sums = np.zeros((PARALLEL_BLOCKS, d + 1))
        self._block_separation = np.zeros((PARALLEL_BLOCKS, 2))
        self._energy = 0.5 * d * T0
        # the rescale of a step is applied in the next step's move pass (saving a pass
        # over the velocities); ``state`` applies it first when someone looks
        self._mean = np.zeros(d)
        self._factor = 1.0
        self._pending = False
        if state is not None and particles is not None:
            msg = "give a state to continue or particles to start from, not both"
            raise ValueError(msg)
        if state is not None:
            self._state = state
        elif particles is not None:
            self._state = self.sorted_state(config, *particles)
        else:
            self._state = self.initial_state(config)

    @property
    def state(self) -> DSMCState:
        """The current state, with the last step's velocity rescale applied."""
        if self._pending:
            apply_rescale(self._state.vel, self._mean, self._factor)
            self._mean[:] = 0.0
            self._factor = 1.0
            self._pending = False
        return self._state

    def initial_state(self, config: DSMCConfig) -> DSMCState:
        """Uniform positions, Gaussian velocities at T0, total momentum exactly zero.

        The particles are stored sorted by cell, as after every step.
        """
        rng = initial_generator(config.seed)
        n, d = config.particles, config.dim
        pos = rng.uniform(0.0, config.L, size=(n, d))
        vel = rng.standard_normal((n, d)) * math.sqrt(T0)
        return self.sorted_state(config, pos, vel)

    def sorted_state(
        self, config: DSMCConfig, pos: NDArray[np.float64], vel: NDArray[np.float64]
    ) -> DSMCState:
        """A fresh state from given particles: zero momentum, energy d T0 / 2 per particle,
        sorted by cell (``pos`` and ``vel`` are modified)."""
        n, d = config.particles, config.dim
        if pos.shape != (n, d) or vel.shape != (n, d):
            msg = f"particle arrays must have shape {(n, d)}, got {pos.shape} and {vel.shape}"
            raise ValueError(msg)
        velocity_sums(vel, self._sums)
        rescale(vel, self._energy, self._sums)
        move_and_index(
            pos,
            vel,
            0.0,
            config.L,
            config.cells_per_side,
            self._cell,
            np.zeros(d),
            1.0,
            self._start,
        )
        tags = np.zeros((n if self._scheme.tagged else 0, 2), dtype=np.int64)
        tags[:, 0] = np.arange(tags.shape[0])
        tags[:, 1] = -1
        scatter_by_cell(
            self._cell, pos, vel, self._pos2, self._vel2, self._start, tags, self._tags2
        )
        # initial gmax: twice the mean relative speed; it grows when exceeded
        gmax = np.full(config.n_cells, 2.0 * math.sqrt(2.0) * mean_speed(T0, d))
        return DSMCState(
            pos=self._pos2.copy(),
            vel=self._vel2.copy(),
            gmax=gmax,
            remainder=np.zeros(config.n_cells),
            rng=self.collision_streams(config),
            tags=self._tags2.copy(),
        )

    @staticmethod
    def collision_streams(config: DSMCConfig) -> NDArray[np.uint64]:
        """Initial state of the collision generator: stream 1 of the seed, or streams
        2, 3, ... for the blocks of a parallel run."""
        if not config.parallel:
            return make_rng_state(config.seed, stream=1)
        return np.stack([make_rng_state(config.seed, stream=2 + k) for k in range(PARALLEL_BLOCKS)])

    @property
    def tau(self) -> float:
        """Collisions per particle so far."""
        return 2.0 * self._state.collisions / self.config.particles

    @property
    def log_scale(self) -> float:
        """Log of the product of all velocity rescales so far (see the module notes)."""
        return self._state.log_scale

    @property
    def physical_time(self) -> float:
        """Physical time of the unrescaled gas, in units of lambda / sqrt(T0) (infinite
        past the range of a double; :attr:`log_physical_time` stays finite)."""
        log_time = self.log_physical_time
        return math.exp(log_time) if log_time < LOG_FLOAT_MAX else math.inf

    @property
    def physical_time_over_scale(self) -> float:
        """Physical time over the cumulated rescale Lambda (of order one at any Lambda)."""
        return self._state.physical_time_over_scale

    @property
    def log_physical_time(self) -> float:
        """Log of :attr:`physical_time` (minus infinity at the start)."""
        s = self._state
        if s.physical_time_over_scale == 0.0:
            return -math.inf
        return math.log(s.physical_time_over_scale) + s.log_scale

    @property
    def theta(self) -> float:
        """Physical mean temperature relative to T0 (sim temperature over Lambda^2)."""
        return self.temperature_sim() * math.exp(-2.0 * self.log_scale)

    def speed_moments(self) -> tuple[float, float]:
        """Mean of ``|v|^2`` and of ``|v|^4`` of the current velocities, in one pass.

        The last step's rescale enters without being applied to the state (no extra
        pass over the velocities; the values are those :attr:`state` would give).
        """
        return speed_moments(self._state.vel, self._mean, self._factor)

    def temperature_sim(self) -> float:
        """Granular temperature in simulation units (mean square peculiar velocity / d)."""
        return self.speed_moments()[0] / self.config.dim

    @property
    def candidate_rate(self) -> float:
        r"""Collision candidates per pair and per unit of g_max in one step,
        :math:`\sigma\,\Delta t / V_{cell}` (simulation units)."""
        return self._rate

    @property
    def cell_offsets(self) -> NDArray[np.int64]:
        """Index of each cell's first particle in the sorted arrays (``n_cells + 1``
        entries); valid after :meth:`move_and_sort`."""
        return self._start

    @property
    def collision_sums(self) -> NDArray[np.float64]:
        """Momentum (``d`` entries) and kinetic energy after the collisions of
        :meth:`collide`."""
        return self._sums

    def step(self) -> int:
        """One DSMC step: move, sort by cell, collide, rescale.  Returns the collisions."""
        if self.config.parallel:
            ncoll = self._parallel_passes(self.config.time_step)
        else:
            self.move_and_sort()
            ncoll = self.collide()
        self.finish_step(ncoll)
        return ncoll

    def move_and_sort(self) -> None:
        """First phase of a serial step: stream the particles for one time step (with
        the last step's velocity rescale) and sort them by cell."""
        c, s = self.config, self._state
        move_and_index(
            s.pos, s.vel, c.time_step, c.L, c.cells_per_side, self._cell, self._mean,
            self._factor, self._start,
        )  # fmt: skip
        # the rescale is applied: the state is exact until the next finish_step
        self._mean[:] = 0.0
        self._factor = 1.0
        self._pending = False
        scatter_by_cell(
            self._cell, s.pos, s.vel, self._pos2, self._vel2, self._start, s.tags, self._tags2
        )
        self._swap_buffers()

    def collide(self, *, sample_separation: bool | None = None) -> int:
        """Second phase of a serial step: the collisions of every cell.  Returns their
        number; :attr:`collision_sums` then holds the momentum and energy.

        ``sample_separation`` overrides the periodic sampling of the mean collision
        separation.
        """
        c, s = self.config, self._state
        sample = s.step % MCS_SAMPLE_EVERY == 0 if sample_separation is None else sample_separation
        ncoll = collide_cells(
            s.pos, s.vel, self._start, s.gmax, s.remainder, self._rate, c.alpha, s.rng,
            self._sums, self._scheme.partner, s.tags, s.separation, sample, self._rounding,
        )  # fmt: skip
        return int(ncoll)

    def finish_step(self, collisions: int) -> None:
        """Last phase of a step: the energy-restoring rescale and the clocks."""
        c, s = self.config, self._state
        dt = c.time_step
        # gmax is a running maximum in simulation units, where the rescaled velocities
        # keep their scale; scaling it by the factor would compound the per-step
        # restoration of the collisional energy loss into exponential growth
        self._factor = rescale_factors(self._sums, c.particles, self._energy, self._mean)
        self._pending = True
        # the physical time advances by Lambda dt, and Lambda becomes Lambda * factor
        s.physical_time_over_scale = (s.physical_time_over_scale + dt) / self._factor
        s.log_scale += math.log(self._factor)
        s.collisions += collisions
        s.time += dt
        s.step += 1

    def _swap_buffers(self) -> None:
        s = self._state
        s.pos, self._pos2 = self._pos2, s.pos
        s.vel, self._vel2 = self._vel2, s.vel
        s.tags, self._tags2 = self._tags2, s.tags

    def _parallel_passes(self, dt: float) -> int:
        """The move, sort and collisions of a parallel step; returns the collisions."""
        c, s = self.config, self._state
        threads = numba.get_num_threads()
        if self._chunk_counts.shape[0] != threads:
            self._chunk_counts = np.zeros((threads, c.n_cells + 1), dtype=np.int64)
        move_and_index_parallel(
            s.pos, s.vel, dt, c.L, c.cells_per_side, self._cell, self._mean, self._factor,
            self._chunk_counts,
        )  # fmt: skip
        scatter_by_cell_parallel(
            self._cell, s.pos, s.vel, self._pos2, self._vel2, self._chunk_counts, self._start,
            s.tags, self._tags2,
        )  # fmt: skip
        self._swap_buffers()
        self._block_separation[:] = 0.0
        ncoll = collide_blocks(
            s.pos, s.vel, self._start, s.gmax, s.remainder, self._rate, c.alpha, s.rng,
            self._block_sums, self._scheme.partner, s.tags, self._block_separation,
            s.step % MCS_SAMPLE_EVERY == 0, self._rounding,
        )  # fmt: skip
        # a fixed reduction over the blocks: the same sums for any number of threads
        self._sums[:] = self._block_sums.sum(axis=0)
        s.separation += self._block_separation.sum(axis=0)
        return ncoll
