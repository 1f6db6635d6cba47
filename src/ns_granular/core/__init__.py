"""The physics core: what a scene is and what the theory says of it, knowing nothing of runs.

``scene`` (the physical set-up), ``transport`` (Appendix A's coefficients), ``theory``
(linear stability and the small-amplitude free shear state), ``units``, ``observables``
(the shear observables of a set of fields), ``initial`` (initial conditions),
``results`` (the result contract of every model), ``io`` (netCDF with provenance),
``validate`` (argument checks), ``registry`` and ``names`` (the registries' names,
importable without numba or py-pde), ``version``.

Nothing here imports a model or the application layer (``pyproject.toml``'s
import-linter contract).
"""
