r"""Full nonlinear granular Navier-Stokes equations in the theta-rescaled frame (py-pde).

Units and frame
---------------
Lengths are in the scaled unit ``l`` of eq. (3.1) (one mean free path is
:func:`ns_granular.core.units.l_per_lambda` of them), time is the scaled time ``s`` of
eq. (3.2).  The fields are the density over the mean density, :math:`\tilde n = n/n_H`,
the temperature over the instantaneous mean temperature :math:`\theta(s)`,
:math:`\tilde T = T/\theta`, and the flow velocity over the thermal velocity,
:math:`\tilde u = u/\sqrt{\theta/m}`.  :math:`\beta(s) = d\ln\theta/ds` is fixed by the
constraint :math:`\langle\tilde n\tilde T\rangle = 1`.  In this frame the HCS
(:math:`\tilde n = \tilde T = 1, \tilde u = 0, \beta = -2\zeta^*`) and the free shear
state are steady states.

Discretisation
--------------
The periodic box is discretised by a scheme of :data:`ns_granular.navier_stokes.schemes.SCHEMES`:
``fd2`` (second-order finite differences) or ``spectral``
(Fourier collocation, exponential convergence).  The fd2
scheme uses compact three-point stencils with face-averaged coefficients for every
second derivative, so that no grid mode is left without physical damping (every
undamped velocity mode grows at :math:`-\beta/2 > 0` in this frame), and a
Rhie-Chow-type pressure smoothing :math:`\tau_p\,[L_c p - L_w p]` in the continuity
equation, :math:`-\tau_p h^2\partial_x^4 p/4 + O(h^4)` for smooth fields, that removes
the odd-even pressure mode of collocated central differences.  The spectral schemes
need neither: with an odd number of points the spectral derivative has no kernel but
the constants.

Two constraints are kept from drifting at the level of the semi-discrete equations,
with a relaxation rate ``r``: :math:`\beta` is chosen so that
:math:`d\langle\tilde n\tilde T\rangle/ds = -r(\langle\tilde n\tilde T\rangle - 1)`
exactly, and a uniform acceleration is added so that
:math:`d\langle\tilde n\tilde u\rangle/ds = -r\langle\tilde n\tilde u\rangle`.  Both
terms vanish on the constraint manifold, so steady states are those of the equations.

Public kernel API
-----------------
:meth:`GranularNavierStokes.kernel_params` and ``GranularNavierStokes.scheme``
(whose ``kernel(data, out, lx, ly, params) -> beta`` works on raw ``(4, Nx, Ny)``
arrays for any box size) are what other modules (the Newton solver) build on;
:meth:`GranularNavierStokes.rates` is the numpy reference on raw arrays.
"""

from __future__ import annotations

import functools
from typing import Any, ClassVar

import numba as nb
import numpy as np
from numpy.typing import NDArray
from pde import CartesianGrid, FieldCollection, PDEBase
from pde.grids.base import GridBase

from ns_granular.core.names import GEOMETRY_NAMES
from ns_granular.core.observables import FIELD_NAMES
from ns_granular.core.registry import registry
from ns_granular.core.transport import TransportCoefficients, transport_coefficients
from ns_granular.core.validate import check_alpha, check_dim, check_positive
from ns_granular.navier_stokes.schemes import Scheme, get_scheme

__all__ = [
    "FIELD_NAMES",
    "GEOMETRIES",
    "GranularNS1D",
    "GranularNS2D",
    "GranularNavierStokes",
    "make_grid",
]


def make_grid(l_M: float, n_points: int, grid_dim: int) -> CartesianGrid:
    """Periodic grid of side ``l_M`` (scaled units) with ``n_points`` cells per side.

    Parameters
    ----------
    l_M
        Box side in scaled units ``l``.
    n_points
        Cells per side, an integer of at least 8.
    grid_dim
        1 (gradients along x only) or 2 (square box).
    """
    check_positive(l_M, "l_M")
    if isinstance(n_points, bool) or int(n_points) != n_points or n_points < 8:
        msg = f"grid must be an integer of at least 8 cells per side, got {n_points!r}"
        raise ValueError(msg)
    if grid_dim not in (1, 2):
        msg = f"grid_dim must be 1 or 2, got {grid_dim!r}"
        raise ValueError(msg)
    bounds = [(0.0, float(l_M))] * grid_dim
    return CartesianGrid(bounds, [int(n_points)] * grid_dim, periodic=True)


class GranularNavierStokes(PDEBase):
    r"""Granular Navier-Stokes equations of a dilute gas in the theta-rescaled frame.

    .. math::
        \partial_s\tilde n &= -\nabla\cdot(\tilde n\tilde u), \\
        \partial_s\tilde u &= -(\tilde u\cdot\nabla)\tilde u - \frac{\beta}{2}\tilde u
            - \frac{1}{\tilde n}\nabla\cdot\tilde P, \\
        \partial_s\tilde T &= -\tilde u\cdot\nabla\tilde T - \beta\tilde T
            - 2\zeta^*\tilde n\tilde T^{3/2} - \frac{2}{d\tilde n}\tilde P:\nabla\tilde u
            - \frac{d+2}{2(d-1)\tilde n}\nabla\cdot\tilde q, \\
        \tilde P &= \tilde n\tilde T\,I - \frac{\eta^*}{2}\sqrt{\tilde T}
            \left(\nabla\tilde u + \nabla\tilde u^T - \tfrac{2}{d}(\nabla\cdot\tilde u) I\right),
            \\
        \tilde q &= -\kappa^*\sqrt{\tilde T}\,\nabla\tilde T
            - \mu^*\tilde T^{3/2}\,\nabla\tilde n/\tilde n ,

    with :math:`\zeta^{(2)} = 0` and :math:`\beta` from :math:`\langle\tilde n\tilde
    T\rangle = 1`.  The state is a :class:`~pde.FieldCollection` of four scalar fields
    ``n, ux, uy, T`` (see :attr:`field_names`).

    Parameters
    ----------
    alpha
        Coefficient of restitution in (0, 1].
    dim
        Dimension of the gas entering the coefficients, 2 or 3.
    coefficients
        Name of the transport-coefficient set (``"granular"`` or ``"elastic"``).
    scheme
        Spatial discretisation, a name in :data:`ns_granular.navier_stokes.schemes.SCHEMES`.
    relaxation_rate
        Rate ``r`` (per unit s) at which drifts of the constraints are relaxed.
    pressure_smoothing
        Coefficient :math:`\tau_p` of the pressure-smoothing term of the ``fd2`` scheme
        (module docstring); ``None`` takes the scheme's default.  The spectral schemes
        have no odd-even mode and accept only zero.
    """

    grid_dim: ClassVar[int] = 1
    #: The field layout of the state, in order.
    field_names: ClassVar[tuple[str, ...]] = FIELD_NAMES
    explicit_time_dependence = False
    complex_valued = False

    def __init__(
        self,
        alpha: float,
        dim: int,
        *,
        coefficients: str = "granular",
        scheme: str,
        relaxation_rate: float = 1.0,
        pressure_smoothing: float | None = None,
    ) -> None:
        super().__init__()
        a, scalar = check_alpha(alpha)
        if not scalar:
            msg = f"alpha must be a scalar, got shape {a.shape}"
            raise ValueError(msg)
        self.alpha = float(a)
        self.dim = check_dim(dim)
        self.coefficients: TransportCoefficients = transport_coefficients(
            self.alpha, self.dim, model=coefficients
        )
        self.scheme: Scheme = get_scheme(scheme)
        self.relaxation_rate = check_positive(relaxation_rate, "relaxation_rate")
        tau_p = self.scheme.pressure_smoothing if pressure_smoothing is None else pressure_smoothing
        if not (np.isfinite(tau_p) and tau_p >= 0):
            msg = f"pressure_smoothing must be >= 0, got {pressure_smoothing!r}"
            raise ValueError(msg)
        if self.scheme.pressure_smoothing == 0 and tau_p != 0:
            msg = (
                f"the {scheme!r} scheme has no odd-even mode and takes no pressure "
                f"smoothing; got pressure_smoothing = {pressure_smoothing!r}, leave it unset"
            )
            raise ValueError(msg)
        self.pressure_smoothing = float(tau_p)

    # ------------------------------------------------------------------ public kernel API
    def kernel_params(self) -> NDArray[np.float64]:
        """Parameter array of the scheme kernels (see :mod:`ns_granular.navier_stokes.schemes`)."""
        c = self.coefficients
        return np.array(
            [
                float(self.dim),
                c.zeta_star,
                c.eta_star / 2,
                c.kappa_star,
                c.mu_star,
                (self.dim + 2) / (2 * (self.dim - 1)),
                self.relaxation_rate,
                self.pressure_smoothing,
            ]
        )

    def rates(self, data: NDArray[Any], lengths: tuple[float, float]) -> tuple[NDArray[Any], float]:
        """Numpy reference rate and beta of raw ``(4, Nx, Ny)`` data in a box ``lengths``."""
        return self.scheme.reference(np.asarray(data, float), *lengths, self.kernel_params())

    def x_derivative(self, data: NDArray[Any], lx: float) -> NDArray[Any]:
        """The scheme's derivative along x of raw ``(4, Nx, Ny)`` data (the translation mode)."""
        if self.scheme.order == 2:
            return (np.roll(data, -1, axis=1) - np.roll(data, 1, axis=1)) * (
                data.shape[1] / (2 * lx)
            )
        q = np.fft.rfftfreq(data.shape[1], d=1.0 / data.shape[1])
        k = 2 * np.pi / lx * q
        if data.shape[1] % 2 == 0:
            k[-1] = 0.0
        return np.fft.irfft(np.fft.rfft(data, axis=1) * (1j * k)[:, None], data.shape[1], axis=1)

    # ------------------------------------------------------------------ py-pde interface
    def check_state(self, state: FieldCollection) -> None:
        """Raise if ``state`` does not fit this model (fields, grid, periodicity)."""
        if not isinstance(state, FieldCollection) or len(state) != len(self.field_names):
            msg = f"state must be a FieldCollection of the fields {self.field_names}"
            raise ValueError(msg)
        grid = state.grid
        if not isinstance(grid, CartesianGrid) or grid.dim != self.grid_dim:
            msg = (
                f"{type(self).__name__} needs a {self.grid_dim}D CartesianGrid, "
                f"got {grid!r}; build one with make_grid(l_M, N, {self.grid_dim})"
            )
            raise ValueError(msg)
        if not all(grid.periodic):
            msg = "the grid must be periodic along every axis"
            raise ValueError(msg)
        for points in grid.shape:
            self.scheme.check_points(points)

    @staticmethod
    def lengths(grid: GridBase) -> tuple[float, float]:
        """Box side along x and y (y = 1 for a 1D grid, where nothing depends on y)."""
        lx = float(grid.axes_bounds[0][1] - grid.axes_bounds[0][0])
        ly = float(grid.axes_bounds[1][1] - grid.axes_bounds[1][0]) if grid.dim == 2 else 1.0
        return lx, ly

    @staticmethod
    def _as_3d(data: NDArray[Any]) -> NDArray[Any]:
        """View state data as (4, Nx, Ny); 1D grids get Ny = 1 (y-derivatives vanish)."""
        return data.reshape(data.shape[0], data.shape[1], -1)

    def rates_numpy(self, state: FieldCollection) -> tuple[NDArray[Any], float]:
        """Reference right-hand side in plain numpy; returns (rate data, beta)."""
        self.check_state(state)
        rate, beta = self.rates(self._as_3d(state.data), self.lengths(state.grid))
        return rate.reshape(state.data.shape), beta

    def evolution_rate(self, state: FieldCollection, t: float = 0) -> FieldCollection:  # type: ignore[override]
        """Numpy reference right-hand side (py-pde interface)."""
        rate, _ = self.rates_numpy(state)
        out = state.copy(label="evolution rate")
        out.data[...] = rate
        return out

    def beta(self, state: FieldCollection) -> float:
        r""":math:`\beta = d\ln\theta/ds` at ``state`` (constraint-relaxed, see module doc)."""
        return self.rates_numpy(state)[1]

    def make_evolution_rate(self, state: FieldCollection, backend: Any = None) -> Any:
        """Compiled right-hand side ``rhs(state_data, t)`` for py-pde's own numba solvers
        (the adaptive, implicit and scipy ones; the fixed-step ones of
        :mod:`ns_granular.navier_stokes.stepping` call the scheme kernel directly)."""
        self.check_state(state)
        shape, lx, ly, params = self.kernel_args(state)
        return _compiled_rhs(self.scheme.kernel, shape, lx, ly, tuple(params.tolist()))

    def kernel_args(
        self, state: FieldCollection
    ) -> tuple[tuple[int, int, int], float, float, NDArray[np.float64]]:
        """The scheme kernel's arguments for ``state``'s grid: the ``(4, Nx, Ny)`` shape
        its data are viewed in, the box sides and :meth:`kernel_params`."""
        lx, ly = self.lengths(state.grid)
        nx = state.data.shape[1]
        ny = state.data.shape[2] if state.data.ndim == 3 else 1
        return (4, nx, ny), lx, ly, self.kernel_params()

    def make_rate_functions(self, state: FieldCollection) -> tuple[Any, Any]:
        """``rhs(state_data, t)`` and ``beta(state_data)`` for this grid: Python calls of
        the scheme's cached kernel, so that a new scene compiles nothing."""
        self.check_state(state)
        kernel = self.scheme.kernel
        shape, lx, ly, params = self.kernel_args(state)

        def rate_and_beta(state_data: NDArray[Any]) -> tuple[NDArray[Any], float]:
            out = np.empty(shape)
            beta = kernel(np.ascontiguousarray(state_data).reshape(shape), out, lx, ly, params)
            return out, float(beta)

        def rhs(state_data: NDArray[Any], t: float = 0.0) -> NDArray[Any]:
            return rate_and_beta(state_data)[0].reshape(np.shape(state_data))

        def beta(state_data: NDArray[Any]) -> float:
            return rate_and_beta(state_data)[1]

        return rhs, beta


#: Compiled right-hand sides for py-pde's solvers, kept per process.
COMPILED_CACHE_SIZE = 16


@functools.lru_cache(maxsize=COMPILED_CACHE_SIZE)
def _compiled_rhs(
    kernel: Any, shape: tuple[int, int, int], lx: float, ly: float, params: tuple[float, ...]
) -> Any:
    """The jitted ``rhs`` of :meth:`GranularNavierStokes.make_evolution_rate`, one per
    kernel, grid shape, box and parameters: numba freezes the captured values as
    constants, so a new closure costs a full compilation and an equal one need not."""
    values = np.array(params)

    @nb.njit
    def pde_rhs(state_data: NDArray[Any], t: float = 0.0) -> NDArray[Any]:
        data = np.ascontiguousarray(state_data)
        out = np.empty(shape)
        kernel(data.reshape(shape), out, lx, ly, values)
        return out.reshape(state_data.shape)

    return pde_rhs


class GranularNS1D(GranularNavierStokes):
    """1D model: gradients along x only; both u_x and u_y are kept, d = 2 or 3."""

    grid_dim = 1


class GranularNS2D(GranularNavierStokes):
    """2D model of hard disks (d = 2) on a periodic square box."""

    grid_dim = 2

    def __init__(
        self,
        alpha: float,
        dim: int = 2,
        *,
        coefficients: str = "granular",
        scheme: str,
        relaxation_rate: float = 1.0,
        pressure_smoothing: float | None = None,
    ) -> None:
        if dim != 2:
            msg = f"the 2D model describes hard disks: dim must be 2, got {dim!r}"
            raise ValueError(msg)
        super().__init__(
            alpha,
            dim,
            coefficients=coefficients,
            scheme=scheme,
            relaxation_rate=relaxation_rate,
            pressure_smoothing=pressure_smoothing,
        )


#: PDE geometries by name: ``1d`` (profiles along x) and ``2d`` (square box).
GEOMETRIES: dict[str, type[GranularNavierStokes]] = registry(
    "geometry", GEOMETRY_NAMES, {"1d": GranularNS1D, "2d": GranularNS2D}
)
