"""The Navier-Stokes models behind their Model (:mod:`ns_granular.navier_stokes.interface`)."""

from __future__ import annotations

import pytest

from ns_granular.core.scene import Scene
from ns_granular.navier_stokes.interface import EVOLVE_GROWTH_TIMES, evolve_s_max

FIG1 = Scene(0.95, 2, L=39.0)


@pytest.mark.parametrize("coefficients", ["granular", "elastic"])
def test_time_integration_is_given_time_near_threshold(coefficients: str) -> None:
    """Near threshold the shear mode grows at sigma = zeta* (1 - (L_c/L)^2), since
    eta* k_c^2 / 2 = zeta* defines L_c, with the scene's own coefficients (the elastic
    set's eta* = 1 moves L_c): solve gives the integration 20 growth times (a floor of
    the default s_max far above threshold)."""
    from ns_granular.navier_stokes.evolve import S_MAX

    R = 1.001
    near = Scene(0.7, 2, L_over_Lc=R, coefficients=coefficients)
    sigma = near.transport.zeta_star * (1 - 1 / R**2)
    assert evolve_s_max(near) == pytest.approx(EVOLVE_GROWTH_TIMES / sigma, rel=1e-9)
    assert evolve_s_max(near) > 5 * S_MAX
    assert evolve_s_max(FIG1) == S_MAX
