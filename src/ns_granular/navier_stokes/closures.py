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
:mod:`ns_granular.navier_stokes.pde` (:math:`\tilde\eta = (\eta^*/2)\sqrt{\tilde T}`), the extra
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

from ns_granular.core.names import RHEOLOGY_NAMES
from ns_granular.core.observables import ShearObservables
from ns_granular.core.registry import lookup, registry
from ns_granular.navier_stokes.problem import linear_response

if TYPE_CHECKING:
    from ns_granular.navier_stokes.problem import SteadyProblem

__all__ = [
    "NORMAL_STRESS_KEYS",
    "RHEOLOGIES",
    "NormalStressCorrection",
    "Rheology",
    "corrected_values",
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
    r"""A closure for the normal stresses of the one-dimensional shear state.

    With :math:`g = \eta^{*2}/(4\tilde n^2\tilde T)` (so that the shear number is
    :math:`m = g\,a^2`, a = :math:`\partial_l\tilde u_y`) and
    :math:`\Theta = \varpi_3\,\partial_l^2\tilde T + \varpi_5(\partial_l\tilde T)^2/\tilde T`,

    .. math::
        \frac{T_{xx}}{T} - 1 = -\frac{2}{d}\,c\,g a^2 + \Bigl(1 - \frac1d\Bigr) g\,\Theta,
        \qquad
        \frac{T_{yy}}{T} - 1 = \frac{2(d-1)}{d}\,c\,g a^2 - \frac1d\, g\,\Theta,

    and :math:`\Pi_{xx} = \tilde n\tilde T\,(T_{xx}/T - 1)`.

    Attributes
    ----------
    name
        Registry name.
    shear
        c, the shear term (:math:`\varpi_2/2`); zero with the thermal terms is
        Navier-Stokes.
    thermal2, thermal1
        :math:`\varpi_3` and :math:`\varpi_5`, the Burnett terms in
        :math:`\partial^2 T` and :math:`(\partial T)^2` (the :math:`\varpi_4` term
        multiplies the pressure gradient, which vanishes on the Navier-Stokes state).
    description
        One line for help texts.
    """

    name: str
    shear: float
    thermal2: float = 0.0
    thermal1: float = 0.0
    description: str = ""

    @property
    def newtonian(self) -> bool:
        return self.shear == 0.0 and self.thermal2 == 0.0 and self.thermal1 == 0.0

    @staticmethod
    def shear_number(
        n: NDArray[Any], T: NDArray[Any], dudx: NDArray[Any], eta_star: float
    ) -> NDArray[Any]:
        r""":math:`m = (\tilde\eta a/\tilde p)^2 = \eta^{*2} a^2/(4\tilde n^2\tilde T)`."""
        return eta_star**2 * dudx**2 / (4 * n**2 * T)

    def normal_stresses(
        self, profiles: dict[str, NDArray[Any]], eta_star: float, dim: int
    ) -> tuple[NDArray[Any], NDArray[Any]]:
        """T_xx/T and T_yy/T from the profiles ``n``, ``T``, ``dudx``, ``dTdx``,
        ``d2Tdx2`` (reduced units, derivatives in l)."""
        n, T = profiles["n"], profiles["T"]
        g = eta_star**2 / (4 * n**2 * T)
        shear = self.shear * g * profiles["dudx"] ** 2
        thermal = g * (
            self.thermal2 * profiles["d2Tdx2"] + self.thermal1 * profiles["dTdx"] ** 2 / T
        )
        txx = 1 - 2 * shear / dim + (1 - 1 / dim) * thermal
        tyy = 1 + 2 * (dim - 1) * shear / dim - thermal / dim
        return txx, tyy

    def pi_xx(self, profiles: dict[str, NDArray[Any]], eta_star: float, dim: int) -> NDArray[Any]:
        r""":math:`\Pi_{xx} = \tilde n\tilde T(T_{xx}/T - 1)` (reduced units)."""
        txx, _ = self.normal_stresses(profiles, eta_star, dim)
        return profiles["n"] * profiles["T"] * (txx - 1)


#: Registered rheologies.  ``maxwell``: stress relaxation at the rate that gives the
#: model's viscosity (Maxwell / BGK / Grad's 13 moments; the Burnett shear terms of
#: Maxwell molecules, varpi_2 = 2, exactly; elastic hard spheres have 2.028).
#: ``burnett``: the same plus the thermal Burnett terms with the elastic
#: Maxwell-molecule coefficients varpi_3 = 3, varpi_5 = 3 (hard spheres: 2.418, 0.219):
#: an estimate of their size, not a granular closure.
RHEOLOGIES: dict[str, Rheology] = registry(
    "rheology",
    RHEOLOGY_NAMES,
    {
        "newtonian": Rheology("newtonian", 0.0, description="Navier-Stokes: P_xx = p"),
        "maxwell": Rheology(
            "maxwell", 1.0, description="stress relaxation: P_xx = p (1 - (2/d) (eta a/p)^2)"
        ),
        "burnett": Rheology(
            "burnett",
            1.0,
            3.0,
            3.0,
            description="maxwell + thermal Burnett terms (Maxwell molecules, elastic)",
        ),
    },
)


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
    solve_change
        The change of each value over the last refinement step of the correction's
        linear solve (:func:`ns_granular.navier_stokes.problem.linear_response`): the
        scale of its remaining error.
    """

    fields: NDArray[np.float64]
    delta: NDArray[np.float64]
    beta: float
    values: dict[str, float]
    observables: ShearObservables
    solve_change: dict[str, float]


def _cos2_amplitude(f: NDArray[Any], cos2: NDArray[Any]) -> float:
    r""":math:`2\langle (f - 1)\cos 2k_m x'\rangle`, as the DSMC measures it."""
    return 2 * float(np.mean((f - 1) * cos2))


def _ddx(problem: SteadyProblem, profile: NDArray[Any], lx: float) -> NDArray[Any]:
    """d/dl of one profile with the problem's own discretisation."""
    data = np.zeros((4, problem.grid, 1))
    data[0, :, 0] = profile
    return problem.eq.x_derivative(data, lx)[0, :, 0]


def _profiles(problem: SteadyProblem, fields: NDArray[Any], lx: float) -> dict[str, NDArray[Any]]:
    n, _, uy, T = np.asarray(fields, float).reshape(4, problem.grid)
    dT = _ddx(problem, T, lx)
    return {
        "n": n,
        "T": T,
        "dudx": _ddx(problem, uy, lx),
        "dTdx": dT,
        "d2Tdx2": _ddx(problem, dT, lx),
    }


def normal_stress_rate(
    problem: SteadyProblem, fields: NDArray[Any], R: float, rheology: Rheology
) -> NDArray[Any]:
    r"""What the closure adds to the time derivative of the fields (4N values):
    :math:`-\tilde n^{-1}\partial_l\Pi_{xx}` in the u_x rows, zero elsewhere (the
    energy equation's :math:`\Pi_{xx}\partial_l u_x` vanishes with u_x in the steady
    state and is of third order about the HCS)."""
    N = problem.grid
    lx = problem.l_M(R)
    prof = _profiles(problem, fields, lx)
    pi = rheology.pi_xx(prof, problem.eq.coefficients.eta_star, problem.dim)
    out = np.zeros(4 * N)
    out[N : 2 * N] = -_ddx(problem, pi, lx) / prof["n"]
    return out


def normal_stress_correction(
    problem: SteadyProblem,
    fields: NDArray[Any],
    R: float,
    rheology: Rheology,
    *,
    jac: NDArray[Any] | None = None,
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
    jac
        The steady Jacobian at ``fields`` (with the two zero auxiliary unknowns), where
        the caller has it already.
    """
    N = problem.grid
    f0 = np.asarray(fields, float).reshape(-1)
    extra = np.concatenate([normal_stress_rate(problem, f0, R, rheology), [0.0, 0.0]])
    if rheology.newtonian:
        delta = np.zeros(4 * N + 2)
        values, obs, beta = corrected_values(problem, f0, f0, R, rheology)
        solve_change = dict.fromkeys(values, 0.0)
    else:
        z = np.concatenate([f0, [0.0, 0.0]])
        delta, previous = linear_response(
            lambda zz: problem.residual(zz, R),
            problem.jacobian(z, R) if jac is None else jac,
            z,
            -extra,
        )
        values, obs, beta = corrected_values(problem, f0, f0 + delta[: 4 * N], R, rheology)
        before, _, _ = corrected_values(problem, f0, f0 + previous[: 4 * N], R, rheology)
        solve_change = {k: abs(v - before[k]) for k, v in values.items()}
    f1 = f0 + delta[: 4 * N]
    return NormalStressCorrection(
        f1.reshape(4, N), delta[: 4 * N].reshape(4, N), beta, values, obs, solve_change
    )


def corrected_values(
    problem: SteadyProblem,
    f0: NDArray[Any],
    f1: NDArray[Any],
    R: float,
    rheology: Rheology,
) -> tuple[dict[str, float], ShearObservables, float]:
    """The values of the corrected state ``f1`` of the Navier-Stokes state ``f0``, the
    corrected state's observables and beta."""
    lx = problem.l_M(R)
    eta_star = problem.eq.coefficients.eta_star
    d = problem.dim
    x = problem.x(R)
    obs, beta = problem.observables(f1, R)
    prof = _profiles(problem, f1, lx)
    txx, tyy = rheology.normal_stresses(prof, eta_star, d)
    cos2 = np.cos(4 * math.pi * (x - obs.phase) / lx)
    # the pressure-only reading: n and u kept, T from P_xx uniform on the NS state
    obs0, _ = problem.observables(f0, R)
    prof0 = _profiles(problem, f0, lx)
    txx0, _ = rheology.normal_stresses(prof0, eta_star, d)
    t_po = prof0["T"] / txx0
    t_po /= np.mean(prof0["n"] * t_po) / np.mean(prof0["n"])
    cos2_0 = np.cos(4 * math.pi * (x - obs0.phase) / lx)
    p = prof["n"] * prof["T"]
    shear_number = rheology.shear_number(prof["n"], prof["T"], prof["dudx"], eta_star)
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
        "m_max": float(np.max(shear_number)),
        "A_T_pressure_only": _cos2_amplitude(t_po, cos2_0),
    }
    return values, obs, beta
