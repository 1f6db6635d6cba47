r"""Full nonlinear granular Navier-Stokes equations in the theta-rescaled frame (py-pde).

Non-dimensionalisation
----------------------
Lengths are in the scaled unit ``l`` of eq. (3.1) (one mean free path is
:func:`ns_granular.units.l_per_lambda` of them), time is the scaled time ``s`` of
eq. (3.2).  The fields are the density over the mean density, :math:`\tilde n = n/n_H`,
the temperature over the instantaneous mean temperature :math:`\theta(s)`,
:math:`\tilde T = T/\theta`, and the flow velocity over the thermal velocity,
:math:`\tilde u = u/\sqrt{\theta/m}`.  :math:`\beta(s) = d\ln\theta/ds` is fixed by the
constraint :math:`\langle\tilde n\tilde T\rangle = 1`.  In this frame the HCS
(:math:`\tilde n = \tilde T = 1, \tilde u = 0, \beta = -2\zeta^*`) and the free shear
state are steady states.

Discretisation
--------------
Second-order finite differences on a periodic, cell-centred Cartesian grid.  Fluxes of
mass use central differences, so the total mass is conserved to round-off.  Every
second-derivative term (viscous stress along its own direction, heat conduction) uses
the compact three-point stencil with face-averaged coefficients, so that no grid mode
is left without physical damping (a wide stencil leaves the Nyquist mode undamped, and
every undamped velocity mode grows at :math:`-\beta/2 > 0` in this frame).  Mixed
derivatives are central-central.

Central differences on a collocated grid leave the odd-even ("checkerboard") pressure
mode without any restoring force: the central gradient of a checkerboard is zero, so
steady states would form a family with arbitrary checkerboard pressure.  As in
Rhie-Chow interpolation, the continuity equation gets the term
:math:`\tau_p\,[L_c p - L_w p]`, with :math:`L_c` the compact and :math:`L_w` the wide
(2h) Laplacian along each axis and :math:`p = \tilde n\tilde T`: it is
:math:`-\tau_p h^2\partial_x^4 p/4 + O(h^4)` for smooth fields (the scheme stays
second order and conservative) and damps the checkerboard at rate
:math:`4\tau_p/h^2`.

Two constraints are kept from drifting at the level of the semi-discrete equations,
with a relaxation rate ``r``: :math:`\beta` is chosen so that
:math:`d\langle\tilde n\tilde T\rangle/ds = -r(\langle\tilde n\tilde T\rangle - 1)`
exactly, and a uniform acceleration is added so that
:math:`d\langle\tilde n\tilde u\rangle/ds = -r\langle\tilde n\tilde u\rangle`.  Both
terms vanish on the constraint manifold, so steady states are those of the equations.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numba as nb
import numpy as np
from numpy.typing import NDArray
from pde import CartesianGrid, FieldCollection, PDEBase
from pde.grids.base import GridBase

from ns_granular._validate import check_alpha, check_dim, check_positive
from ns_granular.transport import TransportCoefficients, transport_coefficients

__all__ = [
    "FIELD_NAMES",
    "GranularNS1D",
    "GranularNS2D",
    "GranularNavierStokes",
    "make_grid",
]

#: Coefficient of the pressure-smoothing term in the continuity equation (scaled units).
PRESSURE_SMOOTHING = 1.0

#: Order of the fields in the state :class:`~pde.FieldCollection`.
FIELD_NAMES = ("n", "ux", "uy", "T")


def make_grid(l_M: float, n_points: int, grid_dim: int) -> CartesianGrid:
    """Periodic grid of side ``l_M`` (scaled units) with ``n_points`` cells per side.

    Parameters
    ----------
    l_M
        Box side in scaled units ``l``.
    n_points
        Cells per side, at least 8.
    grid_dim
        1 (gradients along x only) or 2 (square box).
    """
    check_positive(l_M, "l_M")
    if int(n_points) != n_points or n_points < 8:
        msg = f"grid must have at least 8 cells per side, got {n_points!r}"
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
    ``n, ux, uy, T`` (see :data:`FIELD_NAMES`).

    Parameters
    ----------
    alpha
        Coefficient of restitution in (0, 1].
    dim
        Dimension of the gas entering the coefficients, 2 or 3.
    coefficients
        Name of the transport-coefficient set (``"granular"`` or ``"elastic"``).
    relaxation_rate
        Rate ``r`` (per unit s) at which drifts of the constraints are relaxed.
    pressure_smoothing
        Coefficient :math:`\tau_p` of the pressure-smoothing term (module docstring).
    """

    grid_dim: ClassVar[int] = 1
    explicit_time_dependence = False
    complex_valued = False

    def __init__(
        self,
        alpha: float,
        dim: int,
        *,
        coefficients: str = "granular",
        relaxation_rate: float = 1.0,
        pressure_smoothing: float = PRESSURE_SMOOTHING,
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
        self.relaxation_rate = check_positive(relaxation_rate, "relaxation_rate")
        if not (np.isfinite(pressure_smoothing) and pressure_smoothing >= 0):
            msg = f"pressure_smoothing must be >= 0, got {pressure_smoothing!r}"
            raise ValueError(msg)
        self.pressure_smoothing = float(pressure_smoothing)

    # ------------------------------------------------------------------ helpers
    def _params(self) -> tuple[float, ...]:
        c = self.coefficients
        return (
            float(self.dim),
            c.zeta_star,
            c.eta_star / 2,
            c.kappa_star,
            c.mu_star,
            (self.dim + 2) / (2 * (self.dim - 1)),
            self.relaxation_rate,
            self.pressure_smoothing,
        )

    def check_state(self, state: FieldCollection) -> None:
        """Raise if ``state`` does not fit this model (fields, grid, periodicity)."""
        if not isinstance(state, FieldCollection) or len(state) != len(FIELD_NAMES):
            msg = f"state must be a FieldCollection of the fields {FIELD_NAMES}"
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

    def _spacing(self, grid: GridBase) -> tuple[float, float]:
        hx = float(grid.discretization[0])
        hy = float(grid.discretization[1]) if grid.dim == 2 else 1.0
        return hx, hy

    @staticmethod
    def _as_3d(data: NDArray[Any]) -> NDArray[Any]:
        """View state data as (4, Nx, Ny); 1D grids get Ny = 1 (y-derivatives vanish)."""
        return data.reshape(data.shape[0], data.shape[1], -1)

    # ------------------------------------------------------------------ numpy
    def rates_numpy(self, state: FieldCollection) -> tuple[NDArray[Any], float]:
        """Reference right-hand side in plain numpy; returns (rate data, beta)."""
        self.check_state(state)
        hx, hy = self._spacing(state.grid)
        data = state.data
        d, zeta, eh_c, kap, mu, heat, r, tau_p = self._params()
        n, ux, uy, T = self._as_3d(data)

        def sx(f: NDArray[Any], k: int) -> NDArray[Any]:
            return np.roll(f, -k, axis=0)

        def sy(f: NDArray[Any], k: int) -> NDArray[Any]:
            return np.roll(f, -k, axis=1)

        def dx(f: NDArray[Any]) -> NDArray[Any]:
            return (sx(f, 1) - sx(f, -1)) / (2 * hx)

        def dy(f: NDArray[Any]) -> NDArray[Any]:
            return (sy(f, 1) - sy(f, -1)) / (2 * hy)

        def lxx(a: NDArray[Any], f: NDArray[Any]) -> NDArray[Any]:
            ap, am = (a + sx(a, 1)) / 2, (a + sx(a, -1)) / 2
            return (ap * (sx(f, 1) - f) - am * (f - sx(f, -1))) / hx**2

        def lyy(a: NDArray[Any], f: NDArray[Any]) -> NDArray[Any]:
            ap, am = (a + sy(a, 1)) / 2, (a + sy(a, -1)) / 2
            return (ap * (sy(f, 1) - f) - am * (f - sy(f, -1))) / hy**2

        sq = np.sqrt(T)
        eh = eh_c * sq
        p = n * T
        one = np.ones_like(p)
        dxux, dyux, dxuy, dyuy = dx(ux), dy(ux), dx(uy), dy(uy)
        div = dxux + dyuy
        rate_n = -dx(n * ux) - dy(n * uy)
        # pressure smoothing (Rhie-Chow type): compact minus wide Laplacian of p, O(h^2)
        rate_n += tau_p * (lxx(one, p) - (sx(p, 2) - 2 * p + sx(p, -2)) / (4 * hx**2))
        rate_n += tau_p * (lyy(one, p) - (sy(p, 2) - 2 * p + sy(p, -2)) / (4 * hy**2))
        div_px = (
            dx(p)
            - (2 - 2 / d) * lxx(eh, ux)
            + (2 / d) * dx(eh * dyuy)
            - lyy(eh, ux)
            - dy(eh * dxuy)
        )
        div_py = (
            dy(p)
            - (2 - 2 / d) * lyy(eh, uy)
            + (2 / d) * dy(eh * dxux)
            - lxx(eh, uy)
            - dx(eh * dyux)
        )
        rate_ux = -(ux * dxux + uy * dyux) - div_px / n
        rate_uy = -(ux * dxuy + uy * dyuy) - div_py / n
        phi = eh * (2 * dxux**2 + 2 * dyuy**2 + (dxuy + dyux) ** 2 - (2 / d) * div**2)
        kh = kap * sq
        mh = mu * T * sq / n
        div_q = -lxx(kh, T) - lyy(kh, T) - lxx(mh, n) - lyy(mh, n)
        rate_T = (
            -(ux * dx(T) + uy * dy(T))
            - 2 * zeta * n * T * sq
            - (2 / (d * n)) * (p * div - phi)
            - heat * div_q / n
        )
        mean_nT = p.mean()
        beta = (float((T * rate_n + n * rate_T).mean()) + r * (mean_nT - 1)) / mean_nT
        rate_T -= beta * T
        rate_ux -= beta / 2 * ux
        rate_uy -= beta / 2 * uy
        mean_n = n.mean()
        rate_ux -= (r * (n * ux).mean() + (ux * rate_n + n * rate_ux).mean()) / mean_n
        rate_uy -= (r * (n * uy).mean() + (uy * rate_n + n * rate_uy).mean()) / mean_n
        out = np.stack([rate_n, rate_ux, rate_uy, rate_T]).reshape(data.shape)
        return out, float(beta)

    def evolution_rate(self, state: FieldCollection, t: float = 0) -> FieldCollection:  # type: ignore[override]
        """Numpy reference right-hand side (py-pde interface)."""
        rate, _ = self.rates_numpy(state)
        out = state.copy(label="evolution rate")
        out.data[...] = rate
        return out

    def beta(self, state: FieldCollection) -> float:
        r""":math:`\beta = d\ln\theta/ds` at ``state`` (constraint-relaxed, see module doc)."""
        return self.rates_numpy(state)[1]

    # ------------------------------------------------------------------ numba
    def make_evolution_rate(self, state: FieldCollection, backend: Any = None) -> Any:
        """Compiled right-hand side ``rhs(state_data, t)`` (py-pde numba backend)."""
        return self.make_compiled(state)[0]

    def make_compiled(self, state: FieldCollection) -> tuple[Any, Any]:
        """Compiled ``rhs(state_data, t)`` and ``beta(state_data)`` for this grid."""
        self.check_state(state)
        hx, hy = self._spacing(state.grid)
        params = np.array(self._params())
        nx = state.data.shape[1]
        ny = state.data.shape[2] if state.data.ndim == 3 else 1
        kernel = _rhs_kernel

        @nb.njit
        def pde_rhs(state_data: NDArray[Any], t: float = 0.0) -> NDArray[Any]:
            data = np.ascontiguousarray(state_data)
            out = np.empty(data.shape)
            kernel(data.reshape((4, nx, ny)), out.reshape((4, nx, ny)), hx, hy, params)
            return out

        @nb.njit
        def beta(state_data: NDArray[Any]) -> float:
            data = np.ascontiguousarray(state_data)
            out = np.empty((4, nx, ny))
            return kernel(data.reshape((4, nx, ny)), out, hx, hy, params)

        return pde_rhs, beta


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
        relaxation_rate: float = 1.0,
        pressure_smoothing: float = PRESSURE_SMOOTHING,
    ) -> None:
        if dim != 2:
            msg = f"the 2D model describes hard disks: dim must be 2, got {dim!r}"
            raise ValueError(msg)
        super().__init__(
            alpha,
            dim,
            coefficients=coefficients,
            relaxation_rate=relaxation_rate,
            pressure_smoothing=pressure_smoothing,
        )


@nb.njit(cache=True, fastmath=False)
def _rhs_kernel(
    data: NDArray[Any],
    out: NDArray[Any],
    hx: float,
    hy: float,
    params: NDArray[Any],
) -> float:
    """Compiled right-hand side on (4, Nx, Ny) data; writes ``out`` and returns beta."""
    d, zeta, eh_c, kap, mu, heat, r, tau_p = (
        params[0],
        params[1],
        params[2],
        params[3],
        params[4],
        params[5],
        params[6],
        params[7],
    )
    nx, ny = data.shape[1], data.shape[2]
    n = data[0]
    ux = data[1]
    uy = data[2]
    T = data[3]
    eh = np.empty((nx, ny))
    kh = np.empty((nx, ny))
    mh = np.empty((nx, ny))
    dxux = np.empty((nx, ny))
    dyux = np.empty((nx, ny))
    dxuy = np.empty((nx, ny))
    dyuy = np.empty((nx, ny))
    p = np.empty((nx, ny))
    ihx2 = 1.0 / (2.0 * hx)
    ihy2 = 1.0 / (2.0 * hy)
    ihxx = 1.0 / (hx * hx)
    ihyy = 1.0 / (hy * hy)
    for i in range(nx):
        ip = i + 1 if i + 1 < nx else 0
        im = i - 1 if i > 0 else nx - 1
        for j in range(ny):
            jp = j + 1 if j + 1 < ny else 0
            jm = j - 1 if j > 0 else ny - 1
            sq = math.sqrt(T[i, j])
            eh[i, j] = eh_c * sq
            kh[i, j] = kap * sq
            mh[i, j] = mu * T[i, j] * sq / n[i, j]
            p[i, j] = n[i, j] * T[i, j]
            dxux[i, j] = (ux[ip, j] - ux[im, j]) * ihx2
            dyux[i, j] = (ux[i, jp] - ux[i, jm]) * ihy2
            dxuy[i, j] = (uy[ip, j] - uy[im, j]) * ihx2
            dyuy[i, j] = (uy[i, jp] - uy[i, jm]) * ihy2
    c_ii = 2.0 - 2.0 / d
    s_nT = 0.0
    s_n = 0.0
    s_b = 0.0
    for i in range(nx):
        ip = i + 1 if i + 1 < nx else 0
        im = i - 1 if i > 0 else nx - 1
        for j in range(ny):
            jp = j + 1 if j + 1 < ny else 0
            jm = j - 1 if j > 0 else ny - 1
            ni = n[i, j]
            ti = T[i, j]
            rn = (
                -(n[ip, j] * ux[ip, j] - n[im, j] * ux[im, j]) * ihx2
                - (n[i, jp] * uy[i, jp] - n[i, jm] * uy[i, jm]) * ihy2
            )
            # pressure smoothing: compact minus wide Laplacian of p along x and y
            ip2 = ip + 1 if ip + 1 < nx else 0
            im2 = im - 1 if im > 0 else nx - 1
            jp2 = jp + 1 if jp + 1 < ny else 0
            jm2 = jm - 1 if jm > 0 else ny - 1
            pc = p[i, j]
            rn += tau_p * (
                (p[ip, j] - 2.0 * pc + p[im, j]) * ihxx
                - (p[ip2, j] - 2.0 * pc + p[im2, j]) * 0.25 * ihxx
                + (p[i, jp] - 2.0 * pc + p[i, jm]) * ihyy
                - (p[i, jp2] - 2.0 * pc + p[i, jm2]) * 0.25 * ihyy
            )
            # face-averaged coefficients
            exp_ = 0.5 * (eh[i, j] + eh[ip, j])
            exm = 0.5 * (eh[i, j] + eh[im, j])
            eyp = 0.5 * (eh[i, j] + eh[i, jp])
            eym = 0.5 * (eh[i, j] + eh[i, jm])
            lxx_ux = (exp_ * (ux[ip, j] - ux[i, j]) - exm * (ux[i, j] - ux[im, j])) * ihxx
            lyy_ux = (eyp * (ux[i, jp] - ux[i, j]) - eym * (ux[i, j] - ux[i, jm])) * ihyy
            lxx_uy = (exp_ * (uy[ip, j] - uy[i, j]) - exm * (uy[i, j] - uy[im, j])) * ihxx
            lyy_uy = (eyp * (uy[i, jp] - uy[i, j]) - eym * (uy[i, j] - uy[i, jm])) * ihyy
            dxp = (p[ip, j] - p[im, j]) * ihx2
            dyp = (p[i, jp] - p[i, jm]) * ihy2
            div_px = (
                dxp
                - c_ii * lxx_ux
                + (2.0 / d) * (eh[ip, j] * dyuy[ip, j] - eh[im, j] * dyuy[im, j]) * ihx2
                - lyy_ux
                - (eh[i, jp] * dxuy[i, jp] - eh[i, jm] * dxuy[i, jm]) * ihy2
            )
            div_py = (
                dyp
                - c_ii * lyy_uy
                + (2.0 / d) * (eh[i, jp] * dxux[i, jp] - eh[i, jm] * dxux[i, jm]) * ihy2
                - lxx_uy
                - (eh[ip, j] * dyux[ip, j] - eh[im, j] * dyux[im, j]) * ihx2
            )
            rux = -(ux[i, j] * dxux[i, j] + uy[i, j] * dyux[i, j]) - div_px / ni
            ruy = -(ux[i, j] * dxuy[i, j] + uy[i, j] * dyuy[i, j]) - div_py / ni
            div = dxux[i, j] + dyuy[i, j]
            shear = dxuy[i, j] + dyux[i, j]
            phi = eh[i, j] * (
                2.0 * dxux[i, j] ** 2 + 2.0 * dyuy[i, j] ** 2 + shear**2 - (2.0 / d) * div**2
            )
            kxp = 0.5 * (kh[i, j] + kh[ip, j])
            kxm = 0.5 * (kh[i, j] + kh[im, j])
            kyp = 0.5 * (kh[i, j] + kh[i, jp])
            kym = 0.5 * (kh[i, j] + kh[i, jm])
            mxp = 0.5 * (mh[i, j] + mh[ip, j])
            mxm = 0.5 * (mh[i, j] + mh[im, j])
            myp = 0.5 * (mh[i, j] + mh[i, jp])
            mym = 0.5 * (mh[i, j] + mh[i, jm])
            div_q = -(
                (kxp * (T[ip, j] - ti) - kxm * (ti - T[im, j])) * ihxx
                + (kyp * (T[i, jp] - ti) - kym * (ti - T[i, jm])) * ihyy
                + (mxp * (n[ip, j] - ni) - mxm * (ni - n[im, j])) * ihxx
                + (myp * (n[i, jp] - ni) - mym * (ni - n[i, jm])) * ihyy
            )
            dxT = (T[ip, j] - T[im, j]) * ihx2
            dyT = (T[i, jp] - T[i, jm]) * ihy2
            rT = (
                -(ux[i, j] * dxT + uy[i, j] * dyT)
                - 2.0 * zeta * ni * ti * math.sqrt(ti)
                - (2.0 / (d * ni)) * (ni * ti * div - phi)
                - heat * div_q / ni
            )
            out[0, i, j] = rn
            out[1, i, j] = rux
            out[2, i, j] = ruy
            out[3, i, j] = rT
            s_nT += ni * ti
            s_n += ni
            s_b += ti * rn + ni * rT
    cells = nx * ny
    mean_nT = s_nT / cells
    beta = (s_b / cells + r * (mean_nT - 1.0)) / mean_nT
    # momentum: apply -beta/2 u, then the uniform correction
    s_mx = 0.0
    s_my = 0.0
    s_px = 0.0
    s_py = 0.0
    for i in range(nx):
        for j in range(ny):
            out[3, i, j] -= beta * T[i, j]
            out[1, i, j] -= 0.5 * beta * ux[i, j]
            out[2, i, j] -= 0.5 * beta * uy[i, j]
            s_px += n[i, j] * ux[i, j]
            s_py += n[i, j] * uy[i, j]
            s_mx += ux[i, j] * out[0, i, j] + n[i, j] * out[1, i, j]
            s_my += uy[i, j] * out[0, i, j] + n[i, j] * out[2, i, j]
    mean_n = s_n / cells
    cx = (r * s_px / cells + s_mx / cells) / mean_n
    cy = (r * s_py / cells + s_my / cells) / mean_n
    for i in range(nx):
        for j in range(ny):
            out[1, i, j] -= cx
            out[2, i, j] -= cy
    return beta
