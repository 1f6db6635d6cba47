"""ns-granular: the free shear state of freely cooling granular gases.

The package has three layers, importing downwards only (checked by import-linter):

``ns_granular.core``
    The physics: :class:`Scene`, the transport coefficients, the analytic theory, units,
    observables, the result contract and netCDF input/output.
``ns_granular.navier_stokes`` (and the particle simulations, :mod:`dsmc`)
    The models: time integration and Newton/continuation of the granular Navier-Stokes
    equations, with their normal-stress closures.
``ns_granular.app``
    :func:`solve` (the cheapest model that meets a tolerance), :func:`run_sweep`
    (dask) and the command line.

The names below are imported on first use, so ``import ns_granular`` stays cheap and
loads neither numba nor py-pde.

Examples
--------
>>> from ns_granular import Scene, free_shear_state
>>> scene = Scene(0.9, 2, L_over_Lc=1.2)
>>> round(free_shear_state(0.9, 2, L_over_Lc=1.2).omega_tilde, 4) > 0
True
"""

from __future__ import annotations

from typing import Any

from ns_granular.core.exports import lazy_exports

#: public name -> the module that defines it
_EXPORTS = {
    "Scene": "ns_granular.core.scene",
    "HCSNoise": "ns_granular.core.scene",
    "HCSMode": "ns_granular.core.scene",
    "AnalyticShear": "ns_granular.core.scene",
    "GivenState": "ns_granular.core.scene",
    "RunResult": "ns_granular.core.results",
    "free_shear_state": "ns_granular.core.theory",
    "weakly_nonlinear_shear_state": "ns_granular.core.theory",
    "transport_coefficients": "ns_granular.core.transport",
    "read_dataset": "ns_granular.core.io",
    "write_dataset": "ns_granular.core.io",
    "EvolveConfig": "ns_granular.navier_stokes.evolve",
    "evolve": "ns_granular.navier_stokes.evolve",
    "SteadyConfig": "ns_granular.navier_stokes.newton",
    "solve_steady": "ns_granular.navier_stokes.newton",
    "BranchConfig": "ns_granular.navier_stokes.continuation",
    "continue_branch": "ns_granular.navier_stokes.continuation",
    "solve": "ns_granular.app.solve",
    "SolveRefused": "ns_granular.app.solve",
    "SweepConfig": "ns_granular.app.sweep",
    "run_sweep": "ns_granular.app.sweep",
    "merge": "ns_granular.app.sweep",
}
#: public modules, importable as attributes (``ns_granular.core.theory``)
_MODULES = {
    "theory": "ns_granular.core.theory",
    "transport": "ns_granular.core.transport",
    "units": "ns_granular.core.units",
}

__all__ = ["__version__", *_EXPORTS, *_MODULES]

_lazy_getattr, _lazy_dir = lazy_exports(__name__, _EXPORTS, _MODULES)


def __getattr__(name: str) -> Any:
    if name == "__version__":
        from ns_granular.core.version import version

        return version()
    return _lazy_getattr(name)


def __dir__() -> list[str]:
    return sorted(__all__)
