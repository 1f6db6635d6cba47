r"""Observables of the free shear state from hydrodynamic fields on a periodic grid.

The functions take plain arrays, so they serve PDE fields and binned DSMC fields alike.
Input fields may be in any units: they are first reduced to the theta-rescaled frame,
:math:`\tilde n = n/\langle n\rangle`, :math:`\theta = \langle nT\rangle/\langle n\rangle`,
:math:`\tilde T = T/\theta`, :math:`\tilde u = u/\sqrt\theta` (angle brackets are means
over grid cells, i.e. over volume).

Sign conventions (design notes): after rotating the box so that the flow is along y and
shifting x so that :math:`\tilde u_y = \sqrt 2\,\tilde\omega\sin(k_m x')`,

.. math::
    A_n = -2\langle(\tilde n - 1)\cos 2k_m x'\rangle, \qquad
    A_T = 2\langle(\tilde T - 1)\cos 2k_m x'\rangle ,

so the theory gives :math:`A_n = A_T = A > 0`.  The cooling ratio is
:math:`\zeta^*_S/\zeta^* = -\beta/(2\zeta^*)` and the energy ratio is the total energy per
particle over :math:`d\theta/2`, i.e. :math:`1 + \langle\tilde n\tilde u^2\rangle/d`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ns_granular.core.validate import check_positive

__all__ = [
    "FIELD_NAMES",
    "STATE_LABELS",
    "ShearObservables",
    "classify_state",
    "density_modes",
    "reduce_fields",
    "shear_observables",
]

#: The theta-rescaled fields, in the order of every (4, ...) array: density, velocity
#: (x, y) and temperature.
FIELD_NAMES = ("n", "ux", "uy", "T")

#: Labels returned by :func:`classify_state`.
STATE_LABELS = ("hcs", "shear", "vortex", "other")

#: Velocity amplitude (rms of u/sqrt(theta)) below which a state counts as the HCS.
HCS_VELOCITY_RMS = 0.05
#: Standard deviations of the residual bin noise a flow must exceed to count as one.
NOISE_SIGMAS = 4.0
#: Fraction of the kinetic energy that pure shear profiles must carry for "shear".
SHEAR_ENERGY_FRACTION = 0.9
#: Smaller-to-larger energy ratio of the two shear components that makes a "vortex".
VORTEX_BALANCE = 0.2

Array = NDArray[np.float64]


def reduce_fields(
    n: ArrayLike, ux: ArrayLike, uy: ArrayLike, T: ArrayLike
) -> tuple[Array, Array, Array, Array]:
    """Fields in the theta-rescaled frame, as 2D arrays (a 1D profile gets Ny = 1)."""
    arrs = [np.asarray(f, dtype=float) for f in (n, ux, uy, T)]
    arrs = [a.reshape(a.shape[0], -1) for a in arrs]
    n_, ux_, uy_, T_ = arrs
    if not all(a.shape == n_.shape for a in arrs):
        msg = f"fields must share one shape, got {[a.shape for a in arrs]}"
        raise ValueError(msg)
    if not all(np.all(np.isfinite(a)) for a in arrs):
        msg = "fields contain NaN or infinite values"
        raise ValueError(msg)
    if np.any(n_ <= 0) or np.any(T_ <= 0):
        msg = f"density and temperature must be positive, min n = {n_.min()}, min T = {T_.min()}"
        raise ValueError(msg)
    mean_n = n_.mean()
    theta = (n_ * T_).mean() / mean_n
    v = math.sqrt(theta)
    return n_ / mean_n, ux_ / v, uy_ / v, T_ / theta


def _shear_energies(ux: Array, uy: Array) -> tuple[float, float, float]:
    """Kinetic energy of uy(x) (flow along y), of ux(y) (flow along x), and in total."""
    uy_x = uy.mean(axis=1)  # uy averaged along y: a function of x
    ux_y = ux.mean(axis=0)  # ux averaged along x: a function of y
    e_y = float(np.mean((uy_x - uy_x.mean()) ** 2))
    e_x = float(np.mean((ux_y - ux_y.mean()) ** 2))
    e_tot = float(np.mean(ux**2 + uy**2))
    return e_y, e_x, e_tot


def classify_state(
    n: ArrayLike,
    ux: ArrayLike,
    uy: ArrayLike,
    T: ArrayLike,
    *,
    particles_per_bin: float | None = None,
) -> str:
    """Label the state ``hcs``, ``shear``, ``vortex`` (Fig. 1 two-vortex state) or ``other``.

    ``shear`` means pure shear profiles (u_y(x) or u_x(y)) carry at least
    ``SHEAR_ENERGY_FRACTION`` of the kinetic energy with one of them dominant;
    ``vortex`` means both carry it together, in comparable amounts (their superposition
    is the two-vortex flow).  Use ``shear_direction`` for the direction.

    ``particles_per_bin`` (binned particle data) removes the sampling noise of the bin
    velocities from the energies: a bin mean of N particles has the variance T/N per
    component, and a line average over ``m`` bins T/(N m).  Without it a homogeneous
    gas sampled with few particles per bin looks like a disordered flow.
    """
    _, ux_, uy_, _ = reduce_fields(n, ux, uy, T)
    return _label(*_shear_energies(ux_, uy_), ux_.shape, particles_per_bin)


def _label(
    e_y: float,
    e_x: float,
    e_tot: float,
    shape: tuple[int, ...],
    particles_per_bin: float | None = None,
) -> str:
    """:func:`classify_state` from the energies of :func:`_shear_energies` on a grid of
    ``shape``."""
    hcs_energy = HCS_VELOCITY_RMS**2
    if particles_per_bin is not None:
        noise = 1.0 / check_positive(particles_per_bin, "particles_per_bin")
        nx, ny = shape
        e_tot = max(e_tot - 2 * noise, 0.0)
        e_y = max(e_y - noise / ny, 0.0)
        e_x = max(e_x - noise / nx, 0.0)
        # what is left of the noise energy scatters by 2 noise / sqrt(bins) (a mean of
        # 2 nx ny squared Gaussians): a flow must stand NOISE_SIGMAS above it
        hcs_energy += NOISE_SIGMAS * 2 * noise / math.sqrt(nx * ny)
    if e_tot < hcs_energy:
        return "hcs"
    if e_x + e_y < SHEAR_ENERGY_FRACTION * e_tot:
        return "other"
    if min(e_x, e_y) > VORTEX_BALANCE * max(e_x, e_y):
        return "vortex"
    return "shear"


def shear_direction(ux: ArrayLike, uy: ArrayLike) -> str:
    """Direction of the dominant shear flow, ``"y"`` (u_y(x)) or ``"x"`` (u_x(y))."""
    ux_ = np.asarray(ux, dtype=float)
    uy_ = np.asarray(uy, dtype=float)
    ux_ = ux_.reshape(ux_.shape[0], -1)
    uy_ = uy_.reshape(uy_.shape[0], -1)
    e_y, e_x, _ = _shear_energies(ux_, uy_)
    return _direction(e_y, e_x)


def _direction(e_y: float, e_x: float) -> str:
    return "y" if e_y >= e_x else "x"


def density_modes(n: ArrayLike, length: float) -> dict[str, float]:
    r"""Moduli of the Fourier modes :math:`\rho_k = \langle\tilde n e^{-ik\cdot r}\rangle`.

    For ``k = (2k_m, 0), (0, 2k_m), (k_m, k_m)`` with :math:`k_m = 2\pi/L`; the box of
    side ``length`` (any unit) is sampled at cell centres.  For a cosine profile of
    amplitude A the mode along its wave vector has modulus A/2.
    """
    n_ = np.asarray(n, dtype=float)
    n_ = n_.reshape(n_.shape[0], -1)
    n_ = n_ / n_.mean()
    nx, ny = n_.shape
    km = 2 * math.pi / length
    x = (np.arange(nx) + 0.5) * length / nx
    y = (np.arange(ny) + 0.5) * length / ny
    X, Y = np.meshgrid(x, y, indexing="ij")

    def mode(kx: float, ky: float) -> float:
        return float(abs(np.mean(n_ * np.exp(-1j * (kx * X + ky * Y)))))

    out = {"rho_2km_0": mode(2 * km, 0.0)}
    if ny > 1:
        out["rho_0_2km"] = mode(0.0, 2 * km)
        out["rho_km_km"] = mode(km, km)
    else:
        out["rho_0_2km"] = 0.0
        out["rho_km_km"] = 0.0
    return out


@dataclass(frozen=True)
class ShearObservables:
    """Observables of a (candidate) free shear state; see the module docstring.

    Attributes
    ----------
    A_n, A_T
        Cosine amplitudes of density and temperature at ``2 k_m``.
    omega_tilde
        Velocity amplitude over :math:`\\sqrt{2\\theta}`.
    cooling_ratio
        :math:`\\zeta^*_S/\\zeta^*` (NaN when no ``beta`` was given).
    energy_ratio
        Energy per particle over :math:`d\\theta/2`.
    direction
        ``"y"`` or ``"x"``: the direction of the flow before rotation.
    phase
        Shift x0 (same unit as ``length``) with :math:`u_y \\propto \\sin k_m(x - x_0)`.
    state
        Label from :func:`classify_state`.
    """

    A_n: float
    A_T: float
    omega_tilde: float
    cooling_ratio: float
    energy_ratio: float
    direction: str
    phase: float
    state: str
    rho_2km_0: float
    rho_0_2km: float
    rho_km_km: float

    def as_dict(self) -> dict[str, float | str]:
        """Plain dictionary of the attributes."""
        return dict(asdict(self))

    def values(self) -> dict[str, float | str]:
        """The observables every run reports (the ``values`` of a result)."""
        keys = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio", "state")
        return {k: getattr(self, k) for k in (*keys, "direction")}


def shear_observables(
    n: ArrayLike,
    ux: ArrayLike,
    uy: ArrayLike,
    T: ArrayLike,
    length: float,
    dim: int,
    *,
    beta: float | None = None,
    zeta_star: float | None = None,
) -> ShearObservables:
    """Rotate, find the phase, and measure the shear-state observables.

    Parameters
    ----------
    n, ux, uy, T
        Fields on a periodic grid, shape (Nx,) or (Nx, Ny), cell-centred, any units.
    length
        Box side (the unit fixes only the unit of ``phase``).
    dim
        Dimension of the gas (enters the energy ratio).
    beta, zeta_star
        :math:`d\\ln\\theta/ds` and the HCS reduced cooling rate, for the cooling ratio.
    """
    n_, ux_, uy_, T_ = reduce_fields(n, ux, uy, T)
    energies = _shear_energies(ux_, uy_)
    label = _label(*energies, ux_.shape)
    modes = density_modes(n_, length)
    direction = _direction(*energies[:2])
    if direction == "x":  # rotate: new x = old y, new u_y = old u_x
        n_r, uy_r, T_r = n_.T, ux_.T, T_.T
    else:
        n_r, uy_r, T_r = n_, uy_, T_
    prof_n = n_r.mean(axis=1)
    prof_T = T_r.mean(axis=1)
    prof_u = uy_r.mean(axis=1)
    nx = prof_n.size
    km = 2 * math.pi / length
    x = (np.arange(nx) + 0.5) * length / nx
    c1 = np.mean(prof_u * np.exp(-1j * km * x))
    amp = 2 * abs(c1)
    x0 = (-np.angle(2j * c1) / km) % length
    cos2 = np.cos(2 * km * (x - x0))
    A_n = -2 * float(np.mean((prof_n - 1) * cos2))
    A_T = 2 * float(np.mean((prof_T - 1) * cos2))
    energy_ratio = 1 + float(np.mean(n_ * (ux_**2 + uy_**2))) / (dim * float(np.mean(n_ * T_)))
    cooling = float("nan")
    if beta is not None and zeta_star is not None and zeta_star > 0:
        cooling = -beta / (2 * zeta_star)
    return ShearObservables(
        A_n=A_n,
        A_T=A_T,
        omega_tilde=amp / math.sqrt(2),
        cooling_ratio=cooling,
        energy_ratio=energy_ratio,
        direction=direction,
        phase=float(x0),
        state=label,
        **modes,
    )
