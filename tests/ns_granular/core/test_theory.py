"""Analytic theory: the paper's check value, its stated trends, limits and linear spectrum."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ns_granular.core import theory, units
from ns_granular.core import transport as tr


def test_paper_case() -> None:
    """Section IV: alpha = 0.95, d = 2, L = 39 lambda gives L/L_c = 1.205 (3 decimals)."""
    s = theory.free_shear_state(0.95, 2, 39.0)
    assert round(s.L_over_Lc, 3) == 1.205


@pytest.mark.parametrize("dim", [2, 3])
def test_scaled_length_unit(dim: int) -> None:
    """Design notes: l = 0.62666 x/lambda (d=2), 0.63831 x/lambda (d=3)."""
    expected = {2: 0.62666, 3: 0.63831}[dim]
    assert units.l_per_lambda(dim) == pytest.approx(expected, abs=1e-5)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("alpha", [0.5, 0.9, 0.99])
def test_critical_length_two_routes(dim: int, alpha: float) -> None:
    """Eq. (3.18) in physical units over lambda equals 2 pi / k_c converted from l units."""
    n_H, sigma = 0.013, 0.7
    lam = units.mean_free_path(n_H, sigma, dim)
    phys = theory.critical_length_physical(alpha, dim, n_H, sigma)
    assert phys / lam == pytest.approx(theory.critical_length(alpha, dim), rel=1e-13)


@pytest.mark.parametrize("dim", [2, 3])
def test_trends_section_iv(dim: int) -> None:
    """At fixed L/L_c, A grows as alpha decreases; omega~ and the cooling ratio do not move."""
    alphas = [0.99, 0.97, 0.95, 0.9, 0.8]
    states = [theory.free_shear_state(a, dim, L_over_Lc=1.2) for a in alphas]
    A = [s.A for s in states]
    assert all(np.diff(A) > 0)
    for s in states:
        assert s.omega_tilde == pytest.approx(math.sqrt(dim * (1.2**2 - 1)), rel=1e-12)
        assert s.cooling_ratio == pytest.approx(1 / 1.2**2, rel=1e-12)
        assert s.energy_ratio == pytest.approx(1.2**2, rel=1e-12)


def test_elastic_coefficients_remove_alpha_dependence() -> None:
    """Section IV: with eta* = kappa* = 1, mu* = 0, A(L/L_c) is independent of alpha."""
    A = [theory.free_shear_state(a, 2, L_over_Lc=1.3, model="elastic").A for a in (0.99, 0.9, 0.7)]
    np.testing.assert_allclose(A, A[0], rtol=1e-12)
    granular = [theory.free_shear_state(a, 2, L_over_Lc=1.3).A for a in (0.99, 0.7)]
    assert abs(granular[1] / granular[0] - 1) > 0.05  # the granular coefficients do matter


def _spectral_derivative(f: np.ndarray, length: float) -> np.ndarray:
    k = 2 * np.pi * np.fft.rfftfreq(f.size, d=length / f.size)
    return np.fft.irfft(1j * k * np.fft.rfft(f), n=f.size)


def _steady_residuals(s: theory.FreeShearTheory, n_points: int = 64):
    """Residuals of the full nonlinear 1D rescaled-frame equations (design notes).

    Written here independently of the package: the temperature and y-momentum
    equations for a shear flow u = u_y(l) e_y, evaluated with spectral derivatives.
    """
    c = s.coefficients
    d = s.dim
    l = np.arange(n_points) * s.l_M / n_points
    f = s.profiles(l)
    n, T, u = f["n"], f["T"], f["uy"]
    D = lambda g: _spectral_derivative(g, s.l_M)  # noqa: E731
    du = D(u)
    q = -c.kappa_star * np.sqrt(T) * D(T) - c.mu_star * T**1.5 * D(n) / n
    res_T = (
        -s.beta * T
        - 2 * c.zeta_star * n * T**1.5
        + 2 / (d * n) * (c.eta_star / 2) * np.sqrt(T) * du**2
        - (d + 2) / (2 * (d - 1) * n) * D(q)
    )
    res_u = -s.beta / 2 * u + D(c.eta_star / 2 * np.sqrt(T) * du) / n
    return np.max(np.abs(res_T)), np.max(np.abs(res_u))


@pytest.mark.parametrize("dim", [2, 3])
def test_theory_residual_is_higher_order(dim: int) -> None:
    """Put into the full equations, the theory leaves residuals O(A^2) (T) and O(A^1.5) (u).

    The temperature equation is solved by the theory at first order in A and the
    velocity (which is O(A^1/2)) at first order in A times u; so halving A must divide
    the residuals by 4 and 2^1.5.  The slopes are checked to 0.1, which the O(A^3)
    remainder allows at A ~ 1e-3.
    """
    r1, r2 = 1.004, 1.002
    s1 = theory.free_shear_state(0.9, dim, L_over_Lc=r1)
    s2 = theory.free_shear_state(0.9, dim, L_over_Lc=r2)
    (t1, u1), (t2, u2) = _steady_residuals(s1), _steady_residuals(s2)
    logA = math.log(s1.A / s2.A)
    assert math.log(t1 / t2) / logA == pytest.approx(2.0, abs=0.1)
    assert math.log(u1 / u2) / logA == pytest.approx(1.5, abs=0.1)
    # the residual is small against the individual terms, which are O(A)
    assert t1 < 0.1 * s1.A * s1.coefficients.zeta_star


def test_residual_detects_wrong_sign() -> None:
    """Control for the residual test: n and T in phase (wrong sign) leave an O(A) residual."""
    s = theory.free_shear_state(0.9, 2, L_over_Lc=1.004)
    wrong = theory.FreeShearTheory(**{**s.__dict__, "A": -s.A})
    assert _steady_residuals(wrong)[0] > 10 * _steady_residuals(s)[0]


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("alpha", [0.6, 0.9, 0.99])
def test_transverse_rate_changes_sign_at_Lc(dim: int, alpha: float) -> None:
    Lc = theory.critical_length(alpha, dim)
    rate = lambda L: theory.transverse_growth_rate(  # noqa: E731
        theory.fundamental_wavenumber(L, dim), alpha, dim
    )
    assert rate(Lc) == pytest.approx(0.0, abs=1e-14)
    assert rate(Lc * (1 - 1e-6)) < 0 < rate(Lc * (1 + 1e-6))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("alpha", [0.5, 0.9, 0.99])
def test_longitudinal_spectrum(dim: int, alpha: float) -> None:
    """The eigenvalues of the 3x3 operator cross zero at the closed-form k_parallel."""
    k_par = theory.longitudinal_critical_wavenumber(alpha, dim)
    lead = lambda k: theory.longitudinal_growth_rates(k, alpha, dim)[0].real  # noqa: E731
    assert lead(k_par * (1 - 1e-6)) > 0 > lead(k_par * (1 + 1e-6))
    # k -> 0: the modes are conserved density (0), velocity (zeta*), temperature (-zeta*)
    z = tr.zeta_star(alpha, dim)
    np.testing.assert_allclose(
        np.sort(theory.longitudinal_growth_rates(1e-9, alpha, dim).real), [-z, 0, z], atol=1e-8
    )
    # the paper's premise: clustering needs a larger box than shear
    assert theory.longitudinal_critical_length(alpha, dim) > theory.critical_length(alpha, dim)


def test_gamma_sign_matches_density_mode_at_2km() -> None:
    """gamma(k_m) > 0 exactly when the longitudinal mode at 2 k_m is stable."""
    alpha, dim = 0.9, 2
    k_par = theory.longitudinal_critical_wavenumber(alpha, dim)
    for km in (0.4 * k_par, 0.6 * k_par):
        g = theory.gamma(km, alpha, dim)
        stable = theory.longitudinal_growth_rates(2 * km, alpha, dim)[0].real < 0
        assert (g > 0) == stable


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"alpha": 1.0, "dim": 2, "L": 40.0}, "no shear instability"),
        ({"alpha": 1.2, "dim": 2, "L": 40.0}, r"alpha must lie in \(0, 1\)"),
        ({"alpha": 0.9, "dim": 4, "L": 40.0}, "dim must be 2"),
        ({"alpha": 0.9, "dim": 2, "L": -1.0}, "L must be positive"),
        ({"alpha": 0.9, "dim": 2, "L": 10.0}, r"stable to shear at L/L_c = 0\.4"),
        ({"alpha": 0.9, "dim": 2, "L_over_Lc": 4.0}, "gamma"),
        ({"alpha": 0.9, "dim": 2}, "exactly one"),
    ],
)
def test_bad_input(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        theory.free_shear_state(**kwargs)


def test_no_clustering_length_when_kappa_below_mu() -> None:
    """At strong inelasticity (alpha = 0.25, disks) kappa* < mu*: no critical length exists."""
    assert tr.kappa_star(0.25, 2) < tr.mu_star(0.25, 2)
    with pytest.raises(ValueError, match="every wave number"):
        theory.longitudinal_critical_length(0.25, 2)


def test_bad_density() -> None:
    with pytest.raises(ValueError, match="n_H must be positive"):
        theory.critical_length_physical(0.9, 2, 0.0, 1.0)


@settings(max_examples=50, deadline=None)
@given(a=st.lists(st.floats(0.5, 0.999), min_size=1, max_size=6), dim=st.sampled_from([2, 3]))
def test_array_calls(a: list[float], dim: int) -> None:
    arr = np.array(a)
    for func in (
        theory.critical_length,
        theory.critical_wavenumber,
        theory.longitudinal_critical_length,
    ):
        vec = np.asarray(func(arr, dim))
        assert np.all(np.isfinite(vec)) and np.all(vec > 0)
        np.testing.assert_allclose(vec, [func(x, dim) for x in a], rtol=1e-14)
    km = np.asarray(theory.critical_wavenumber(arr, dim)) / 1.1
    g = np.asarray(theory.gamma(km, arr, dim))
    np.testing.assert_allclose(
        g, [theory.gamma(k, x, dim) for k, x in zip(km, a, strict=True)], rtol=1e-13
    )
