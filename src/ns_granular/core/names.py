"""The names of every registry of the project: the one source the registries are built
from (each checks its entries against its names at import) and the command line reads
without importing numba or py-pde."""

from __future__ import annotations

#: Spatial discretisations (:data:`ns_granular.navier_stokes.schemes.SCHEMES`).
SCHEME_NAMES = ("fd2", "spectral")
#: Time integrators (``ns_granular.navier_stokes.evolve.SOLVERS``).
SOLVER_NAMES = ("euler", "euler-adaptive", "implicit", "rk4", "rk45-adaptive", "scipy-bdf")
#: Steady states of the 2D equations (:func:`ns_granular.navier_stokes.steady_2d.solve_steady_2d`).
STATE_2D_NAMES = ("shear", "vortex")
#: Geometries of the PDE (:data:`ns_granular.navier_stokes.pde.GEOMETRIES`).
GEOMETRY_NAMES = ("1d", "2d")
#: Transport-coefficient sets (:data:`ns_granular.core.transport.COEFFICIENT_MODELS`).
COEFFICIENT_NAMES = ("bgk", "elastic", "granular", "shakhov")
#: Kinetic models (:data:`ns_granular.kinetic.model.KINETIC_MODELS`).
KINETIC_MODEL_NAMES = ("bgk", "shakhov")
#: Normal-stress closures (:data:`ns_granular.navier_stokes.closures.RHEOLOGIES`).
RHEOLOGY_NAMES = ("burnett", "maxwell", "newtonian")
#: Initial conditions of a scene (``ns_granular.core.scene.INITIAL_CONDITIONS``).
INITIAL_CONDITION_NAMES = ("analytic_shear", "given", "hcs_mode", "hcs_noise")
#: DSMC collision-partner schemes (``dsmc.core.COLLISION_SCHEMES``).
COLLISION_NAMES = ("cell", "nearest", "sbt")
#: DSMC roundings of the candidate numbers (``dsmc.core.CANDIDATE_ROUNDINGS``).
ROUNDING_NAMES = ("carry", "poisson", "random")
#: DSMC samplers (:data:`dsmc.samplers.SAMPLERS`).
SAMPLER_NAMES = ("fields", "hcs", "modes", "pairs")
#: Starts of a DSMC shear run (``dsmc.shear.INITIAL_STATES``).
DSMC_INITIAL_NAMES = ("homogeneous", "theory")
#: Registered models (:data:`ns_granular.app.models.MODELS`), cheapest first.
SOLVE_MODEL_NAMES = (
    "paper", "wnl", "newton", "evolve-1d", "evolve-2d", "kinetic", "boltzmann", "dsmc",
)  # fmt: skip
#: Batch systems of a sweep's workers (:func:`ns_granular.app.cluster.jobqueue_cluster`).
JOBQUEUE_NAMES = ("pbs", "slurm")
#: What :func:`~ns_granular.app.solve.solve` can be asked for.
ASK_NAMES = ("final", "transient", "field")
#: Fidelities of a model in :func:`~ns_granular.app.solve.solve`.
FIDELITY_NAMES = ("fast", "default", "accurate")
#: Observables with an error bound in every result (:data:`ns_granular.core.results.ERROR_KEYS`).
ERROR_KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio")
#: Observables every model of :func:`~ns_granular.app.solve.solve` reports.
SHEAR_OBSERVABLE_NAMES = (*ERROR_KEYS, "energy_ratio")
#: Observables :func:`~ns_granular.app.solve.solve` can hold to ``rtol``; a_xx (the
#: normal-stress amplitude) only the kinetic models and the DSMC report.
SOLVE_OBSERVABLE_NAMES = (*SHEAR_OBSERVABLE_NAMES, "a_xx")
#: The observables :func:`~ns_granular.app.solve.solve` holds to ``rtol`` unless told.
SOLVE_DEFAULT_OBSERVABLES = ("A_n", "omega_tilde", "cooling_ratio")
