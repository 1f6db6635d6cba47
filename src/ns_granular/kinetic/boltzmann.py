r"""The inelastic Boltzmann collision operator of smooth hard disks, Fourier spectral.

Units are those of the kinetic models (:mod:`ns_granular.kinetic.model`): velocities in
:math:`\sqrt{\theta/m}`, the distribution :math:`\tilde f = f\,\theta^{d/2}/n_H`, time
in :math:`s` of eq. (3.2).  With :math:`ds = n_H\theta\,dt/(2\eta_0(\theta))` and
Appendix A's :math:`\eta_0`, the Boltzmann equation
:math:`\partial_t f = \sigma^{d-1} J[f, f]` becomes
:math:`\partial_s\tilde f = \tilde Q(\tilde f, \tilde f)` with, in weak form,

.. math::
    \int \phi(c)\,\tilde Q(f, f)\,dc = \frac{K_d}{2}\iint f(c) f(c_*)
        \int_{S^{d-1}} |g\cdot n|^{\gamma}\,[\phi(c') - \phi(c)]\,dn\,dc\,dc_*, \qquad
    c' = c - \frac{1+\alpha}{2}(g\cdot n)\,n, \quad g = c - c_*,

:math:`K_d = \frac{2+d}{4}\Gamma(d/2)\pi^{-(d-1)/2}` (:math:`1/\sqrt\pi` for disks) and
:math:`\gamma = 1`.  The kernel exponent :math:`\gamma` is a parameter: :math:`\gamma = 0`
is the Maxwell gas, whose elastic operator has the exact BKW solution.

The distribution lives on the periodic extension of the kinetic models' velocity grid
(``nv`` points per axis of spacing ``h``: period ``nv h``), as the Fourier series
:math:`f = \sum_k \hat f_k e^{i\xi_k\cdot c}`, :math:`\xi_k = 2\pi k/(n_v h)`, with the
modes :math:`|k_x|, |k_y| \le (n_v - 1)/2`.  Truncating the relative velocity to
:math:`|g| \le R` and the test function to those modes gives the Fourier-Galerkin form
(Pareschi and Russo, SIAM J. Numer. Anal. 37 (2000) 1217)

.. math::
    \hat Q_k = \frac{K_d}{2}\sum_m G(k, m)\,\hat f_{k-m}\hat f_m, \qquad
    G(k, m) = \int_{|g|\le R} e^{-i\xi_m\cdot g}\int_{S^1}|g\cdot n|^\gamma
        \big[e^{i a (g\cdot n)(\xi_k\cdot n)} - 1\big]\,dn\,dg,

:math:`a = (1+\alpha)/2`.  In the frame :math:`g = s\,n + t\,n_\perp` the inner integral
over the disk is
:math:`F(p, q) = \iint |s|^\gamma e^{-i(sp + tq)} = 4R^{2+\gamma}\int_0^{\pi/2}
\sin^\gamma\varphi\cos^2\varphi\,\cos(pR\sin\varphi)\,\mathrm{sinc}(qR\cos\varphi)\,d\varphi`,
real and even, so that :math:`G` is real and

.. math::
    G(k, m) = \int_{S^1}\big[F(P_m - aP_k, Q_m) - F(P_m, Q_m)\big]\,dn, \qquad
    P = \xi\cdot n,\; Q = \xi\cdot n_\perp.

The :math:`\varphi` integral is Gauss-Legendre (the kink of :math:`|s|^\gamma` sits at an
end), the :math:`n` integral the trapezoidal rule over the half circle (the integrand has
period :math:`\pi`, and is smooth), both spectrally accurate.  Splitting
:math:`\cos(P_m X - aP_k X)` makes each angle's share a product of a matrix of ``k``
and one of ``m``: the weights are a sum of matrix products, computed once per grid.
:math:`G(0, m) = 0` exactly, so the operator keeps the mass to round-off; the momentum
and energy, which the truncation keeps only to its accuracy, are restored by a
Maxwellian times :math:`(1, V, V^2)`: no momentum, and the energy moment of the collision
rule's loss computed directly (:meth:`BoltzmannOperator.energy_loss`), zero for
:math:`\alpha = 1`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ns_granular.core.validate import ParameterError, check_alpha
from ns_granular.kinetic.kernels import spectral_collision_sum
from ns_granular.kinetic.model import (
    DRIFT_MARGIN,
    Array,
    LinearisedHCS,
    LocalFrame,
    Moments,
    PhaseGrid,
    thermal_rate,
    velocity_drift,
)

__all__ = [
    "HARD_DISKS",
    "MAXWELL",
    "BoltzmannOperator",
    "HomogeneousState",
    "boltzmann_prefactor",
    "homogeneous_cooling_state",
    "homogeneous_rhs",
    "linearised_hcs",
    "local_terms",
    "precondition_rate",
    "restore_moments",
    "sponge",
]

#: Kernel exponents: hard disks, and the Maxwell gas of the BKW solution.
HARD_DISKS = 1.0
MAXWELL = 0.0
#: The relative-velocity cut-off over the half period of the velocity grid: the
#: no-aliasing choice R = 2S, half period (3 + sqrt 2) S / 2 of Pareschi and Russo.
CUTOFF_OVER_HALF_PERIOD = 4 / (3 + math.sqrt(2))
#: Quadrature points per radian of the largest phase, and points added, of the angular
#: (n) and the disk (phi) rules.
ANGLES_PER_PHASE = 1.0
PHI_PER_PHASE = 0.5
QUADRATURE_MARGIN = 16
#: Thermal speeds over which the frame's dilation is windowed to zero at the edge of the
#: velocity grid: without it the jump of its coefficient across the periodic extension
#: drives a mode at the corners of the grid that grows at about 0.05 per unit s.
EDGE_WIDTH = 2.0
#: Halvings of the HCS iteration's step after a divergence.
HCS_HALVINGS = 3
#: The sponge (:func:`sponge`): its rate (per unit s) on the velocities farther than
#: the cut-off less this many thermal speeds from the origin.  The truncated operator
#: gives velocities beyond R of the distribution no partners, so modes live there
#: undamped, and the dilation drives them (0.041 +- 1.17i per s at alpha 0.95, 32
#: points, c_max 8, above the shear mode's 0.0486 at k = 0).
SPONGE_MARGIN = 2.5
SPONGE_RATE = 100.0

Complex = NDArray[np.complex128]


def boltzmann_prefactor(dim: int) -> float:
    r""":math:`K_d/2`: the operator's factor in the units of the module docstring."""
    return (2 + dim) / 8 * math.gamma(dim / 2) * math.pi ** (-(dim - 1) / 2)


@dataclass(frozen=True)
class BoltzmannOperator:
    """The spectral collision operator on the velocity grid of a
    :class:`~ns_granular.kinetic.model.PhaseGrid`.

    Parameters
    ----------
    alpha
        Coefficient of normal restitution, in (0, 1].
    nv, h
        Velocity points per axis and their spacing (the grid's ``nv`` and ``h``).
    gamma
        Kernel exponent: 1 hard disks (default), 0 the Maxwell gas.
    cutoff
        Relative-velocity cut-off R; None: ``CUTOFF_OVER_HALF_PERIOD`` of the half period.
    angles, phi_points
        Points of the n and phi rules; None: from the largest phase
        (``ANGLES_PER_PHASE``, ``PHI_PER_PHASE``, ``QUADRATURE_MARGIN``).
    prefactor
        The operator's factor; None: :func:`boltzmann_prefactor` of disks.
    """

    alpha: float
    nv: int
    h: float
    gamma: float = HARD_DISKS
    cutoff: float | None = None
    angles: int | None = None
    phi_points: int | None = None
    prefactor: float | None = None
    modes: NDArray[np.int64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        a, scalar = check_alpha(self.alpha)
        if not scalar or not 0 < float(a) <= 1:
            msg = f"{{alpha}} = {self.alpha!r}: the Boltzmann operator needs a scalar in (0, 1]"
            raise ParameterError(msg, "alpha")
        if self.nv < 8 or not self.h > 0:
            msg = f"{{nv}} = {self.nv}, h = {self.h}: need at least 8 points of positive spacing"
            raise ParameterError(msg, "nv")
        if self.gamma not in (MAXWELL, HARD_DISKS):
            msg = f"{{gamma}} = {self.gamma}: the kernel exponent is 0 (Maxwell) or 1 (disks)"
            raise ParameterError(msg, "gamma")
        if self.cutoff is None:
            object.__setattr__(self, "cutoff", CUTOFF_OVER_HALF_PERIOD * self.half_period)
        if not 0 < float(self.cutoff) <= 2 * self.half_period:  # type: ignore[arg-type]
            msg = (
                f"{{cutoff}} = {self.cutoff}: the relative-velocity cut-off must lie in "
                f"(0, {2 * self.half_period:g}] (the period of the velocity grid)"
            )
            raise ParameterError(msg, "cutoff")
        phase = self.largest_phase
        if self.angles is None:
            object.__setattr__(
                self, "angles", math.ceil(ANGLES_PER_PHASE * phase) + QUADRATURE_MARGIN
            )
        if self.phi_points is None:
            n_phi = math.ceil(PHI_PER_PHASE * phase * math.pi / 4) + QUADRATURE_MARGIN
            object.__setattr__(self, "phi_points", n_phi)
        if self.prefactor is None:
            object.__setattr__(self, "prefactor", boltzmann_prefactor(2))
        K = (self.nv - 1) // 2
        kx, ky = np.meshgrid(np.arange(-K, K + 1), np.arange(-K, K + 1), indexing="ij")
        object.__setattr__(self, "modes", np.stack([kx.ravel(), ky.ravel()], axis=1))

    @classmethod
    def on(cls, grid: PhaseGrid, alpha: float, **options: float | int | None) -> BoltzmannOperator:
        """The operator on the velocity grid of ``grid`` (d = 2)."""
        if grid.dim != 2:
            msg = f"{{dim}} = {grid.dim}: the Boltzmann operator is built for disks (d = 2)"
            raise ParameterError(msg, "dim")
        return cls(alpha, grid.nv, grid.h, **options)  # type: ignore[arg-type]

    @property
    def half_period(self) -> float:
        """Half the period of the velocity grid's extension."""
        return self.nv * self.h / 2

    @property
    def xi_unit(self) -> float:
        """The wave-number spacing of the velocity Fourier series."""
        return 2 * math.pi / (self.nv * self.h)

    @property
    def largest_phase(self) -> float:
        """The largest phase :math:`R\\,|\\xi_m - a(\\xi_k\\cdot n)n|` of the weights."""
        K = (self.nv - 1) // 2
        a = (1 + self.alpha) / 2
        return float(self.cutoff) * (1 + a) * math.sqrt(2) * K * self.xi_unit  # type: ignore[arg-type]

    @cached_property
    def weights(self) -> Array:
        """The weights G(k, m) of the module docstring, shape (modes, modes)."""
        R, gamma = float(self.cutoff), self.gamma  # type: ignore[arg-type]
        a = (1 + self.alpha) / 2
        x, w = np.polynomial.legendre.leggauss(int(self.phi_points))  # type: ignore[arg-type]
        phi = np.pi / 4 * (x + 1)
        wphi = np.pi / 4 * w * 4 * R ** (2 + gamma) * np.sin(phi) ** gamma * np.cos(phi) ** 2
        X, Y = R * np.sin(phi), R * np.cos(phi)
        xi = self.xi_unit * self.modes.astype(float)
        n_angles = int(self.angles)  # type: ignore[arg-type]
        G = np.zeros((len(xi), len(xi)))
        for theta in np.pi * np.arange(n_angles) / n_angles:
            n = np.array([math.cos(theta), math.sin(theta)])
            P, Q = xi @ n, xi @ np.array([-n[1], n[0]])
            # full circle = twice the half circle: weight 2 pi / angles per node
            common = (2 * np.pi / n_angles) * wphi * np.sinc(np.outer(Q, Y) / np.pi)
            PX = np.outer(P, X)
            aPX = a * PX
            left = np.concatenate([np.cos(aPX) - 1, np.sin(aPX)], axis=1)
            right = np.concatenate([common * np.cos(PX), common * np.sin(PX)], axis=1)
            G += left @ right.T
        return G

    @cached_property
    def _pair_index(self) -> NDArray[np.int64]:
        """For each (k, m), the index of the mode k - m (-1: outside the set)."""
        K = (self.nv - 1) // 2
        side = 2 * K + 1
        diff = self.modes[:, None, :] - self.modes[None, :, :]
        inside = np.all(np.abs(diff) <= K, axis=2)
        idx = (diff[..., 0] + K) * side + (diff[..., 1] + K)
        return np.where(inside, idx, -1)

    def coefficients(self, f: Array) -> Complex:
        """The Fourier coefficients of the set's modes of ``f`` (..., nv, nv)."""
        K, nv = (self.nv - 1) // 2, self.nv
        F = np.fft.fft2(f) / nv**2
        ix = np.r_[np.arange(nv - K, nv), np.arange(0, K + 1)]
        return F[..., ix[:, None], ix[None, :]].reshape(*f.shape[:-2], -1)

    def values(self, Fk: Complex) -> Array:
        """The grid values of the set's Fourier coefficients ``Fk`` (..., modes)."""
        K, nv = (self.nv - 1) // 2, self.nv
        side = 2 * K + 1
        F = np.zeros((*Fk.shape[:-1], nv, nv), dtype=complex)
        ix = np.r_[np.arange(nv - K, nv), np.arange(0, K + 1)]
        F[..., ix[:, None], ix[None, :]] = Fk.reshape(*Fk.shape[:-1], side, side)
        return np.real(np.fft.ifft2(F) * nv**2)

    def bilinear_reference(self, f: Array, g: Array) -> Array:
        """:math:`\\tilde Q(f, g)` with numpy (f at c, g at c_*), without the moment
        restoration; arrays of shape (..., nv, nv)."""
        Ff, Fg = self.coefficients(f), self.coefficients(g)
        idx = self._pair_index
        inside = idx >= 0
        shifted = np.where(inside, Ff[..., np.maximum(idx, 0)], 0)
        Qk = np.einsum("km,...km,...m->...k", self.weights, shifted, Fg)
        return float(self.prefactor) * self.values(Qk)  # type: ignore[arg-type]

    def bilinear(self, f: Array, g: Array) -> Array:
        """:math:`\\tilde Q(f, g)`, compiled; what :meth:`bilinear_reference` computes."""
        Ff, Fg = self.coefficients(f), self.coefficients(g)
        shape = Ff.shape
        Ff2 = np.ascontiguousarray(Ff.reshape(-1, shape[-1]))
        Fg2 = np.ascontiguousarray(Fg.reshape(-1, shape[-1]))
        out = np.empty_like(Ff2)
        spectral_collision_sum(self.weights, self._pair_index, Ff2, Fg2, out)
        return float(self.prefactor) * self.values(out.reshape(shape))  # type: ignore[arg-type]

    @cached_property
    def _radial(self) -> dict[float, Array]:
        """The radial weights of :meth:`radial_weights`, by power, as they are asked for."""
        return {}

    def radial_weights(self, power: float) -> Array:
        r""":math:`H_p(m) = \int_{|g|\le R}|g|^p e^{-i\xi_m\cdot g}\,dg
        = 2\pi\int_0^R \rho^{1+p} J_0(|\xi_m|\rho)\,d\rho` per mode (Gauss-Legendre in
        :math:`\rho`, as many points as the two rules of the weights together)."""
        if power not in self._radial:
            from scipy.special import j0

            R = float(self.cutoff)  # type: ignore[arg-type]
            points = int(self.phi_points) + int(self.angles)  # type: ignore[arg-type]
            x, w = np.polynomial.legendre.leggauss(points)
            rho, w = R / 2 * (x + 1), R / 2 * w
            xi = self.xi_unit * np.hypot(*self.modes.T.astype(float))
            self._radial[power] = 2 * np.pi * (j0(np.outer(xi, rho)) @ (w * rho ** (1 + power)))
        return self._radial[power]

    def loss_frequency(self, f: Array) -> Array:
        r"""The loss term's rate :math:`\nu(c)` (``Q = gain - \nu f``) of a distribution
        (..., nv, nv): :math:`K_d/2\,C_\gamma\int_{|g|\le R} |g|^\gamma f(c - g)\,dg`,
        with :math:`C_\gamma = \int|\cos|^\gamma` over the circle (4 or :math:`2\pi`),
        the convolution summed in Fourier space."""
        circle = 4.0 if self.gamma == HARD_DISKS else 2 * math.pi
        F = self.coefficients(f) * self.radial_weights(self.gamma)
        return float(self.prefactor) * circle * self.values(F)  # type: ignore[arg-type]

    def pair_moment(self, f: Array, power: float) -> Array:
        r""":math:`\iint f(c) f(c - g)\,|g|^p\,dc\,dg` over the operator's disk
        :math:`|g| \le R`, at each position of ``f`` (..., nv, nv): the Fourier sum
        :math:`(2L)^2\sum_m |\hat f_m|^2 H_p(m)` (:meth:`radial_weights`; the grid sum
        of the pairs converges only algebraically, :math:`|g|^p` being singular at the
        origin)."""
        F = self.coefficients(f)
        pairs = np.sum(np.abs(F) ** 2 * self.radial_weights(power), axis=-1)
        return (2 * self.half_period) ** 2 * pairs

    def energy_loss(self, f: Array) -> Array:
        r"""The energy moment :math:`\int c^2 \tilde Q(f, f)\,dc` at each position of
        ``f`` (..., nv, nv), from the collision rule's loss,
        :math:`-\frac{K_d}{8}(1-\alpha^2)\,C'_\gamma\iint f f\,|g|^{2+\gamma}`
        (:meth:`pair_moment`), :math:`C'_\gamma = \int|\cos|^{2+\gamma}` over the
        circle (8/3 or :math:`\pi`)."""
        circle = 8 / 3 if self.gamma == HARD_DISKS else math.pi
        pairs = self.pair_moment(f, 2 + self.gamma)
        return -float(self.prefactor) / 4 * (1 - self.alpha**2) * circle * pairs  # type: ignore[arg-type]

    def __call__(self, f: Array, grid: PhaseGrid) -> Array:
        """:math:`\\tilde Q(f, f)` of a state (component, position, c_x, c_y) with its
        mass and momentum at zero and its energy moment the collision rule's loss
        (:meth:`energy_loss`)."""
        Q = self.bilinear(f[0], f[0])[None]
        return restore_moments(Q, f, grid, self.energy_loss(f[0]))


def sponge(
    operator: BoltzmannOperator,
    grid: PhaseGrid,
    *,
    margin: float = SPONGE_MARGIN,
    rate: float = SPONGE_RATE,
) -> Array:
    """The sponge's rate per velocity point (nv, nv): ``rate`` where the speed exceeds
    the operator's cut-off less ``margin``, zero inside."""
    radius = np.hypot(grid.c[:, None], grid.c[None, :])
    return rate * (radius > float(operator.cutoff) - margin)  # type: ignore[arg-type]


def local_terms(
    f: Array, operator: BoltzmannOperator, grid: PhaseGrid, damping: Array | float
) -> tuple[Array, Array]:
    r"""The local terms of the theta frame at :math:`\beta = 0` and their
    :math:`\beta` derivative (the frame's dilation), for a state (component, position,
    c_x, c_y).

    The first is the collision operator plus the sponge ``damping`` (:func:`sponge`)
    relaxing to the local Maxwellian, :math:`\tilde Q - \sigma\,(f - f_M)`, with the
    moments of the operator's call (:class:`BoltzmannOperator`): the sponge, where the
    truncated operator has no collisions, changes neither mass, momentum nor the energy
    loss.
    """
    frame = LocalFrame.of(f, grid)
    Q = operator.bilinear(f[0], f[0])[None] - damping * (f - frame.maxwellian[None])
    Q = restore_moments(Q, f, grid, operator.energy_loss(f[0]))
    return Q, dilation(frame, f, grid)


def restore_moments(Q: Array, f: Array, grid: PhaseGrid, energy: Array) -> Array:
    """``Q`` plus the local Maxwellian of ``f`` times (1, V, V^2) that sets its mass and
    peculiar momentum to zero and its energy moment to ``energy`` (per position)."""
    frame = LocalFrame.of(f, grid)
    want = np.zeros((grid.nx, 4))
    want[:, 3] = energy  # with no mass or momentum, sum V^2 Q = sum c^2 Q
    return frame.match(Q, want, grid)


@dataclass(frozen=True)
class HomogeneousState:
    """The homogeneous cooling state of the Boltzmann operator in the theta frame.

    Attributes
    ----------
    f
        The distribution, shape (1, 1, nv, nv) on ``grid``.
    grid
        The homogeneous grid (one position) of ``f``.
    beta
        :math:`d\\ln\\theta/ds`, that is :math:`-2\\zeta^*`.
    a2
        Fourth cumulant, :math:`\\langle c^4\\rangle/(d(d+2)T^2) - 1`.
    collision_rate
        Collisions per particle per unit s (hard disks).
    residual
        Largest :math:`|\\partial_s f|` over the largest f at the end.
    """

    f: Array
    grid: PhaseGrid
    beta: float
    a2: float
    collision_rate: float
    residual: float

    @property
    def cooling_per_collision(self) -> float:
        """:math:`d\\ln\\theta/d\\tau`, with tau the collisions per particle."""
        return self.beta / self.collision_rate


def edge_window(grid: PhaseGrid, width: float = EDGE_WIDTH) -> Array:
    """One in the bulk, falling as :math:`\\sin^2` to zero over ``width`` thermal speeds
    below the edge of the velocity grid's period (the frame's dilation, see
    :func:`~ns_granular.kinetic.model.velocity_drift`)."""
    edge = grid.c_max + grid.h / 2
    x = np.clip((edge - np.abs(grid.c)) / width, 0.0, 1.0)
    return np.sin(np.pi / 2 * x) ** 2


def dilation(frame: LocalFrame, f: Array, grid: PhaseGrid) -> Array:
    """The beta derivative of the theta frame, :math:`\\nabla_c\\cdot(c f)/2`, with the
    coefficient windowed at the edge (:func:`edge_window`)."""
    half = np.full(grid.nx, 0.5)
    return velocity_drift(frame, f, half, np.zeros((grid.nx, 2)), grid, window=edge_window(grid))


def homogeneous_rhs(
    f: Array, operator: BoltzmannOperator, grid: PhaseGrid, damping: Array | float = 0.0
) -> tuple[Array, float]:
    """:math:`\\partial_s f` of a homogeneous state and the beta that holds its
    temperature, with the sponge ``damping`` (:func:`sponge`; 0: none)."""
    Q, dilation_ = local_terms(f, operator, grid, damping)
    beta = -thermal_rate(f, Q, grid) / thermal_rate(f, dilation_, grid)
    return Q + beta * dilation_, beta


def _relax(
    f: Array,
    operator: BoltzmannOperator,
    grid: PhaseGrid,
    dt: float,
    tol: float,
    steps: int,
    damping: Array | float,
) -> tuple[Array, float, float]:
    """Preconditioned pseudo-time steps to ``tol``: (f, beta, residual; nan: diverged)."""
    _, beta = homogeneous_rhs(f, operator, grid, damping)
    inverse = 1 / (1 + dt * precondition_rate(f, operator, grid, beta, damping))
    residual = math.inf
    for _ in range(steps):
        rhs, beta = homogeneous_rhs(f, operator, grid, damping)
        residual = float(np.max(np.abs(rhs)) / np.max(f))
        if not math.isfinite(residual):
            return f, beta, math.nan
        if residual < tol:
            break
        f = f + dt * inverse * rhs
    return f, beta, residual


def precondition_rate(
    f: Array,
    operator: BoltzmannOperator,
    grid: PhaseGrid,
    beta: float,
    damping: Array | float = 0.0,
) -> Array:
    r"""The rate that divides each pseudo-time step, per velocity point (nv, nv).

    The largest loss frequency :math:`\nu(c)` over the positions, raised where the
    explicit dilation needs it: a drift mode of rate :math:`i\lambda` on top of a
    damping :math:`\nu` is damped by the step for every :math:`\Delta s` when the rate
    exceeds :math:`(\lambda^2 + \nu^2)/(2\nu)` (with the smallest :math:`\nu` over the
    positions); the spectral dilation reaches
    :math:`\lambda = (\pi/h)\,|\beta|/2\,(|c_x| + |c_y|)` (as the kinetic models'
    iteration, ``DRIFT_MARGIN``).  The sponge's ``damping`` comes on top.
    """
    nu = operator.loss_frequency(f[0])
    low, high = nu.min(axis=0), nu.max(axis=0)
    w = edge_window(grid) * np.abs(grid.c)
    drift = math.pi / grid.h * abs(beta) / 2 * (w[:, None] + w[None, :])
    return damping + np.maximum(high, DRIFT_MARGIN * (drift**2 + low**2) / (2 * low))


def homogeneous_cooling_state(
    operator: BoltzmannOperator,
    grid: PhaseGrid,
    *,
    dt: float = 2.0,
    tol: float = 1e-8,
    max_steps: int = 2000,
    damped: bool = False,
) -> HomogeneousState:
    """The HCS of the operator on the velocity grid of ``grid`` (its ``nx`` is ignored).

    Pseudo-time steps from the Maxwellian, each divided by one plus ``dt`` times the loss
    frequency (the stiff part, exactly), to a residual below ``tol``; the fixed point
    does not depend on ``dt``, which is halved (up to ``HCS_HALVINGS`` times) if the
    iteration diverges.  ``damped``: with the sponge (:func:`sponge`), which alpha 0.8
    needs (without it a mode at the grid's corners grows; it moves a2 by 3e-5 at
    alpha 0.9).  Raises ``RuntimeError`` if it does not converge.
    """
    grid = PhaseGrid(grid.dim, grid.l_M, 1, grid.nv, grid.c_max)
    start = grid.state(np.ones(1), np.zeros((1, 2)), np.ones(1))
    damping = sponge(operator, grid) if damped else 0.0
    for attempt in range(HCS_HALVINGS + 1):
        step = dt / 2**attempt
        f, beta, residual = _relax(start, operator, grid, step, tol, max_steps, damping)
        if math.isfinite(residual):
            break
    if not residual < tol:
        msg = (
            f"the HCS iteration stopped at residual {residual:.2e} (tol {tol:g}, dt down "
            f"to {step:g}); raise max_steps or the velocity grid's c_max"
        )
        raise RuntimeError(msg)
    mom = Moments.of(f, grid)
    c2 = grid.c[:, None] ** 2 + grid.c[None, :] ** 2
    T = float(mom.T[0])
    m4 = grid.weight * float(np.sum(c2**2 * f[0, 0])) / float(mom.n[0])
    # collisions per particle: the loss rate, 4 K_d/2 <|g|> n for disks
    pairs = float(operator.pair_moment(f[0], 1.0)[0])
    rate = 4 * float(operator.prefactor) * pairs / float(mom.n[0])  # type: ignore[arg-type]
    return HomogeneousState(
        f=f,
        grid=grid,
        beta=beta,
        a2=m4 / (8 * T**2) - 1,
        collision_rate=rate,
        residual=residual,
    )


#: Columns of the Jacobian evaluated together (each costs two positions of the sum).
JACOBIAN_BATCH = 256
#: Central-difference step of the Jacobian, relative to the largest value of the HCS.
JACOBIAN_STEP = 1e-6


def linearised_hcs(operator: BoltzmannOperator, state: HomogeneousState) -> LinearisedHCS:
    """The Boltzmann equation linearised about its HCS
    (:class:`~ns_granular.kinetic.model.LinearisedHCS`).

    The Jacobian of the local terms (the restored operator plus the HCS's beta times
    the dilation) by central differences, ``JACOBIAN_BATCH`` columns at a time as the
    positions of one evaluation, with a sponge (``SPONGE_RATE``, ``SPONGE_MARGIN``) where
    the truncated operator has no collisions.  The sponge leaks momentum slowly (the
    shear mode's rate at k = 0 moves by 1e-6 to 1e-5 per s): read the viscosity from the
    difference of two wave numbers.  The Navier-Stokes root it starts from is Appendix
    A's.
    """
    from ns_granular.core.transport import transport_coefficients

    g1, f0, beta = state.grid, state.f, state.beta
    size = g1.nv**2
    eps = JACOBIAN_STEP * float(np.max(f0))
    jac = np.empty((size, size))
    for first in range(0, size, JACOBIAN_BATCH):
        cols = np.arange(first, min(first + JACOBIAN_BATCH, size))
        grid = PhaseGrid(g1.dim, g1.l_M, 2 * cols.size + 1, g1.nv, g1.c_max)
        f = np.repeat(f0, grid.nx, axis=1)
        flat = f.reshape(1, grid.nx, size)
        flat[0, cols.size + np.arange(cols.size), cols] += eps
        flat[0, np.arange(cols.size), cols] -= eps
        frame = LocalFrame.of(f, grid)
        local = (operator(f, grid) + beta * dilation(frame, f, grid)).reshape(grid.nx, size)
        jac[:, cols] = ((local[cols.size : 2 * cols.size] - local[: cols.size]) / (2 * eps)).T
    jac[np.diag_indices(size)] -= sponge(operator, g1).ravel()
    c = transport_coefficients(operator.alpha, g1.dim)
    return LinearisedHCS(
        jac,
        g1.c,
        components=1,
        dim=g1.dim,
        k_navier_stokes=math.sqrt(2 * c.zeta_star / c.eta_star),
    )
