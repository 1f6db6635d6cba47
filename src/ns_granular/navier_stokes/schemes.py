r"""Spatial discretisations of the rescaled Navier-Stokes equations on the periodic box.

Every scheme evaluates the same equations
(:class:`ns_granular.navier_stokes.pde.GranularNavierStokes`) on ``(4, Nx, Ny)`` arrays
of the fields ``n, ux, uy, T`` at the cell centres of a periodic box of side ``lx`` by
``ly`` (scaled length ``l``; a 1D profile has ``Ny = 1`` and no y-dependence).  Each has

* a numba kernel ``kernel(data, out, lx, ly, params) -> beta`` that writes the
  evolution rate into ``out`` and returns :math:`\beta = d\ln\theta/ds`, and
* a numpy reference ``reference(data, lx, ly, params) -> (rate, beta)``, written
  independently (array operations instead of loops or explicit transforms), which the
  tests hold the kernel to.

``params`` is the array of :meth:`ns_granular.navier_stokes.pde.GranularNavierStokes.kernel_params`:
``(d, zeta*, eta*/2, kappa*, mu*, (d+2)/(2(d-1)), r, tau_p)``.

Schemes (:data:`SCHEMES`)
-------------------------
``fd2``
    Second-order finite differences: flux-form continuity, compact three-point stencils
    with face-averaged coefficients for every second derivative, and a Rhie-Chow-type
    pressure smoothing :math:`\tau_p (L_c p - L_w p)` in the continuity equation that
    removes the odd-even pressure mode (see :mod:`ns_granular.navier_stokes.pde`).
``spectral``
    Fourier collocation: every derivative is exact for the trigonometric interpolant,
    :math:`\partial_x f = \mathcal F^{-1}[i k \hat f]`, applied in conservation form
    (:math:`\partial_x(\eta\,\partial_x u)` etc.).  With an odd number of points the
    derivative has no kernel but the constants, so there is no odd-even mode and no
    smoothing term.  Errors decay exponentially with the number of points for the
    smooth fields of this problem.
    The kernel applies dense differentiation matrices (``_dmatrix``); the numpy
    reference uses FFTs, so the two are independent implementations.  No dealiasing:
    the fields are smooth and viscously damped, so aliasing errors decay as fast as
    the truncation error (the benchmarks page has the convergence).

The constraint terms (:math:`\beta` from :math:`d\langle\tilde n\tilde T\rangle/ds =
-r(\langle\tilde n\tilde T\rangle - 1)` and the uniform acceleration that relaxes the
momentum) are shared by all schemes (``_constraints``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ns_granular.core.names import SCHEME_NAMES
from ns_granular.core.registry import lookup, registry

__all__ = ["DEFAULT_SCHEME", "SCHEMES", "Scheme", "get_scheme"]

Array = NDArray[Any]

#: The default spatial scheme of every solver (exponential convergence in the points;
#: benchmarks/pde_solvers.py). The equations' constructors take the scheme explicitly.
DEFAULT_SCHEME = "spectral"


# ---------------------------------------------------------------------------- shared
@nb.njit(cache=True)
def _constraints(data: Array, out: Array, r: float) -> float:
    r"""Add :math:`-\beta T`, :math:`-\beta u/2` and the uniform acceleration; return beta."""
    n, ux, uy, T = data[0], data[1], data[2], data[3]
    nx, ny = n.shape
    s_nT = 0.0
    s_n = 0.0
    s_b = 0.0
    for i in range(nx):
        for j in range(ny):
            s_nT += n[i, j] * T[i, j]
            s_n += n[i, j]
            s_b += T[i, j] * out[0, i, j] + n[i, j] * out[3, i, j]
    cells = nx * ny
    mean_nT = s_nT / cells
    beta = (s_b / cells + r * (mean_nT - 1.0)) / mean_nT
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


def _constraints_numpy(data: Array, rate: Array, r: float) -> tuple[Array, float]:
    """Numpy version of ``_constraints`` (returns a new rate array)."""
    n, ux, uy, T = data
    rate_n, rate_ux, rate_uy, rate_T = (np.array(f) for f in rate)
    mean_nT = (n * T).mean()
    beta = (float((T * rate_n + n * rate_T).mean()) + r * (mean_nT - 1)) / mean_nT
    rate_T -= beta * T
    rate_ux -= beta / 2 * ux
    rate_uy -= beta / 2 * uy
    mean_n = n.mean()
    rate_ux -= (r * (n * ux).mean() + (ux * rate_n + n * rate_ux).mean()) / mean_n
    rate_uy -= (r * (n * uy).mean() + (uy * rate_n + n * rate_uy).mean()) / mean_n
    return np.stack([rate_n, rate_ux, rate_uy, rate_T]), float(beta)


@nb.njit(cache=True, inline="always")
def _unpack(params: Array) -> tuple[float, float, float, float, float, float, float, float]:
    """The kernel parameters (see the module docstring) as a tuple."""
    return (
        params[0],
        params[1],
        params[2],
        params[3],
        params[4],
        params[5],
        params[6],
        params[7],
    )


# ------------------------------------------------------------------- second order
@nb.njit(cache=True, fastmath=False)
def fd2_kernel(data: Array, out: Array, lx: float, ly: float, params: Array) -> float:
    """Second-order kernel on (4, Nx, Ny) data; writes ``out`` and returns beta.

    One function on purpose: a first loop nest stores the local coefficients and
    velocity gradients, a second forms every flux from the same periodic neighbour
    indices; the numpy reference (:func:`fd2_reference`) is the readable form.
    """
    d, zeta, eh_c, kap, mu, heat, r, tau_p = _unpack(params)
    nx, ny = data.shape[1], data.shape[2]
    hx = lx / nx
    hy = ly / ny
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
    return _constraints(data, out, r)


def fd2_reference(data: Array, lx: float, ly: float, params: Array) -> tuple[Array, float]:
    """Numpy reference of :func:`fd2_kernel` (shifted arrays instead of loops)."""
    d, zeta, eh_c, kap, mu, heat, r, tau_p = (float(v) for v in params)
    n, ux, uy, T = data
    hx, hy = lx / n.shape[0], ly / n.shape[1]

    def sx(f: Array, k: int) -> Array:
        return np.roll(f, -k, axis=0)

    def sy(f: Array, k: int) -> Array:
        return np.roll(f, -k, axis=1)

    def dx(f: Array) -> Array:
        return (sx(f, 1) - sx(f, -1)) / (2 * hx)

    def dy(f: Array) -> Array:
        return (sy(f, 1) - sy(f, -1)) / (2 * hy)

    def lxx(a: Array, f: Array) -> Array:
        ap, am = (a + sx(a, 1)) / 2, (a + sx(a, -1)) / 2
        return (ap * (sx(f, 1) - f) - am * (f - sx(f, -1))) / hx**2

    def lyy(a: Array, f: Array) -> Array:
        ap, am = (a + sy(a, 1)) / 2, (a + sy(a, -1)) / 2
        return (ap * (sy(f, 1) - f) - am * (f - sy(f, -1))) / hy**2

    sq = np.sqrt(T)
    eh = eh_c * sq
    p = n * T
    one = np.ones_like(p)
    dxux, dyux, dxuy, dyuy = dx(ux), dy(ux), dx(uy), dy(uy)
    div = dxux + dyuy
    rate_n = -dx(n * ux) - dy(n * uy)
    rate_n += tau_p * (lxx(one, p) - (sx(p, 2) - 2 * p + sx(p, -2)) / (4 * hx**2))
    rate_n += tau_p * (lyy(one, p) - (sy(p, 2) - 2 * p + sy(p, -2)) / (4 * hy**2))
    div_px = dx(p) - (2 - 2 / d) * lxx(eh, ux) + (2 / d) * dx(eh * dyuy) - lyy(eh, ux)
    div_px -= dy(eh * dxuy)
    div_py = dy(p) - (2 - 2 / d) * lyy(eh, uy) + (2 / d) * dy(eh * dxux) - lxx(eh, uy)
    div_py -= dx(eh * dyux)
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
    return _constraints_numpy(data, np.stack([rate_n, rate_ux, rate_uy, rate_T]), r)


# ------------------------------------------------------------------------ spectral
@nb.njit(cache=True)
def _dmatrix(n: int, length: float) -> Array:
    r"""Fourier differentiation matrix of ``n`` (odd) periodic points on ``length``.

    :math:`D_{ij} = (\pi/L)\,(-1)^{i-j}/\sin(\pi(i-j)/n)` for :math:`i \ne j`, zero on
    the diagonal: the exact derivative of the trigonometric interpolant (Trefethen,
    *Spectral Methods in MATLAB*, ch. 3).  Dense products cost :math:`n^2` per line,
    less than FFT set-up for the few dozen points the scheme needs, and compile fast.
    """
    D = np.zeros((n, n))
    if n == 1:
        return D
    c = math.pi / length
    for i in range(n):
        for j in range(n):
            if i != j:
                sign = 1.0 if (i - j) % 2 == 0 else -1.0
                D[i, j] = c * sign / math.sin(math.pi * (i - j) / n)
    return D


@nb.njit(cache=True, inline="always")
def _along_x(D: Array, f: Array, i: int, j: int) -> float:
    """The x-derivative of ``f`` at point (i, j): row i of D applied to column j."""
    s = 0.0
    for k in range(f.shape[0]):
        s += D[i, k] * f[k, j]
    return s


@nb.njit(cache=True, inline="always")
def _along_y(D: Array, f: Array, i: int, j: int) -> float:
    """The y-derivative of ``f`` at point (i, j) (zero on a 1D grid)."""
    s = 0.0
    if f.shape[1] > 1:
        for k in range(f.shape[1]):
            s += D[j, k] * f[i, k]
    return s


@nb.njit(cache=True)
def _deriv(f: Array, Dx: Array, Dy: Array, gx: Array, gy: Array) -> None:
    """Spectral x and y derivatives of a real (Nx, Ny) field into ``gx``, ``gy``."""
    nx, ny = f.shape
    for i in range(nx):
        for j in range(ny):
            gx[i, j] = _along_x(Dx, f, i, j)
            gy[i, j] = _along_y(Dy, f, i, j)


@nb.njit(cache=True)
def _divergence(fx: Array, fy: Array, Dx: Array, Dy: Array, out: Array) -> None:
    """Spectral divergence of (fx, fy) on (Nx, Ny) into ``out``."""
    nx, ny = fx.shape
    for i in range(nx):
        for j in range(ny):
            out[i, j] = _along_x(Dx, fx, i, j) + _along_y(Dy, fy, i, j)


@nb.njit(cache=True)
def spectral_kernel(data: Array, out: Array, lx: float, ly: float, params: Array) -> float:
    """Fourier-collocation kernel on (4, Nx, Ny) data; writes ``out`` and returns beta."""
    d, zeta, eh_c, kap, mu, heat, r, _ = _unpack(params)
    nx, ny = data.shape[1], data.shape[2]
    Dx = _dmatrix(nx, lx)
    Dy = _dmatrix(ny, ly)
    n, ux, uy, T = data[0], data[1], data[2], data[3]
    g = np.empty((8, nx, ny))  # d/dx, d/dy of ux, uy, T, n
    _deriv(ux, Dx, Dy, g[0], g[1])
    _deriv(uy, Dx, Dy, g[2], g[3])
    _deriv(T, Dx, Dy, g[4], g[5])
    _deriv(n, Dx, Dy, g[6], g[7])
    # fluxes: n u; rows of P = p I - tau; heat flux q
    fl = np.empty((8, nx, ny))
    w = np.empty((4, nx, ny))  # eh, p, div u, phi
    for i in range(nx):
        for j in range(ny):
            dxux, dyux, dxuy, dyuy = g[0, i, j], g[1, i, j], g[2, i, j], g[3, i, j]
            ti, ni = T[i, j], n[i, j]
            sq = math.sqrt(ti)
            eh = eh_c * sq
            p = ni * ti
            div = dxux + dyuy
            txx = eh * (2.0 * dxux - (2.0 / d) * div)
            tyy = eh * (2.0 * dyuy - (2.0 / d) * div)
            txy = eh * (dxuy + dyux)
            kh = kap * sq
            mh = mu * ti * sq / ni
            fl[0, i, j] = ni * ux[i, j]
            fl[1, i, j] = ni * uy[i, j]
            fl[2, i, j] = p - txx
            fl[3, i, j] = -txy
            fl[4, i, j] = p - tyy
            fl[5, i, j] = -kh * g[4, i, j] - mh * g[6, i, j]
            fl[6, i, j] = -kh * g[5, i, j] - mh * g[7, i, j]
            w[0, i, j] = p
            w[1, i, j] = div
            w[2, i, j] = txx * dxux + tyy * dyuy + txy * (dxuy + dyux)
            w[3, i, j] = sq
    dv = np.empty((4, nx, ny))
    _divergence(fl[0], fl[1], Dx, Dy, dv[0])  # div(n u)
    _divergence(fl[2], fl[3], Dx, Dy, dv[1])  # (div P)_x (P symmetric)
    _divergence(fl[3], fl[4], Dx, Dy, dv[2])  # (div P)_y
    _divergence(fl[5], fl[6], Dx, Dy, dv[3])  # div q
    for i in range(nx):
        for j in range(ny):
            ni, ti = n[i, j], T[i, j]
            u, v = ux[i, j], uy[i, j]
            out[0, i, j] = -dv[0, i, j]
            out[1, i, j] = -(u * g[0, i, j] + v * g[1, i, j]) - dv[1, i, j] / ni
            out[2, i, j] = -(u * g[2, i, j] + v * g[3, i, j]) - dv[2, i, j] / ni
            out[3, i, j] = (
                -(u * g[4, i, j] + v * g[5, i, j])
                - 2.0 * zeta * ni * ti * w[3, i, j]
                - (2.0 / (d * ni)) * (w[0, i, j] * w[1, i, j] - w[2, i, j])
                - heat * dv[3, i, j] / ni
            )
    return _constraints(data, out, r)


def _spectral_derivative(f: Array, length: float, axis: int) -> Array:
    """Exact derivative of the trigonometric interpolant of ``f`` along ``axis``."""
    npts = f.shape[axis]
    if npts == 1:
        return np.zeros_like(f)
    q = np.fft.fftfreq(npts, d=1.0 / npts)
    k = 2 * np.pi / length * q
    if npts % 2 == 0:
        k[npts // 2] = 0.0  # the Nyquist mode has no well-defined derivative
    shape = [1, 1]
    shape[axis] = npts
    return np.fft.ifft(np.fft.fft(f, axis=axis) * 1j * k.reshape(shape), axis=axis).real


def spectral_reference(data: Array, lx: float, ly: float, params: Array) -> tuple[Array, float]:
    """Numpy reference of :func:`spectral_kernel`: the tensor form of the equations.

    Written with the stress and heat-flux tensors as arrays (full complex FFTs), in the
    same ``-div P / n`` and ``-div q`` conservation form.
    """
    d, zeta, eh_c, kap, mu, heat, r, _ = (float(v) for v in params)
    n, ux, uy, T = data
    lengths = (lx, ly)

    def grad(f: Array) -> list[Array]:
        return [_spectral_derivative(f, lengths[a], a) for a in (0, 1)]

    def div(v: list[Array]) -> Array:
        return _spectral_derivative(v[0], lx, 0) + _spectral_derivative(v[1], ly, 1)

    u = [ux, uy]
    G = [grad(ux), grad(uy)]  # G[i][j] = d_j u_i
    divu = G[0][0] + G[1][1]
    eh = eh_c * np.sqrt(T)
    p = n * T
    tau = [[eh * (G[i][j] + G[j][i] - (2 / d) * divu * (i == j)) for j in (0, 1)] for i in (0, 1)]
    P = [[p * (i == j) - tau[i][j] for j in (0, 1)] for i in (0, 1)]
    gT, gn = grad(T), grad(n)
    q = [-kap * np.sqrt(T) * gT[a] - mu * T**1.5 * gn[a] / n for a in (0, 1)]
    rate_n = -div([n * ux, n * uy])
    rate_u = [-sum(u[j] * G[i][j] for j in (0, 1)) - div([P[0][i], P[1][i]]) / n for i in (0, 1)]
    P_grad_u = sum(P[i][j] * G[i][j] for i in (0, 1) for j in (0, 1))
    rate_T = (
        -sum(u[a] * gT[a] for a in (0, 1))
        - 2 * zeta * n * T**1.5
        - 2 / (d * n) * P_grad_u
        - heat * div(q) / n
    )
    return _constraints_numpy(data, np.stack([rate_n, *rate_u, rate_T]), r)


# ------------------------------------------------------------------------ registry
@dataclass(frozen=True)
class Scheme:
    """A spatial discretisation of the periodic box.

    Attributes
    ----------
    name
        Registry name.
    kernel
        Compiled ``kernel(data, out, lx, ly, params) -> beta``.
    reference
        Numpy ``reference(data, lx, ly, params) -> (rate, beta)``.
    order
        Convergence order in the grid spacing (``math.inf``: exponential).
    odd_points
        Whether the number of points per side must be odd (spectral: no Nyquist mode).
    pressure_smoothing
        Default coefficient of the pressure-smoothing term (``fd2`` only).
    wavenumber_factor
        Largest resolved wave number times ``h``: 2 for the second-order stencils
        (eigenvalues :math:`4/h^2` and :math:`1/h`), :math:`\\pi` for spectral ones.
    default_grid
        Points per side when none is given (1D).
    max_points
        Most points per side the scheme accepts (the spectral kernel's dense
        differentiation matrices cost :math:`N^2` memory and work per line).
    description
        One line for help texts.
    """

    name: str
    kernel: Callable[..., float]
    reference: Callable[..., tuple[Array, float]]
    order: float
    odd_points: bool
    pressure_smoothing: float
    wavenumber_factor: float
    default_grid: int
    max_points: int
    description: str

    def check_points(self, points: int, option: str = "grid") -> int:
        """Validate the number of points per side for this scheme."""
        if isinstance(points, bool) or int(points) != points or points < 8:
            msg = f"{option} must be an integer >= 8 points per side, got {points!r}"
            raise ValueError(msg)
        if self.odd_points and int(points) % 2 == 0:
            msg = (
                f"{option} = {points} is even, but the {self.name!r} scheme needs an odd "
                f"number of points (an even grid has an undamped Nyquist mode); "
                f"use {int(points) + 1}"
            )
            raise ValueError(msg)
        if points > self.max_points:
            msg = (
                f"{option} = {points} exceeds the {self.name!r} scheme's {self.max_points} "
                f"points per side"
                + (
                    " (it converges to round-off by about 25; use the fd2 scheme for huge grids)"
                    if self.odd_points
                    else ""
                )
            )
            raise ValueError(msg)
        return int(points)

    def diffusion_eigenvalue(self, h: float) -> float:
        """Largest eigenvalue of :math:`-\\partial_x^2` on spacing ``h``."""
        return (self.wavenumber_factor / h) ** 2

    def advection_eigenvalue(self, h: float) -> float:
        """Largest modulus of an eigenvalue of :math:`\\partial_x` on spacing ``h``."""
        return (self.wavenumber_factor / 2 if self.order == 2 else self.wavenumber_factor) / h


#: Spatial discretisations by name.
SCHEMES: dict[str, Scheme] = registry(
    "scheme",
    SCHEME_NAMES,
    {
        "fd2": Scheme(
            "fd2",
            fd2_kernel,
            fd2_reference,
            order=2,
            odd_points=False,
            pressure_smoothing=1.0,
            wavenumber_factor=2.0,
            default_grid=64,
            max_points=2**20,
            description="second-order finite differences with pressure smoothing",
        ),
        "spectral": Scheme(
            "spectral",
            spectral_kernel,
            spectral_reference,
            order=math.inf,
            odd_points=True,
            pressure_smoothing=0.0,
            wavenumber_factor=math.pi,
            default_grid=21,
            max_points=1025,
            description="Fourier collocation (odd points, exponential convergence)",
        ),
    },
)


def get_scheme(name: str) -> Scheme:
    """The scheme registered as ``name``; an unknown name lists the registered ones."""
    return lookup(SCHEMES, name, "scheme")
