"""The normal-stress closure: Navier-Stokes limit, HCS spectrum, grid convergence,
time integration against Newton, and the closure's own formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ns_granular.core.scene import Scene
from ns_granular.core.theory import transverse_growth_rate
from ns_granular.core.transport import eta_star
from ns_granular.navier_stokes.closures import (
    RHEOLOGIES,
    Rheology,
    get_rheology,
    normal_stress_correction,
    normal_stress_rate,
)
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady
from ns_granular.navier_stokes.problem import SteadyProblem, fd_jacobian

MAXWELL = get_rheology("maxwell")
KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio")


def test_registry_lists_names_on_error() -> None:
    with pytest.raises(ValueError, match="maxwell"):
        get_rheology("grad26")
    assert RHEOLOGIES["newtonian"].newtonian


@pytest.mark.parametrize("dim", [2, 3])
def test_zero_coefficient_is_navier_stokes_exactly(dim) -> None:
    scene = Scene(0.9, dim, L_over_Lc=1.3)
    ns = solve_steady(SteadyConfig(scene, error_estimate=False))
    prob = SteadyProblem(0.9, dim, ns.fields.shape[1], scheme="spectral")
    zero = normal_stress_correction(prob, ns.fields, 1.3, Rheology("zero", 0.0))
    assert np.array_equal(zero.fields, ns.fields)
    for k in KEYS:
        assert zero.values[k] == ns.values[k]
    assert zero.values["a_xx"] == 0.0
    assert zero.values["A_T_pressure_only"] == pytest.approx(ns.values["A_T"], abs=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_hcs_spectrum_is_unchanged(dim) -> None:
    """The closure is quadratic in the shear: its Jacobian at the HCS vanishes, so the
    transverse rate zeta* - eta* k^2 / 2 (and every longitudinal rate) is Navier-Stokes'."""
    prob = SteadyProblem(0.9, dim, 17, scheme="spectral")
    R = 1.3
    hcs = prob.hcs()
    jc = fd_jacobian(lambda f: normal_stress_rate(prob, f, R, MAXWELL), hcs)
    assert np.max(np.abs(jc)) < 1e-9
    jt = prob.time_jacobian(hcs, R) + jc
    ev = np.sort(np.linalg.eigvals(jt).real)[::-1]
    k_m = 2 * math.pi / prob.l_M(R)
    sigma = float(transverse_growth_rate(k_m, 0.9, dim))
    assert ev[0] == pytest.approx(sigma, rel=1e-6)
    ev_ns = np.sort(np.linalg.eigvals(prob.time_jacobian(hcs, R)).real)[::-1]
    np.testing.assert_allclose(ev, ev_ns, atol=1e-9)


def test_thermal_burnett_terms_are_higher_order_in_k_about_the_hcs() -> None:
    """The burnett entry's thermal terms are linear about the HCS: a temperature mode
    cos(k l) drives u_x at the rate varpi_3 (eta*^2/4)(1 - 1/d) k^3 sin(k l), against
    Navier-Stokes' pressure coupling k sin(k l).  Measured on the discrete operator at
    two box sizes: the closure's coupling falls like k^3 (ratio 8 when k halves) and
    is a relative O(k^2) of the pressure term, so the HCS growth rates change only at
    higher order in k."""
    burnett = get_rheology("burnett")
    es = float(eta_star(0.9, 2))
    couplings = []
    for R in (3.0, 6.0):
        prob = SteadyProblem(0.9, 2, 17, scheme="spectral")
        hcs = prob.hcs()
        N = prob.grid
        k = 2 * math.pi / prob.l_M(R)
        jc = fd_jacobian(lambda f, prob=prob, R=R: normal_stress_rate(prob, f, R, burnett), hcs)
        dT = np.zeros(4 * N)
        dT[3 * N :] = np.cos(k * prob.x(R))
        rate = (jc @ dT)[N : 2 * N]
        expected = -3 * es**2 / 4 * (1 - 1 / 2) * k**3 * np.sin(k * prob.x(R))
        np.testing.assert_allclose(rate, expected, atol=1e-6 * k**3)
        couplings.append(np.max(np.abs(rate)))
    assert couplings[0] / couplings[1] == pytest.approx(8.0, rel=1e-3)


def test_shear_number_and_normal_stresses_of_a_sine_flow() -> None:
    """Uniform n = T = 1 and u~ = sqrt(2) w sin(k l): a = sqrt(2) w k cos(k l), so
    m = eta*^2 w^2 k^2 (1 + cos 2kl) / 4 and T_xx/T = 1 - (2/d) m, whose cos 2kl
    amplitude is -(2/d) eta*^2 w^2 k^2 / 4 (hand-derived; d = 2 and 3)."""
    es = float(eta_star(0.9, 2))
    w, k = 0.8, 0.3
    l = np.linspace(0, 2 * math.pi / k, 64, endpoint=False)
    a = math.sqrt(2) * w * k * np.cos(k * l)
    one = np.ones_like(l)
    prof = {"n": one, "T": one, "dudx": a, "dTdx": 0 * l, "d2Tdx2": 0 * l}
    m = Rheology.shear_number(one, one, a, es)
    np.testing.assert_allclose(m, es**2 * w**2 * k**2 * (1 + np.cos(2 * k * l)) / 4, atol=1e-15)
    for d in (2, 3):
        txx, tyy = MAXWELL.normal_stresses(prof, es, d)
        amp = 2 * np.mean((txx - 1) * np.cos(2 * k * l))
        assert amp == pytest.approx(-(2 / d) * es**2 * w**2 * k**2 / 4, rel=1e-12)
        # traceless, T_zz = T_xx in 3D: (d - 1) T_xx + T_yy = d T
        np.testing.assert_allclose((d - 1) * txx + tyy, d, rtol=1e-14)
        np.testing.assert_allclose(MAXWELL.pi_xx(prof, es, d), txx - 1, rtol=1e-12, atol=1e-15)


def test_thermal_burnett_terms_of_a_cosine_temperature() -> None:
    """n = 1, no flow, T = 1 + e cos(2kl): Theta = varpi_3 T'' + varpi_5 T'^2 / T, and
    T_xx/T - 1 = (1 - 1/d) eta*^2 Theta / (4 T), T_yy/T - 1 = -(1/d) eta*^2 Theta / (4 T)."""
    es, e, k = 1.0, 0.05, 0.3
    l = np.linspace(0, 2 * math.pi / k, 64, endpoint=False)
    T = 1 + e * np.cos(2 * k * l)
    dT = -2 * k * e * np.sin(2 * k * l)
    d2T = -4 * k**2 * e * np.cos(2 * k * l)
    prof = {"n": np.ones_like(l), "T": T, "dudx": 0 * l, "dTdx": dT, "d2Tdx2": d2T}
    burnett = get_rheology("burnett")
    theta = 3 * d2T + 3 * dT**2 / T
    for d in (2, 3):
        txx, tyy = burnett.normal_stresses(prof, es, d)
        np.testing.assert_allclose(txx - 1, (1 - 1 / d) * theta / (4 * T), rtol=1e-12)
        np.testing.assert_allclose(tyy - 1, -theta / (4 * T * d), rtol=1e-12)


@pytest.fixture(scope="module")
def corrected():
    scene = Scene(0.95, 2, L_over_Lc=1.2)
    return solve_steady(SteadyConfig(scene, rheology="maxwell"))


def test_corrected_state_balances_x_momentum(corrected) -> None:
    """To first order the corrected state has P_xx = n T (1 - (2/d) m) uniform: its
    2 k_m amplitude is of second order in m (m_max = 0.03 here), so well below |a_xx|,
    and a_xx = -(A_T - A_n) to that order."""
    v = corrected.values
    assert abs(v["A_Pxx"]) < 0.1 * abs(v["a_xx"])
    assert v["a_xx"] == pytest.approx(-(v["A_T"] - v["A_n"]), rel=0.1)
    assert v["A_T"] > v["A_n"]
    assert v["Txx_over_T"] < 1 < v["Tyy_over_T"]


def test_corrected_values_converge_exponentially_in_the_grid() -> None:
    scene = Scene(0.95, 2, L_over_Lc=1.2)
    vals = {
        g: solve_steady(
            SteadyConfig(scene, grid=g, rheology="maxwell", error_estimate=False)
        ).values
        for g in (9, 13, 17, 25)
    }
    for k in ("A_n", "A_T", "a_xx", "A_T_pressure_only"):
        e9, e13, e17 = (abs(vals[g][k] - vals[25][k]) for g in (9, 13, 17))
        assert e13 < e9 / 10
        assert e17 < max(e13 / 10, 1e-10)


@pytest.mark.claims
def test_error_estimate_bounds_the_grid_error(corrected) -> None:
    fine = solve_steady(
        SteadyConfig(corrected.scene, grid=31, rheology="maxwell", error_estimate=False)
    ).values
    for k in ("A_n", "A_T", "a_xx"):
        assert abs(corrected.values[k] - fine[k]) <= corrected.error(k) + 1e-12


def test_time_integration_and_newton_agree_on_the_closure(corrected) -> None:
    """Evolve to the steady state (residual 1e-9) and correct it there: the closure's
    values equal Newton's to the integration's own tolerance (relative 1e-5)."""
    res = evolve(EvolveConfig(corrected.scene, rheology="maxwell", error_estimate=False))
    assert res.success
    for k in ("A_n", "A_T", "omega_tilde", "cooling_ratio", "a_xx", "A_T_pressure_only"):
        assert res.values[k] == pytest.approx(corrected.values[k], rel=1e-5)
    assert res.extra["A_n_newtonian"] == pytest.approx(corrected.extra["A_n_newtonian"], rel=1e-6)


def test_closure_refuses_the_2d_geometry() -> None:
    with pytest.raises(ValueError, match="use geometry 1d"):
        EvolveConfig(Scene(0.95, 2, L_over_Lc=1.2), geometry="2d", rheology="maxwell")
