"""The granular Navier-Stokes models: the PDE, its time integration, Newton and continuation.

``schemes`` (spatial discretisations), ``pde`` (the rescaled equations on py-pde grids),
``trackers``, ``evolve`` (time integration), ``problem`` (the discrete steady problem),
``closures`` (normal-stress rheologies), ``shear_state`` (the one post-processing of a
converged 1D state), ``newton`` (the steady solve), ``continuation`` (the branch in
L/L_c).  Built on :mod:`ns_granular.core` only; independent of :mod:`dsmc`.
"""
