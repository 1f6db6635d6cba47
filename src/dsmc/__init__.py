"""dsmc: direct simulation Monte Carlo of inelastic hard disks and spheres (numba).

The layers, importing downwards only: ``shear`` and ``viscosity`` (measurements) over
``run`` (runs with checkpoints) over ``samplers`` over ``core`` (the simulation and its
configuration) over ``reference`` (numpy references) over ``kernels`` (numba), with
``rng`` and ``statistics`` at the bottom.  The names below are imported on first use.

Examples
--------
>>> from dsmc import DSMCConfig, DSMCSimulation
>>> from ns_granular import Scene
>>> sim = DSMCSimulation(DSMCConfig(Scene(0.9, 2, L=2.0), 2000, seed=1))
>>> collisions = sim.step()
>>> sim.state.step
1
"""

from __future__ import annotations

from ns_granular.core.exports import lazy_exports

#: public name -> the module that defines it
_EXPORTS = {
    "DSMCConfig": "dsmc.core",
    "DSMCSimulation": "dsmc.core",
    "COLLISION_SCHEMES": "dsmc.core",
    "CANDIDATE_ROUNDINGS": "dsmc.core",
    "run_hcs": "dsmc.run",
    "HCSResult": "dsmc.run",
    "load_checkpoint": "dsmc.run",
    "resume_runner": "dsmc.run",
    "CheckpointError": "dsmc.run",
    "SAMPLERS": "dsmc.samplers",
    "ShearConfig": "dsmc.shear",
    "ShearResult": "dsmc.shear",
    "measure_shear": "dsmc.shear",
    "combine_seeds": "dsmc.shear",
    "RunInterrupted": "dsmc.shear",
    "ViscosityMeasurement": "dsmc.viscosity",
    "measure_viscosity": "dsmc.viscosity",
}

__all__ = list(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
