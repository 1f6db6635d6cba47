"""The 2D model on the paper's Fig. 1 case, and extreme parameters (slow)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ns_granular.core import theory
from ns_granular.core.scene import HCSNoise, Scene
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve
from ns_granular.navier_stokes.trackers import SimulationBlowUp

FIG1 = Scene(0.95, 2, L=39.0, initial=HCSNoise(1e-2, 1))

#: 1D and 2D share the x-discretisation; both stop at residual 1e-8 with slowest
#: relaxation rate ~1e-2, so the steady fields agree to ~1e-6.  Allow 1e-4.
MODEL_AGREEMENT = 1e-4


# the second-order scheme's run repeats the spectral one's checks at three times the cost
@pytest.fixture(
    scope="module",
    params=[pytest.param(("fd2", 32), marks=pytest.mark.slow, id="fd2"), ("spectral", 21)],
)
def fig1_runs(request):
    scheme, grid = request.param
    common = {"scheme": scheme, "grid": grid, "s_max": 5000.0, "steady_tol": 1e-8}
    two = evolve(EvolveConfig(FIG1, geometry="2d", **common))
    one = evolve(EvolveConfig(FIG1, geometry="1d", **common))
    return one, two


def test_fig1_two_band_shear_state(fig1_runs) -> None:
    one, two = fig1_runs
    assert two.success
    assert two.observables.state == "shear"
    labels = list(two.dataset["state"].values)
    assert labels[0] == "hcs" and labels[-1] == "shear"
    assert "vortex" in labels  # this seed passes through the two-vortex state
    # two bands: the density mode at 2 k_m along the gradient, none along the diagonal
    o = two.observables
    along = o.rho_2km_0 if o.direction == "y" else o.rho_0_2km
    assert along == pytest.approx(o.A_n / 2, rel=0.05)
    assert o.rho_km_km < 1e-3 * along
    for key in ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio"):
        a, b = getattr(one.observables, key), getattr(two.observables, key)
        assert b == pytest.approx(a, rel=MODEL_AGREEMENT), key


EXTREMES = [(a, r) for a in (0.99, 0.5) for r in (1.01, 1.6)]


@pytest.mark.slow
@pytest.mark.parametrize(("alpha", "ratio"), EXTREMES)
def test_extremes_end_cleanly(alpha: float, ratio: float) -> None:
    """Each run reaches its state or stops with a clear reason; observables stay finite.

    Above the clustering threshold (alpha = 0.5: L_c,long/L_c = 1.126 < 1.6) the
    Navier-Stokes density collapses; that must be reported as such.
    """
    budget = 60.0
    scene = Scene(alpha, 2, L_over_Lc=ratio, initial=HCSNoise(1e-2, 0))
    cfg = EvolveConfig(scene, s_max=20000.0, wall_budget_s=budget)
    clustering = theory.longitudinal_critical_length(alpha, 2) / theory.critical_length(alpha, 2)
    if ratio > clustering:
        with pytest.raises(SimulationBlowUp, match="clustering threshold"):
            evolve(cfg)
        return
    res = evolve(cfg)
    assert res.stop_reason in ("steady", "s_max", "wall_budget")
    assert res.wall_s < budget + 30  # one tracker interval past the budget at most
    for key, value in res.summary().items():
        if isinstance(value, float) and not key.endswith("_error"):  # NaN: no estimate
            assert math.isfinite(value), key
    assert np.all(np.isfinite(res.state.data))
