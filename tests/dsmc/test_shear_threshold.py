"""DSMC below and above the shear threshold, and the viscosity measurement."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dsmc.core import DSMCConfig, DSMCSimulation
from dsmc.run import Runner
from dsmc.samplers import ModeSampler
from dsmc.viscosity import measure_viscosity
from ns_granular.core.scene import Scene
from ns_granular.core.theory import critical_length, fundamental_wavenumber, transverse_growth_rate

ALPHA = 0.9


def _box(ratio: float, seed: int) -> DSMCConfig:
    m = round(ratio * float(critical_length(ALPHA, 2)) / 0.5)
    return DSMCConfig(Scene(ALPHA, 2, L=0.5 * m), 30 * m * m, cell_size=0.5, dt=0.15, seed=seed)


def _modes(cfg: DSMCConfig, tau: float) -> dict[str, np.ndarray]:
    sampler = ModeSampler()
    Runner(DSMCSimulation(cfg), [sampler], sample_every=2.0).run(tau)
    arr = sampler.arrays()
    # transverse velocity modes (u_y along x and u_x along y), squared, in units of
    # their equilibrium noise level E[a^2] = 4 T / N (T = 1 in simulation units)
    a2 = np.maximum(arr["uy_km_0"] ** 2, arr["ux_0_km"] ** 2)
    return {"tau": arr["tau"], "a2": a2, "noise": np.full_like(a2, 4.0 / cfg.particles)}


def test_below_threshold_stays_at_noise_level() -> None:
    """L = 0.8 L_c: the shear modes only fluctuate.  The bound 30 x noise allows the
    inelastic enhancement of the fluctuations near threshold, yet is 300 times below
    the saturated shear state (a^2 ~ 1)."""
    m = _modes(_box(0.8, seed=2), 150)
    late = m["tau"] > 30
    assert np.mean(m["a2"][late] / m["noise"][late]) < 30


def test_above_threshold_grows_at_linear_rate() -> None:
    """L = 1.2 L_c: the mode grows out of the noise at roughly zeta* - eta* k^2 / 2.

    Fitted while 30 x noise < a^2 < 0.03 (linear regime); s = 2 tau / (2 + d) as in the
    HCS.  'Roughly': 30%, for the fluctuations of a single run.
    """
    cfg = _box(1.2, seed=3)
    m = _modes(cfg, 260)
    window = (m["a2"] > 30 * m["noise"]) & (m["a2"] < 0.03)
    assert window.sum() > 10
    tau, a2 = m["tau"][window], m["a2"][window]
    rate_tau = np.polyfit(tau, 0.5 * np.log(a2), 1)[0]
    k = fundamental_wavenumber(cfg.L, 2)
    expected = transverse_growth_rate(k, ALPHA, 2) * 2 / (2 + 2)
    assert rate_tau == pytest.approx(expected, rel=0.3)
    assert m["a2"][-1] > 100 * m["noise"][-1]


def test_viscosity_measurement_near_eta_star() -> None:
    """The shear-wave decay gives eta_eff within 10% of eta* at coarse settings.

    Cells of lambda/2 overestimate eta by about 5% (see studies/dsmc_viscosity.py);
    the statistical error of two seeds is about 2%.
    """
    m = round(0.8 * float(critical_length(0.95, 2)) / 0.5)
    cfg = DSMCConfig(Scene(0.95, 2, L=0.5 * m), 30 * m * m, cell_size=0.5, dt=0.15, seed=5)
    r = measure_viscosity(cfg, seeds=2, tau_end=40)
    assert r.eta_eff == pytest.approx(r.eta_star, rel=0.10)
    assert r.rate < 0  # the wave decays below L_c
    assert math.isfinite(r.eta_stderr)
