r"""Beyond Navier-Stokes: the normal stresses of the free shear state (a registry).

Navier-Stokes keeps :math:`P_{xx} = p = nT` in the steady one-dimensional shear state
(flow along y, gradients along x), so the x-momentum balance :math:`\partial_x P_{xx} =
0` makes nT uniform and :math:`A_T = A_n`.  A sheared gas has normal-stress differences:
the stress relaxes towards :math:`p\,\delta_{ij}` at a finite rate, so the shear rotates
part of it out of the gradient direction.  The derivation is in
``docs/normal_stress_closure.md``; the result, at second order in the shear rate
:math:`a = \partial_x u_y`, is

.. math::
    P_{xx} = p\,\bigl(1 - \tfrac{2}{d}\,c\,m\bigr), \qquad
    P_{yy} = p\,\bigl(1 + \tfrac{2(d-1)}{d}\,c\,m\bigr), \qquad
    P_{zz} = P_{xx}, \qquad m = \Bigl(\frac{\eta a}{p}\Bigr)^2 ,

with :math:`\eta` the model's own shear viscosity and :math:`c = 1` for the Maxwell /
BGK / 13-moment (Grad) stress relaxation (:math:`c = \varpi_2/2`, half the Burnett
coefficient, which is 2 for Maxwell molecules).  In the theta-rescaled variables of
:mod:`ns_granular.pde` (:math:`\tilde\eta = (\eta^*/2)\sqrt{\tilde T}`), the extra
normal stress along the gradient is

.. math:: \Pi_{xx} = -\frac{2}{d}\,c\,m\,\tilde n\tilde T
          = -\frac{c\,\eta^{*2}}{2d}\,\frac{(\partial_l \tilde u_y)^2}{\tilde n}.

It is quadratic in the shear, so it leaves the linear spectrum of the HCS unchanged.

How it is used (well-posedness).  The Burnett equations are linearly unstable at short
wavelengths (Bobylev), so the closure is not put into the time-dependent PDE.  It is
evaluated *perturbatively*, to first order in :math:`c\,m`, on the Navier-Stokes steady
state :math:`z_0`: the x-momentum residual gains :math:`E = -\tilde n^{-1}\partial_l
\Pi_{xx}(z_0)`, and the corrected state is :math:`z_0 + \delta z` with
:math:`J\,\delta z = -E`, J the Jacobian of the steady equations (mass and phase
conditions included).  That is consistent with the closure's own order (it neglects
:math:`O(m^2)`), needs no new time scale, and reproduces Navier-Stokes exactly for
:math:`c = 0`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ns_granular._registry import lookup
from ns_granular.observables import ShearObservables

if TYPE_CHECKING:
    from ns_granular.steady import SteadyProblem

__all__ = [
    "NORMAL_STRESS_KEYS",
    "RHEOLOGIES",
    "NormalStressCorrection",
    "Rheology",
    "get_rheology",
    "normal_stress_correction",
    "normal_stress_rate",
]

#: Observables a non-Newtonian rheology adds to a steady result.
NORMAL_STRESS_KEYS = (
    "a_xx",
    "a_yy",
    "Txx_over_T",
    "Tyy_over_T",
    "A_Pxx",
    "m_max",
    "A_T_pressure_only",
)


@dataclass(frozen=True)
class Rheology:
    """A closure for the normal stresses of the one-dimensional shear state.

    Attributes
    ----------
    name
        Registry name.
    coefficient
        c in :math:`P_{xx} = p(1 - (2/d) c m)`; zero is Navier-Stokes.
    description
        One line for help texts.
    """

    name: str
    coefficient: float
    description: str

    @property
    def newtonian(self) -> bool:
        return self.coefficient == 0.0

    def shear_number(
        self, n: NDArray[Any], T: NDArray[Any], dudx: NDArray[Any], eta_star: float
    ) -> NDArray[Any]:
        r""":math:`m = (\tilde\eta a/\tilde p)^2 = \eta^{*2} a^2/(4\tilde n^2\tilde T)`."""
        return eta_star**2 * dudx**2 / (4 * n**2 * T)

    def normal_stresses(
        self, n: NDArray[Any], T: NDArray[Any], dudx: NDArray[Any], eta_star: float, dim: int
    ) -> tuple[NDArray[Any], NDArray[Any]]:
        r"""T_xx/T and T_yy/T: :math:`1 - (2/d)cm` and :math:`1 + 2(d-1)cm/d`."""
        m = self.coefficient * self.shear_number(n, T, dudx, eta_star)
        return 1 - 2 * m / dim, 1 + 2 * (dim - 1) * m / dim

    def pi_xx(self, n: NDArray[Any], dudx: NDArray[Any], eta_star: float, dim: int) -> NDArray[Any]:
        r""":math:`\Pi_{xx} = -c\,\eta^{*2}(\partial_l u_y)^2/(2d\,\tilde n)` (reduced units)."""
        return -self.coefficient * eta_star**2 * dudx**2 / (2 * dim * n)


#: Registered rheologies.  ``maxwell``: stress relaxation at the rate that gives the
#: model's viscosity (Maxwell / BGK / Grad's 13 moments, Burnett varpi_2 = 2); the
#: Chapman-Enskog value for elastic hard spheres, varpi_2 = 2.028, is 1.4% larger.
RHEOLOGIES: dict[str, Rheology] = {
    "newtonian": Rheology("newtonian", 0.0, "Navier-Stokes: P_xx = p"),
    "maxwell": Rheology("maxwell", 1.0, "stress relaxation: P_xx = p (1 - (2/d) (eta a/p)^2)"),
}


def get_rheology(name: str) -> Rheology:
    """The rheology registered as ``name``; an unknown name lists the registered ones."""
    return lookup(RHEOLOGIES, name, "rheology")


@dataclass(frozen=True)
class NormalStressCorrection:
    """A steady state corrected to first order in the normal-stress closure.

    Attributes
    ----------
    fields
        (4, N) corrected fields n, u_x, u_y, T.
    delta
        (4, N) first-order change of the fields.
    beta, observables
        :math:`d\\ln\\theta/ds` and the shear observables of the corrected state.
    values
        Observables of the corrected state (A_n, A_T, omega_tilde, cooling_ratio,
        energy_ratio) and the normal-stress ones (:data:`NORMAL_STRESS_KEYS`), among
        them ``A_T_pressure_only``: A_T when only the x-momentum balance is corrected,
        the Navier-Stokes density and flow kept (T = P_xx / (n T_xx/T)).
    """

    fields: NDArray[np.float64]
    delta: NDArray[np.float64]
    beta: float
    values: dict[str, float]
    observables: ShearObservables


def _cos2_amplitude(f: NDArray[Any], cos2: NDArray[Any]) -> float:
    r""":math:`2\langle (f - 1)\cos 2k_m x'\rangle`, as the DSMC measures it."""
    return 2 * float(np.mean((f - 1) * cos2))


def _ddx(problem: SteadyProblem, profile: NDArray[Any], lx: float) -> NDArray[Any]:
    """d/dl of one profile with the problem's own discretisation."""
    data = np.zeros((4, problem.grid, 1))
    data[0, :, 0] = profile
    return problem.eq.x_derivative(data, lx)[0, :, 0]


def normal_stress_rate(
    problem: SteadyProblem, fields: NDArray[Any], R: float, rheology: Rheology
) -> NDArray[Any]:
    r"""What the closure adds to the time derivative of the fields (4N values):
    :math:`-\tilde n^{-1}\partial_l\Pi_{xx}` in the u_x rows, zero elsewhere (the
    energy equation's :math:`\Pi_{xx}\partial_l u_x` vanishes with u_x in the steady
    state and is of third order about the HCS)."""
    N = problem.grid
    lx = problem.l_M(R)
    n, _, uy, _ = np.asarray(fields, float).reshape(4, N)
    coeffs = problem.eq.coefficients
    pi = rheology.pi_xx(n, _ddx(problem, uy, lx), coeffs.eta_star, problem.dim)
    out = np.zeros(4 * N)
    out[N : 2 * N] = -_ddx(problem, pi, lx) / n
    return out


def normal_stress_correction(
    problem: SteadyProblem, fields: NDArray[Any], R: float, rheology: Rheology
) -> NormalStressCorrection:
    """First-order correction of a Navier-Stokes steady state by ``rheology``.

    Parameters
    ----------
    problem
        The discrete steady problem the state solves.
    fields
        The Navier-Stokes steady fields (4N values).
    R
        L/L_c.
    rheology
        The closure.
    """
    N = problem.grid
    f0 = np.asarray(fields, float).reshape(-1)
    lx = problem.l_M(R)
    eta_star = problem.eq.coefficients.eta_star
    d = problem.dim

    def ddx(profile: NDArray[Any]) -> NDArray[Any]:
        return _ddx(problem, profile, lx)

    n, _, uy, T = f0.reshape(4, N)
    dudx = ddx(uy)
    x = problem.x(R)
    extra = np.concatenate([normal_stress_rate(problem, f0, R, rheology), [0.0, 0.0]])
    if rheology.newtonian:
        delta = np.zeros(4 * N)
    else:
        z = np.concatenate([f0, [0.0, 0.0]])
        delta = np.linalg.solve(problem.jacobian(z, R), -extra)[: 4 * N]
    f1 = f0 + delta
    obs, beta = problem.observables(f1, R)
    n1, _, uy1, T1 = f1.reshape(4, N)
    a1 = ddx(uy1)
    txx, tyy = rheology.normal_stresses(n1, T1, a1, eta_star, d)
    cos2 = np.cos(4 * math.pi * (x - obs.phase) / lx)
    # the pressure-only reading: n and u kept, T from P_xx uniform on the NS state
    obs0, _ = problem.observables(f0, R)
    txx0, _ = rheology.normal_stresses(n, T, dudx, eta_star, d)
    t_po = T / txx0
    t_po /= np.mean(n * t_po) / np.mean(n)
    cos2_0 = np.cos(4 * math.pi * (x - obs0.phase) / lx)
    p = n1 * T1
    values = {
        **{
            k: float(getattr(obs, k))
            for k in ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio")
        },
        "a_xx": _cos2_amplitude(txx, cos2),
        "a_yy": _cos2_amplitude(tyy, cos2),
        "Txx_over_T": float(np.mean(p * txx) / np.mean(p)),
        "Tyy_over_T": float(np.mean(p * tyy) / np.mean(p)),
        "A_Pxx": _cos2_amplitude(p * txx / np.mean(p * txx), cos2),
        "m_max": float(np.max(rheology.shear_number(n1, T1, a1, eta_star))),
        "A_T_pressure_only": _cos2_amplitude(t_po, cos2_0),
    }
    return NormalStressCorrection(f1.reshape(4, N), delta.reshape(4, N), beta, values, obs)
