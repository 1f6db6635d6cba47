r"""Navier-Stokes transport coefficients of a dilute gas of inelastic hard disks or spheres.

These are the functions of Appendix A of Brey, Ruiz-Montero & Dominguez (the paper).
The reduced coefficients :math:`c^*, \zeta^*, \nu_1^*, \nu_2^*, \eta^*, \kappa^*, \mu^*`
are dimensionless functions of the coefficient of normal restitution :math:`\alpha`
and the dimension :math:`d`.  They accept a scalar or a numpy array of ``alpha`` and
return a float or an array of the same shape.

The elastic (Boltzmann) shear viscosity :math:`\eta_0(T)` and thermal conductivity
:math:`\kappa_0(T)` (eqs. A1, A2) are dimensional.  Units: the particle mass :math:`m`
and Boltzmann's constant are one, temperatures are energies, and the diameter
:math:`\sigma` is in whatever length unit the caller uses; :math:`\eta_0` then comes out
in mass per (length^(d-2) time) and :math:`\kappa_0` in 1 / (length^(d-2) time).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from ns_granular.core.names import COEFFICIENT_NAMES
from ns_granular.core.registry import registry
from ns_granular.core.validate import (
    FloatOrArray,
    check_alpha,
    check_dim,
    check_positive,
    check_positive_array,
    float_or_array,
)

__all__ = [
    "COEFFICIENT_MODELS",
    "KineticRates",
    "TransportCoefficients",
    "c_star",
    "eta0",
    "eta_star",
    "kappa0",
    "kappa_star",
    "kinetic_rates",
    "mu_star",
    "nu1_star",
    "nu2_star",
    "transport_coefficients",
    "zeta_star",
]


def c_star(alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""Fourth cumulant coefficient of the HCS, first Sonine approximation (eq. A9).

    .. math::
        c^* = \frac{32 (1-\alpha)(1-2\alpha^2)}
                   {9 + 24 d + (8d - 41)\alpha + 30 \alpha^2 (1 - \alpha)}

    The HCS velocity distribution has :math:`a_2 = c^*/2`.
    """
    a, scalar = check_alpha(alpha)
    d = check_dim(dim)
    c = 32 * (1 - a) * (1 - 2 * a**2) / (9 + 24 * d + (8 * d - 41) * a + 30 * a**2 * (1 - a))
    return float_or_array(c, scalar)


def zeta_star(alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""Reduced cooling rate (eq. A7).

    .. math:: \zeta^* = \frac{2+d}{4d}(1-\alpha^2)\left[1 + \frac{3 c^*}{32}\right]
    """
    a, scalar = check_alpha(alpha)
    d = check_dim(dim)
    z = (2 + d) / (4 * d) * (1 - a**2) * (1 + 3 * np.asarray(c_star(a, d)) / 32)
    return float_or_array(z, scalar)


def nu1_star(alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""Reduced collision frequency of the shear viscosity (eq. A8).

    .. math:: \nu_1^* = \frac{(3 - 3\alpha + 2d)(1+\alpha)}{4d}\left[1 - \frac{c^*}{64}\right]
    """
    a, scalar = check_alpha(alpha)
    d = check_dim(dim)
    v = (3 - 3 * a + 2 * d) * (1 + a) / (4 * d) * (1 - np.asarray(c_star(a, d)) / 64)
    return float_or_array(v, scalar)


def nu2_star(alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""Reduced collision frequency of the heat conductivity (eq. A8, second line).

    .. math::
        \nu_2^* = \frac{1+\alpha}{d-1}\left[\frac{d-1}{2} + \frac{3(d+8)(1-\alpha)}{16}
                  + \frac{4 + 5d - 3(4-d)\alpha}{1024} c^*\right]
    """
    a, scalar = check_alpha(alpha)
    d = check_dim(dim)
    c = np.asarray(c_star(a, d))
    v = (
        (1 + a)
        / (d - 1)
        * ((d - 1) / 2 + 3 * (d + 8) * (1 - a) / 16 + (4 + 5 * d - 3 * (4 - d) * a) / 1024 * c)
    )
    return float_or_array(v, scalar)


def eta_star(alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""Reduced shear viscosity (eq. A3): :math:`\eta^* = [\nu_1^* - \zeta^*/2]^{-1}`."""
    a, scalar = check_alpha(alpha)
    d = check_dim(dim)
    e = 1 / (np.asarray(nu1_star(a, d)) - np.asarray(zeta_star(a, d)) / 2)
    return float_or_array(e, scalar)


def kappa_star(alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""Reduced thermal conductivity (eq. A4).

    .. math:: \kappa^* = \frac{1 + c^*}{\nu_2^* - \frac{2d}{d-1}\zeta^*}
    """
    a, scalar = check_alpha(alpha)
    d = check_dim(dim)
    k = (1 + np.asarray(c_star(a, d))) / (
        np.asarray(nu2_star(a, d)) - 2 * d / (d - 1) * np.asarray(zeta_star(a, d))
    )
    return float_or_array(k, scalar)


def mu_star(alpha: ArrayLike, dim: int) -> FloatOrArray:
    r"""Reduced diffusive heat conductivity (eq. A5).

    .. math::
        \mu^* = 2\zeta^*\left[\kappa^* + \frac{(d-1)c^*}{2d\zeta^*}\right]
                \left[\frac{2(d-1)}{d}\nu_2^* - 3\zeta^*\right]^{-1}

    The numerator is expanded to :math:`2\zeta^*\kappa^* + (d-1)c^*/d`, which is finite
    at :math:`\alpha = 1` where :math:`\zeta^* = c^* = 0`.
    """
    a, scalar = check_alpha(alpha)
    d = check_dim(dim)
    z = np.asarray(zeta_star(a, d))
    num = 2 * z * np.asarray(kappa_star(a, d)) + (d - 1) * np.asarray(c_star(a, d)) / d
    den = 2 * (d - 1) / d * np.asarray(nu2_star(a, d)) - 3 * z
    return float_or_array(num / den, scalar)


def _elastic_prefactor(dim: int, sigma: float) -> float:
    r""":math:`\Gamma(d/2)\,\pi^{-(d-1)/2}\,\sigma^{-(d-1)}`, common to eqs. A1 and A2."""
    return math.gamma(dim / 2) * math.pi ** (-(dim - 1) / 2) * sigma ** (-(dim - 1))


def eta0(temperature: ArrayLike, dim: int, sigma: float = 1.0) -> FloatOrArray:
    r"""Elastic shear viscosity of the dilute gas (eq. A1), mass ``m = 1``.

    .. math:: \eta_0 = \frac{2+d}{8}\Gamma(d/2)\pi^{-(d-1)/2}\sqrt{m T}\,\sigma^{-(d-1)}

    Parameters
    ----------
    temperature
        Temperature ``T`` (energy units), positive.
    dim
        Dimension, 2 or 3.
    sigma
        Particle diameter, positive.
    """
    d = check_dim(dim)
    s = check_positive(sigma, "sigma")
    t, scalar = check_positive_array(temperature, "temperature")
    return float_or_array((2 + d) / 8 * _elastic_prefactor(d, s) * np.sqrt(t), scalar)


def kappa0(temperature: ArrayLike, dim: int, sigma: float = 1.0) -> FloatOrArray:
    r"""Elastic thermal conductivity of the dilute gas (eq. A2), mass ``m = 1``.

    .. math::
        \kappa_0 = \frac{d(d+2)^2}{16(d-1)}\Gamma(d/2)\pi^{-(d-1)/2}\sqrt{T/m}\,\sigma^{-(d-1)}
    """
    d = check_dim(dim)
    s = check_positive(sigma, "sigma")
    t, scalar = check_positive_array(temperature, "temperature")
    return float_or_array(
        d * (d + 2) ** 2 / (16 * (d - 1)) * _elastic_prefactor(d, s) * np.sqrt(t), scalar
    )


@dataclass(frozen=True)
class TransportCoefficients:
    """The reduced Navier-Stokes coefficients at one ``alpha`` and ``dim``.

    Attributes
    ----------
    alpha, dim
        Coefficient of restitution and dimension.
    c_star, zeta_star, eta_star, kappa_star, mu_star
        Reduced coefficients (dimensionless), see the module functions.
    model
        Name of the coefficient set in :data:`COEFFICIENT_MODELS`.
    """

    alpha: float
    dim: int
    c_star: float
    zeta_star: float
    eta_star: float
    kappa_star: float
    mu_star: float
    model: str = "granular"

    def as_dict(self) -> dict[str, float | int | str]:
        """All attributes as a plain dictionary (for output metadata)."""
        return dict(asdict(self))


def _granular(alpha: float, dim: int) -> TransportCoefficients:
    return TransportCoefficients(
        alpha=alpha,
        dim=dim,
        c_star=float(c_star(alpha, dim)),
        zeta_star=float(zeta_star(alpha, dim)),
        eta_star=float(eta_star(alpha, dim)),
        kappa_star=float(kappa_star(alpha, dim)),
        mu_star=float(mu_star(alpha, dim)),
        model="granular",
    )


def _elastic(alpha: float, dim: int) -> TransportCoefficients:
    """Elastic transport (eta* = kappa* = 1, mu* = 0) with the inelastic cooling rate."""
    return TransportCoefficients(
        alpha=alpha,
        dim=dim,
        c_star=float(c_star(alpha, dim)),
        zeta_star=float(zeta_star(alpha, dim)),
        eta_star=1.0,
        kappa_star=1.0,
        mu_star=0.0,
        model="elastic",
    )


@dataclass(frozen=True)
class KineticRates:
    r"""The reduced rates of a BGK-type kinetic model, chosen from Appendix A.

    The model (``ns_granular.kinetic``) relaxes at :math:`\nu = \nu^* nT/\eta_0(T)` to
    a target whose heat flux is :math:`(1 - \mathrm{Pr})\,q` and cools through a drag
    at :math:`\zeta = \zeta^* nT/\eta_0(T)`.  Its Chapman-Enskog expansion gives

    .. math::
        \eta^*_K = \frac{1}{\nu^* + \zeta^*/2}, \quad
        \kappa^*_K = \frac{d-1}{d\,(\mathrm{Pr}\,\nu^* - \zeta^*/2)}, \quad
        \mu^*_K = \frac{\zeta^* \kappa^*_K}{\mathrm{Pr}\,\nu^*},

    so :math:`\nu^* = 1/\eta^* - \zeta^*/2` makes :math:`\eta^*_K = \eta^*` exactly,
    and the Shakhov model's Pr makes :math:`\kappa^*_K = \kappa^*` too.

    Attributes
    ----------
    nu_star
        Reduced relaxation rate.
    prandtl
        Prandtl factor of the heat-flux relaxation (1: BGK).
    """

    nu_star: float
    prandtl: float

    def coefficients(self, alpha: float, dim: int, model: str) -> TransportCoefficients:
        """The model's own Navier-Stokes coefficients (its Chapman-Enskog limit)."""
        z = float(zeta_star(alpha, dim))
        kappa = (dim - 1) / (dim * (self.prandtl * self.nu_star - z / 2))
        return TransportCoefficients(
            alpha=alpha,
            dim=dim,
            c_star=0.0,  # the model's homogeneous cooling state is a Maxwellian
            zeta_star=z,
            eta_star=1 / (self.nu_star + z / 2),
            kappa_star=kappa,
            mu_star=z * kappa / (self.prandtl * self.nu_star),
            model=model,
        )


def kinetic_rates(alpha: float, dim: int, *, prandtl_corrected: bool) -> KineticRates:
    """The rates that give the model Appendix A's eta* (and kappa* if Pr-corrected)."""
    z = float(zeta_star(alpha, dim))
    nu = 1 / float(eta_star(alpha, dim)) - z / 2
    if not prandtl_corrected:
        return KineticRates(nu_star=nu, prandtl=1.0)
    pr = ((dim - 1) / (dim * float(kappa_star(alpha, dim))) + z / 2) / nu
    return KineticRates(nu_star=nu, prandtl=pr)


def _bgk(alpha: float, dim: int) -> TransportCoefficients:
    """The Navier-Stokes limit of the inelastic BGK model (Pr = 1)."""
    return kinetic_rates(alpha, dim, prandtl_corrected=False).coefficients(alpha, dim, "bgk")


def _shakhov(alpha: float, dim: int) -> TransportCoefficients:
    """The Navier-Stokes limit of the inelastic Shakhov model (eta*, kappa* exact)."""
    rates = kinetic_rates(alpha, dim, prandtl_corrected=True)
    return rates.coefficients(alpha, dim, "shakhov")


#: Registry of coefficient sets, looked up by name in :func:`transport_coefficients`.
COEFFICIENT_MODELS: dict[str, Callable[[float, int], TransportCoefficients]] = registry(
    "coefficient",
    COEFFICIENT_NAMES,
    {
        "granular": _granular,
        "elastic": _elastic,
        "bgk": _bgk,
        "shakhov": _shakhov,
    },
)


def transport_coefficients(
    alpha: float, dim: int, *, model: str = "granular"
) -> TransportCoefficients:
    """Reduced coefficients at scalar ``alpha`` from the named coefficient set.

    Parameters
    ----------
    alpha
        Coefficient of restitution in (0, 1].
    dim
        Dimension, 2 or 3.
    model
        ``"granular"``: Appendix A of the paper.  ``"elastic"``: the paper's comparison
        case of section IV, with eta* = kappa* = 1 and mu* = 0 but the inelastic cooling
        rate zeta*(alpha).  ``"bgk"``, ``"shakhov"``: the Navier-Stokes limits of the
        kinetic models (:class:`KineticRates`).
    """
    try:
        factory = COEFFICIENT_MODELS[model]
    except KeyError:
        msg = f"unknown coefficient model {model!r}; registered: {sorted(COEFFICIENT_MODELS)}"
        raise ValueError(msg) from None
    a, scalar = check_alpha(alpha)
    if not scalar:
        msg = f"transport_coefficients takes a scalar alpha, got shape {a.shape}"
        raise ValueError(msg)
    return factory(float(a), check_dim(dim))
