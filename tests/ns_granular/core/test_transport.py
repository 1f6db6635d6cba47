"""Appendix A transport coefficients: limits, known values and input validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ns_granular.core import transport as tr

FUNCS = [tr.c_star, tr.zeta_star, tr.nu1_star, tr.nu2_star, tr.eta_star, tr.kappa_star, tr.mu_star]
#: Round-off tolerance for closed-form expressions evaluated at alpha = 1.
EXACT = 1e-14


@pytest.mark.parametrize("dim", [2, 3])
def test_elastic_limit(dim: int) -> None:
    """Stated under eq. A9: eta*, kappa* -> 1 and mu*, zeta* -> 0 as alpha -> 1."""
    assert tr.eta_star(1.0, dim) == pytest.approx(1.0, abs=EXACT)
    assert tr.kappa_star(1.0, dim) == pytest.approx(1.0, abs=EXACT)
    assert tr.mu_star(1.0, dim) == pytest.approx(0.0, abs=EXACT)
    assert tr.zeta_star(1.0, dim) == pytest.approx(0.0, abs=EXACT)
    # and continuously: the deviation is linear in (1 - alpha)
    eps = np.array([1e-3, 1e-4])
    dev = np.abs(np.asarray(tr.eta_star(1 - eps, dim)) - 1)
    assert dev[0] / dev[1] == pytest.approx(10, rel=0.01)


@pytest.mark.parametrize("dim", [2, 3])
def test_zeta_star_leading_order(dim: int) -> None:
    """Without the Sonine correction zeta* = (2+d)(1-alpha^2)/(4d): c* enters at 3c*/32."""
    a = 0.9
    bare = (2 + dim) * (1 - a**2) / (4 * dim)
    assert tr.zeta_star(a, dim) == pytest.approx(bare * (1 + 3 * tr.c_star(a, dim) / 32))
    # c* changes sign at alpha = 1/sqrt(2) (factor 1 - 2 alpha^2)
    assert tr.c_star(1 / math.sqrt(2), dim) == pytest.approx(0.0, abs=EXACT)


def test_elastic_transport_coefficients() -> None:
    """Elastic eta0 and kappa0 (A1, A2) for disks: eta0 = sqrt(T/pi)/(2 sigma), kappa0 = 2 eta0."""
    t = 2.0
    assert tr.eta0(t, 2) == pytest.approx(math.sqrt(t / math.pi) / 2)
    assert tr.kappa0(t, 2) == pytest.approx(2 * math.sqrt(t / math.pi))
    # spheres: eta0 = 5 sqrt(T/pi) / (16 sigma^2)
    assert tr.eta0(t, 3) == pytest.approx(5 / 16 * math.sqrt(t / math.pi))
    # the ratio kappa0/eta0 = d(d+2)/(2(d-1)) (with m = 1) is what the PDE uses
    for d in (2, 3):
        assert tr.kappa0(t, d) / tr.eta0(t, d) == pytest.approx(d * (d + 2) / (2 * (d - 1)))


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.0001, float("nan")])
@pytest.mark.parametrize("func", FUNCS)
def test_bad_alpha(func, bad: float) -> None:
    with pytest.raises(ValueError, match=r"alpha must lie in \(0, 1\]"):
        func(bad, 2)


def test_bad_alpha_elementwise() -> None:
    with pytest.raises(ValueError, match=r"1\.5"):
        tr.eta_star(np.array([0.5, 1.5, 0.9]), 2)


@pytest.mark.parametrize("bad", [1, 4, 2.0, True, "2"])
def test_bad_dim(bad) -> None:
    with pytest.raises(ValueError, match="dim must be 2"):
        tr.zeta_star(0.9, bad)


def test_bad_temperature() -> None:
    with pytest.raises(ValueError, match="temperature must be positive"):
        tr.eta0(np.array([1.0, -1.0]), 2)


def test_registry() -> None:
    c = tr.transport_coefficients(0.9, 3, model="elastic")
    assert (c.eta_star, c.kappa_star, c.mu_star) == (1.0, 1.0, 0.0)
    assert c.zeta_star == tr.zeta_star(0.9, 3)
    with pytest.raises(
        ValueError, match=r"registered: \['bgk', 'elastic', 'granular', 'shakhov'\]"
    ):
        tr.transport_coefficients(0.9, 3, model="nope")


alphas = st.floats(min_value=1e-3, max_value=1.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(a=st.lists(alphas, min_size=1, max_size=8), dim=st.sampled_from([2, 3]))
def test_array_matches_scalar_and_finite(a: list[float], dim: int) -> None:
    arr = np.array(a)
    for func in FUNCS:
        vec = np.asarray(func(arr, dim))
        assert vec.shape == arr.shape
        assert np.all(np.isfinite(vec))
        scal = np.array([func(x, dim) for x in a])
        np.testing.assert_allclose(vec, scal, rtol=1e-14, atol=0)
        assert isinstance(func(a[0], dim), float)


@settings(max_examples=60, deadline=None)
@given(a=alphas, dim=st.sampled_from([2, 3]))
def test_positive_transport(a: float, dim: int) -> None:
    """Viscosity and conductivity stay positive over the whole range (0, 1]."""
    assert tr.eta_star(a, dim) > 0
    assert tr.kappa_star(a, dim) > 0
    assert tr.zeta_star(a, dim) >= 0
