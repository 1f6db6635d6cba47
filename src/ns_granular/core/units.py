r"""Length and time units of the project.

Lengths
-------
The unit of length on the command line and in results is the mean free path of the
reference homogeneous state,

.. math:: \lambda = \frac{1}{\sqrt{2}\, n_H S_d}, \qquad S_2 = 2\sigma,\quad S_3 = \pi\sigma^2,

which for disks is the paper's DSMC unit :math:`(2\sqrt 2 n_H \sigma)^{-1}`.  The PDEs
use the scaled length of eq. (3.1),

.. math:: l = \frac{n_H \sqrt{m\theta}}{2\eta_0(\theta)}\, x ,

which does not depend on time because :math:`\eta_0 \propto \sqrt{\theta}`.  One mean
free path is :math:`l_\lambda = 4\Gamma(\tfrac{d+1}{2}) / (\sqrt 2 (d+2)\Gamma(\tfrac d2))`
scaled units: 0.62666 for d = 2 and 0.63831 for d = 3.

Times
-----
``t`` is physical time.  ``s`` is the scaled time of eq. (3.2), :math:`ds = \nu\,dt/2`
with :math:`\nu = n_H\theta/\eta_0(\theta)` (eq. 3.3).  ``tau`` is the cumulated number
of collisions per particle.  In the homogeneous state the Boltzmann collision frequency
is :math:`\nu_B = (2+d)\nu/4`, so :math:`\tau \approx (2+d) s/2`; in an inhomogeneous
state this is only approximate, and particle simulations count ``tau`` instead.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ns_granular.core.transport import eta0
from ns_granular.core.validate import (
    FloatOrArray,
    check_dim,
    check_positive,
    check_positive_array,
    float_or_array,
)

__all__ = [
    "collision_cross_section",
    "l_per_lambda",
    "l_to_lambda",
    "lambda_to_l",
    "mean_free_path",
    "reference_frequency",
    "s_from_tau",
    "tau_from_s",
]


def collision_cross_section(sigma: float, dim: int) -> float:
    r"""Total cross section :math:`S_d`: :math:`2\sigma` (disks), :math:`\pi\sigma^2` (spheres)."""
    d = check_dim(dim)
    s = check_positive(sigma, "sigma")
    return math.pi ** ((d - 1) / 2) * s ** (d - 1) / math.gamma((d + 1) / 2)


def mean_free_path(n_H: float, sigma: float, dim: int) -> float:
    r"""Mean free path :math:`\lambda = 1/(\sqrt 2 n_H S_d)`, in the units of ``sigma``.

    Parameters
    ----------
    n_H
        Number density, per (length unit)^d, positive.
    sigma
        Particle diameter, positive.
    dim
        Dimension, 2 or 3.
    """
    n = check_positive(n_H, "n_H")
    return 1.0 / (math.sqrt(2.0) * n * collision_cross_section(sigma, dim))


def l_per_lambda(dim: int) -> float:
    """Scaled length ``l`` (eq. 3.1) of one mean free path: 0.62666 (d=2), 0.63831 (d=3)."""
    d = check_dim(dim)
    return 4 * math.gamma((d + 1) / 2) / (math.sqrt(2.0) * (d + 2) * math.gamma(d / 2))


def lambda_to_l(length: ArrayLike, dim: int) -> FloatOrArray:
    """Convert a length in units of the mean free path to scaled units ``l``."""
    arr, scalar = check_positive_array(length, "length")
    return float_or_array(arr * l_per_lambda(dim), scalar)


def l_to_lambda(length: ArrayLike, dim: int) -> FloatOrArray:
    """Convert a length in scaled units ``l`` to units of the mean free path."""
    arr, scalar = check_positive_array(length, "length")
    return float_or_array(arr / l_per_lambda(dim), scalar)


def reference_frequency(theta: ArrayLike, n_H: float, dim: int, sigma: float = 1.0) -> FloatOrArray:
    r"""Characteristic frequency :math:`\nu = n_H\theta/\eta_0(\theta)` of eq. (3.3), m = 1.

    The scaled time advances as :math:`ds/dt = \nu/2`.
    """
    t, scalar = check_positive_array(theta, "theta")
    n = check_positive(n_H, "n_H")
    return float_or_array(n * t / np.asarray(eta0(t, dim, sigma)), scalar)


def tau_from_s(s: ArrayLike, dim: int) -> FloatOrArray:
    r"""Approximate collisions per particle, :math:`\tau \approx (2+d)s/2` (exact in the HCS)."""
    d = check_dim(dim)
    arr = np.asarray(s, dtype=float)
    return float_or_array((2 + d) * arr / 2, arr.ndim == 0)


def s_from_tau(tau: ArrayLike, dim: int) -> FloatOrArray:
    r"""Inverse of :func:`tau_from_s`: :math:`s \approx 2\tau/(2+d)`."""
    d = check_dim(dim)
    arr = np.asarray(tau, dtype=float)
    return float_or_array(2 * arr / (2 + d), arr.ndim == 0)
