r"""Analytic theory: linear stability of the HCS and the small-amplitude free shear state.

Non-dimensionalisation
----------------------
Everything here is in the theta-rescaled frame of the design notes: lengths in the
scaled unit ``l`` of eq. (3.1) (see :mod:`ns_granular.core.units`), time in ``s`` (eq. 3.2),
density in units of :math:`n_H`, temperature in units of the mean temperature
:math:`\theta(s)` and velocity in units of :math:`\sqrt{\theta/m}`.  Box sizes ``L``
enter and leave in units of the mean free path :math:`\lambda`, as on the command line.

Linearised about the HCS (:math:`\tilde n = \tilde T = 1`, :math:`\tilde u = 0`,
:math:`\beta = -2\zeta^*`) a perturbation :math:`\propto e^{ikl}` with wave vector
along x obeys

.. math::
    \partial_s \delta u_y &= (\zeta^* - \tfrac{\eta^*}{2}k^2)\,\delta u_y ,\\
    \partial_s \begin{pmatrix}\delta n\\ \delta u_x\\ \delta T\end{pmatrix} &=
    \begin{pmatrix}
      0 & -ik & 0\\
      -ik & \zeta^* - \eta^*\frac{d-1}{d}k^2 & -ik\\
      -2\zeta^* - c\mu^*k^2 & -\frac{2}{d}ik & -\zeta^* - c\kappa^*k^2
    \end{pmatrix}
    \begin{pmatrix}\delta n\\ \delta u_x\\ \delta T\end{pmatrix},
    \qquad c = \frac{d+2}{2(d-1)} .

The transverse mode is unstable for :math:`k < k_c = \sqrt{2\zeta^*/\eta^*}` (eq. 3.17).
The longitudinal determinant is :math:`k^2[\zeta^* - c(\kappa^*-\mu^*)k^2]`, so one real
longitudinal eigenvalue crosses zero at :math:`k_\parallel^2 = \zeta^*/(c(\kappa^*-\mu^*))`:
the clustering instability, whose critical length :math:`2\pi/k_\parallel` exceeds the
shear one.  The :math:`\gamma` of eq. (3.12a) is positive exactly when the density mode
at :math:`2k_m` is stable (:math:`2k_m > k_\parallel`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ns_granular.core.transport import (
    TransportCoefficients,
    c_star,
    eta_star,
    kappa_star,
    mu_star,
    transport_coefficients,
    zeta_star,
)
from ns_granular.core.units import l_per_lambda
from ns_granular.core.validate import (
    FloatOrArray,
    check_alpha,
    check_dim,
    check_positive,
    check_positive_array,
    float_or_array,
)

logger = logging.getLogger(__name__)

#: Amplitude above which the small-amplitude theory warns that its errors are of order A.
LARGE_AMPLITUDE = 0.3

__all__ = [
    "FreeShearTheory",
    "WeaklyNonlinearShear",
    "critical_length",
    "critical_length_for",
    "critical_length_physical",
    "critical_wavenumber",
    "free_shear_state",
    "fundamental_wavenumber",
    "gamma",
    "hcs_cooling_per_collision",
    "longitudinal_critical_length",
    "longitudinal_critical_length_for",
    "longitudinal_critical_wavenumber",
    "longitudinal_growth_rates",
    "longitudinal_matrix",
    "transverse_growth_rate",
    "weakly_nonlinear_shear_state",
]


def _heat_factor(dim: int) -> float:
    """The factor c = (d+2) / (2(d-1)) in front of the heat flux divergence."""
    return (dim + 2) / (2 * (dim - 1))


def critical_wavenumber(alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""Critical wave number of the shear mode, :math:`k_c = \sqrt{2\zeta^*/\eta^*}`, in 1/l."""
    a, scalar = check_alpha(alpha, inelastic=True)
    d = check_dim(dim)
    return float_or_array(
        np.sqrt(2 * np.asarray(zeta_star(a, d)) / np.asarray(eta_star(a, d))), scalar
    )


def critical_length(alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""Critical box size of the shear instability in units of the mean free path.

    This is :math:`2\pi/k_c` converted from scaled units to :math:`\lambda`; it equals
    eq. (3.18) divided by :math:`\lambda` (see :func:`critical_length_physical`).
    """
    a, scalar = check_alpha(alpha, inelastic=True)
    kc = np.asarray(critical_wavenumber(a, dim))
    return float_or_array(2 * math.pi / kc / l_per_lambda(dim), scalar)


def critical_length_physical(alpha: ArrayLike, dim: int, n_H: float, sigma: float) -> FloatOrArray:
    r"""Critical box size of eq. (3.18) in the length unit of ``sigma``.

    .. math::
        L_c = \frac{(2+d)\Gamma(d/2)}{2\pi^{(d-3)/2} n_H \sigma^{d-1}}
              \left(\frac{\eta^*}{2\zeta^*}\right)^{1/2}

    Parameters
    ----------
    alpha
        Coefficient of restitution in (0, 1).
    dim
        Dimension, 2 or 3.
    n_H
        Number density in (length unit)^-d.
    sigma
        Particle diameter in the length unit.
    """
    a, scalar = check_alpha(alpha, inelastic=True)
    d = check_dim(dim)
    n = check_positive(n_H, "n_H")
    s = check_positive(sigma, "sigma")
    pref = (2 + d) * math.gamma(d / 2) / (2 * math.pi ** ((d - 3) / 2) * n * s ** (d - 1))
    ratio = np.asarray(eta_star(a, d)) / (2 * np.asarray(zeta_star(a, d)))
    return float_or_array(pref * np.sqrt(ratio), scalar)


def critical_length_for(coefficients: TransportCoefficients) -> float:
    """Shear critical size (in lambda) for a given coefficient set, e.g. the elastic one."""
    c = coefficients
    if c.zeta_star <= 0:
        msg = (
            f"zeta* = {c.zeta_star} at alpha = {c.alpha}: the HCS has no shear instability and "
            f"no finite critical length; use 0 < alpha < 1"
        )
        raise ValueError(msg)
    return 2 * math.pi / math.sqrt(2 * c.zeta_star / c.eta_star) / l_per_lambda(c.dim)


def longitudinal_critical_length_for(coefficients: TransportCoefficients) -> float | None:
    """Clustering critical size (in lambda) for a coefficient set; ``None`` if none exists.

    There is none for elastic collisions (zeta* = 0) or where kappa* <= mu*, when the
    longitudinal mode is unstable at every wave number.
    """
    c = coefficients
    if c.zeta_star <= 0 or c.kappa_star <= c.mu_star:
        return None
    k_par = math.sqrt(c.zeta_star / (_heat_factor(c.dim) * (c.kappa_star - c.mu_star)))
    return 2 * math.pi / k_par / l_per_lambda(c.dim)


def fundamental_wavenumber(L: ArrayLike, dim: int) -> FloatOrArray:
    r"""Lowest wave number :math:`k_m = 2\pi/l_M` (eqs. 3.8, 3.9) of a box of side ``L``.

    ``L`` is in units of the mean free path; :math:`k_m` is in 1/l.
    """
    arr, scalar = check_positive_array(L, "L")
    return float_or_array(2 * math.pi / (arr * l_per_lambda(dim)), scalar)


def gamma(k_m: ArrayLike, alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""The combination of eq. (3.12a),

    .. math:: \gamma = \kappa^* - \mu^* - \frac{(d-1)\zeta^*}{2(d+2)k_m^2} .

    ``k_m`` is in 1/l (scaled units).
    """
    k, kscalar = check_positive_array(k_m, "k_m")
    a, ascalar = check_alpha(alpha)
    d = check_dim(dim)
    g = (
        np.asarray(kappa_star(a, d))
        - np.asarray(mu_star(a, d))
        - (d - 1) * np.asarray(zeta_star(a, d)) / (2 * (d + 2) * k**2)
    )
    return float_or_array(g, kscalar and ascalar)


def hcs_cooling_per_collision(alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""HCS cooling per collision per particle, :math:`d\ln\theta/d\tau`.

    The cooling rate :math:`\zeta^*\nu` (eqs. 2.10, 3.3) over the collision frequency
    :math:`\nu_B(1 - a_2/16)`, :math:`\nu_B = (2+d)\nu/4`, with the first Sonine
    coefficient :math:`a_2 = c^*/2`:

    .. math:: \frac{d\ln\theta}{d\tau} = -\frac{4\zeta^*}{(d+2)(1 - c^*/32)}
    """
    a, scalar = check_alpha(alpha)
    d = check_dim(dim)
    z = np.asarray(zeta_star(a, d))
    c = np.asarray(c_star(a, d))
    return float_or_array(-4 * z / ((d + 2) * (1 - c / 32)), scalar)


def transverse_growth_rate(k: ArrayLike, alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""Growth rate in s of a transverse velocity mode, :math:`\zeta^* - \eta^* k^2/2`.

    ``k`` is in 1/l.  Positive means unstable.
    """
    karr = np.asarray(k, dtype=float)
    a, scalar = check_alpha(alpha)
    d = check_dim(dim)
    rate = np.asarray(zeta_star(a, d)) - np.asarray(eta_star(a, d)) * karr**2 / 2
    return float_or_array(rate, scalar and karr.ndim == 0)


def longitudinal_matrix(
    k: float, coefficients: TransportCoefficients, *, k2: float | None = None
) -> NDArray[np.complexfloating]:
    r"""Linear operator for :math:`(\delta n, \delta u_x, \delta T)` at wave number ``k`` (1/l).

    See the module docstring for the matrix.  ``k2`` replaces :math:`k^2` in the
    diffusive terms: a discretisation's symbol of :math:`-\partial_x^2`, where ``k`` is
    that of :math:`-i\partial_x` (both :math:`k` and :math:`k^2` for the spectral scheme).
    """
    c = coefficients
    d = c.dim
    h = _heat_factor(d)
    ik = 1j * float(k)
    k2 = float(k) ** 2 if k2 is None else float(k2)
    return np.array(
        [
            [0.0, -ik, 0.0],
            [-ik, c.zeta_star - c.eta_star * (d - 1) / d * k2, -ik],
            [
                -2 * c.zeta_star - h * c.mu_star * k2,
                -2 / d * ik,
                -c.zeta_star - h * c.kappa_star * k2,
            ],
        ],
        dtype=complex,
    )


def longitudinal_growth_rates(k: float, alpha: float, dim: int) -> NDArray[np.complexfloating]:
    """Eigenvalues (growth rates in s) of the longitudinal modes, largest real part first."""
    ev = np.linalg.eigvals(longitudinal_matrix(k, transport_coefficients(alpha, dim)))
    return ev[np.argsort(-ev.real)]


def longitudinal_critical_wavenumber(alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""Wave number below which the longitudinal (clustering) mode grows, in 1/l.

    .. math:: k_\parallel^2 = \frac{2(d-1)\zeta^*}{(d+2)(\kappa^* - \mu^*)}
    """
    a, scalar = check_alpha(alpha, inelastic=True)
    d = check_dim(dim)
    km = np.asarray(kappa_star(a, d)) - np.asarray(mu_star(a, d))
    if np.any(km <= 0):
        msg = (
            f"kappa* - mu* <= 0 at alpha = {a[km <= 0].ravel()[:5].tolist()} (d = {d}): the "
            f"longitudinal mode is unstable at every wave number and has no critical length"
        )
        raise ValueError(msg)
    return float_or_array(np.sqrt(np.asarray(zeta_star(a, d)) / (_heat_factor(d) * km)), scalar)


def longitudinal_critical_length(alpha: ArrayLike, dim: int) -> FloatOrArray:
    """Critical box size of the clustering instability, in units of the mean free path."""
    a, scalar = check_alpha(alpha, inelastic=True)
    k = np.asarray(longitudinal_critical_wavenumber(a, dim))
    return float_or_array(2 * math.pi / k / l_per_lambda(dim), scalar)


@dataclass(frozen=True)
class FreeShearTheory:
    r"""Small-amplitude free shear state of the paper (eqs. 3.19-3.26) for one box.

    The fields, in the theta-rescaled frame and with the phase chosen so that the
    velocity is a pure sine, are

    .. math::
        \tilde n = 1 - A\cos(2k_m l), \quad \tilde T = 1 + A\cos(2k_m l), \quad
        \tilde u_y = \sqrt 2\,\tilde\omega \sin(k_m l), \quad \beta = -k_m^2\eta^* ,

    with :math:`A` from eq. (3.20), :math:`\tilde\omega = \sqrt{d(R^2-1)}` (eq. 3.21),
    :math:`\zeta^*_S/\zeta^* = R^{-2}` (eq. 3.24) and energy ratio :math:`R^2`
    (eq. 3.26), where :math:`R = L/L_c`.

    Attributes
    ----------
    L, Lc, Lc_longitudinal
        Box size and critical sizes (shear, clustering) in units of lambda.
    l_M, k_m
        Box size in scaled units and its fundamental wave number (1/l).
    coefficients
        The reduced transport coefficients used.
    """

    alpha: float
    dim: int
    L: float
    Lc: float
    L_over_Lc: float
    l_M: float
    k_m: float
    gamma: float
    A: float
    omega_tilde: float
    cooling_ratio: float
    energy_ratio: float
    Lc_longitudinal: float
    coefficients: TransportCoefficients

    @property
    def beta(self) -> float:
        r""":math:`\beta = d\ln\theta/ds = -2\zeta^*_S` in the free shear state."""
        return -2 * self.coefficients.zeta_star * self.cooling_ratio

    def profiles(self, l: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """Fields ``n``, ``T``, ``ux``, ``uy`` of the state at scaled positions ``l``."""
        x = np.asarray(l, dtype=float)
        c2 = np.cos(2 * self.k_m * x)
        return {
            "n": 1 - self.A * c2,
            "T": 1 + self.A * c2,
            "ux": np.zeros_like(x),
            "uy": math.sqrt(2) * self.omega_tilde * np.sin(self.k_m * x),
        }

    def as_dict(self) -> dict[str, float | int | str]:
        """Flat dictionary of the predictions and coefficients (JSON friendly).

        The keys are those of every other command: ``A_n`` and ``A_T`` (both the
        theory's A), ``L_c`` and ``L_c_longitudinal``.
        """
        renamed = {"A": "A_n", "Lc": "L_c", "Lc_longitudinal": "L_c_longitudinal"}
        out: dict[str, float | int | str] = {
            renamed.get(k, k): v for k, v in asdict(self).items() if k != "coefficients"
        }
        out["A_T"] = self.A
        c = self.coefficients
        out.update(
            c_star=c.c_star,
            zeta_star=c.zeta_star,
            eta_star=c.eta_star,
            kappa_star=c.kappa_star,
            mu_star=c.mu_star,
            coefficients=c.model,
            beta=self.beta,
        )
        return out


def free_shear_state(
    alpha: float,
    dim: int,
    L: float | None = None,
    *,
    L_over_Lc: float | None = None,
    model: str = "granular",
    warn: bool = True,
) -> FreeShearTheory:
    """Predictions of the small-amplitude theory for a box of side ``L`` (in lambda).

    Parameters
    ----------
    alpha
        Coefficient of restitution in (0, 1).
    dim
        Dimension, 2 or 3.
    L
        Box side in units of the mean free path.  Give either ``L`` or ``L_over_Lc``.
    L_over_Lc
        Box side relative to the critical size of the shear instability, > 1.
    model
        Name of the transport-coefficient set (see
        :data:`ns_granular.core.transport.COEFFICIENT_MODELS`).
    warn
        Log a warning where the amplitude is too large for the small-amplitude theory
        (False where the theory is only a solver's first guess).

    Raises
    ------
    ValueError
        For invalid parameters, for a box at or below the critical size (the HCS is then
        stable to shear and no shear state exists) and where eq. (3.20) breaks down
        (:math:`\\gamma \\le 0`, the density mode at twice the wave number is unstable).
    """
    a, _ = check_alpha(alpha, inelastic=True)
    d = check_dim(dim)
    coeff = transport_coefficients(float(a), d, model=model)
    Lc = critical_length_for(coeff)
    if (L is None) == (L_over_Lc is None):
        msg = f"give exactly one of L and L_over_Lc, got L={L!r}, L_over_Lc={L_over_Lc!r}"
        raise ValueError(msg)
    if L is None:
        L = check_positive(L_over_Lc, "L_over_Lc") * Lc  # type: ignore[arg-type]
    L = check_positive(L, "L")
    ratio = L / Lc
    if ratio <= 1:
        msg = (
            f"the HCS is stable to shear at L/L_c = {ratio:.6g} (L = {L:.6g} lambda, "
            f"L_c = {Lc:.6g} lambda for alpha = {float(a)}, d = {d}): a free shear state "
            f"needs L/L_c > 1"
        )
        raise ValueError(msg)
    l_M = L * l_per_lambda(d)
    k_m = 2 * math.pi / l_M
    g = coeff.kappa_star - coeff.mu_star - (d - 1) * coeff.zeta_star / (2 * (d + 2) * k_m**2)
    if g <= 0:
        msg = (
            f"gamma(k_m, alpha) = {g:.6g} <= 0 at L/L_c = {ratio:.6g}, "
            f"alpha = {float(a)}, d = {d}: "
            f"the density mode at 2 k_m is unstable and eq. (3.20) no longer applies; "
            f"use a smaller L/L_c"
        )
        raise ValueError(msg)
    A = (d - 1) * coeff.eta_star / (2 * (d + 2) * g) * (ratio**2 - 1)
    if A >= 1:
        msg = (
            f"the small-amplitude formulas give A = {A:.3g} >= 1 at L/L_c = {ratio:.6g} "
            f"(alpha = {float(a)}, d = {d}): negative densities, far outside their validity; "
            f"for the full Navier-Stokes state follow the branch from threshold to "
            f"L/L_c = {ratio:.4g} (continuation)"
        )
        raise ValueError(msg)
    if A > LARGE_AMPLITUDE and warn:
        logger.warning(
            "small-amplitude theory at A = %.3g > %g (L/L_c = %.4g): expect errors of order A",
            A,
            LARGE_AMPLITUDE,
            ratio,
        )
    # gamma > 0 implies kappa* - mu* > 0, so the clustering length is finite here
    Lc_long = longitudinal_critical_length_for(coeff)
    assert Lc_long is not None
    return FreeShearTheory(
        alpha=float(a),
        dim=d,
        L=L,
        Lc=Lc,
        L_over_Lc=ratio,
        l_M=l_M,
        k_m=k_m,
        gamma=g,
        A=A,
        omega_tilde=math.sqrt(d * (ratio**2 - 1)),
        cooling_ratio=1 / ratio**2,
        energy_ratio=ratio**2,
        Lc_longitudinal=Lc_long,
        coefficients=coeff,
    )


@dataclass(frozen=True)
class WeaklyNonlinearShear:
    r"""Consistent leading-order (weakly nonlinear) free shear state near :math:`L_c`.

    The paper drops the :math:`u\varphi` terms of the velocity equation (3.4).  Keeping
    them at the same order (amplitude expansion of the steady rescaled Navier-Stokes
    equations, with :math:`\tilde n\tilde T = 1` exactly from the x-momentum balance)
    changes the solvability condition of the :math:`\sin k_m x` mode to
    :math:`\beta = -\eta^* k_m^2 (1 - A/4)`.  With :math:`B = (d-1)\eta^*/(2(d+2)\gamma)`
    (so that the paper's eq. 3.20 reads :math:`A = B(R^2-1)`), the energy balance then
    gives

    .. math::
        A = \frac{B (R^2 - 1)}{1 - B/4}, \qquad
        \tilde\omega^2 = \frac{d (R^2 - 1)}{1 - B/4}, \qquad
        \frac{\zeta^*_S}{\zeta^*} = \frac{1 - A/4}{R^2}, \qquad
        \frac{\bar e}{d\theta/2} = 1 + \frac{\tilde\omega^2}{d},

    each with a relative error :math:`O(R^2 - 1)`.  So the paper's A, :math:`\tilde\omega^2`
    and :math:`1 - \zeta^*_S/\zeta^*` are low by the factor :math:`1 - B/4` even as
    :math:`L \to L_c`; :math:`A_T = A_n` to :math:`O(A^3)` because the pressure is uniform.
    """

    alpha: float
    dim: int
    L_over_Lc: float
    B: float
    A: float
    omega_tilde: float
    cooling_ratio: float
    energy_ratio: float

    @property
    def paper_factor(self) -> float:
        """Limit L -> L_c of A_NS / A_paper (also of omega~^2 and 1 - zeta_S/zeta*)."""
        return 1 / (1 - self.B / 4)


def weakly_nonlinear_shear_state(
    alpha: float,
    dim: int,
    L: float | None = None,
    *,
    L_over_Lc: float | None = None,
    model: str = "granular",
) -> WeaklyNonlinearShear:
    """Consistent leading-order predictions (see :class:`WeaklyNonlinearShear`).

    Parameters as in :func:`free_shear_state`.
    """
    paper = free_shear_state(alpha, dim, L, L_over_Lc=L_over_Lc, model=model)
    d, R = paper.dim, paper.L_over_Lc
    B = (d - 1) * paper.coefficients.eta_star / (2 * (d + 2) * paper.gamma)
    if B >= 4:
        msg = f"B = {B:.4g} >= 4 at alpha = {alpha}: the amplitude expansion breaks down"
        raise ValueError(msg)
    A = B * (R**2 - 1) / (1 - B / 4)
    omega2 = d * (R**2 - 1) / (1 - B / 4)
    return WeaklyNonlinearShear(
        alpha=paper.alpha,
        dim=d,
        L_over_Lc=R,
        B=B,
        A=A,
        omega_tilde=math.sqrt(omega2),
        cooling_ratio=(1 - A / 4) / R**2,
        energy_ratio=1 + omega2 / d,
    )
