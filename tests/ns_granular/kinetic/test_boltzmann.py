"""The spectral Boltzmann operator against physics: the elastic Maxwellian, the H
theorem, the BKW solution, the collision rule's energy loss, and the homogeneous
cooling state against the DSMC and the Sonine theory."""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from ns_granular.core.theory import hcs_cooling_per_collision
from ns_granular.core.transport import c_star
from ns_granular.kinetic.boltzmann import (
    MAXWELL,
    BoltzmannOperator,
    HomogeneousState,
    homogeneous_cooling_state,
    linearised_hcs,
)
from ns_granular.kinetic.model import PhaseGrid, conserved

ROOT = Path(__file__).resolve().parents[3]
#: The spectral error of the BKW check at velocity spacing 0.41 (measured: 9e-7 at
#: t = 0.5, 1.2e-9 at spacing 0.34, 1.6e-4 at 0.52): spectral convergence.
BKW_TOL = 1e-5
#: The elastic Maxwellian's |Q| over its peak at velocity spacing 0.51 (measured: 7e-9;
#: 2e-12 at spacing 0.43): spectral convergence.
EQUILIBRIUM_TOL = 3e-8
#: The energy moments of the Fourier-Galerkin sum and of the direct quadrature of the
#: loss against the Maxwellian's exact loss -(1 - alpha^2) d n T (measured: 4.5e-8 and
#: 1e-12 relative on this grid).
ENERGY_TOL = 1e-6
#: Cooling per collision against the DSMC (measured: 3e-4 apart, the DSMC's standard
#: error 1e-4; the Boltzmann value moves by 1e-5 between the 32- and 44-point grids).
COOLING_TOL = 1e-3
#: Against the first Sonine theory, whose a2 is 3e-3 off (measured: 1.1e-3 apart).
SONINE_COOLING_TOL = 5e-3
#: The elastic hard-disk viscosity with the Sonine series converged, over the first
#: Sonine value (Gass, J. Chem. Phys. 54, 1898 (1971)), and the tolerance of the
#: 32-point grid against it (measured: 1.02153 there, 1.02192 on 36 and 40 points).
CONVERGED_SONINE_VISCOSITY = 1.022
VISCOSITY_TOL = 1e-3
#: a2 against the DSMC: three of the seeds' standard errors plus the HCS's grid error
#: (2e-5 between the 32- and 44-point grids).
A2_SIGMAS = 3.0


def grid(nv: int = 40, c_max: float = 8.0) -> PhaseGrid:
    return PhaseGrid(2, 1.0, 1, nv, c_max)


def _velocities(g: PhaseGrid) -> tuple[np.ndarray, np.ndarray]:
    return np.meshgrid(g.c, g.c, indexing="ij")


@cache
def operator(
    nv: int, c_max: float, alpha: float, gamma: float = 1.0, prefactor: float | None = None
) -> BoltzmannOperator:
    """Operators built once per test process (their weights take seconds)."""
    return BoltzmannOperator.on(grid(nv, c_max), alpha, gamma=gamma, prefactor=prefactor)


#: The HCS's grid by alpha: alpha 0.8 needs the sponge, and with it a cut-off of 10
#: (a2 moves by 8e-7 from 40 points at 10 to 48 at 12).
HCS_GRIDS = {0.9: (32, 8.0, False), 0.8: (40, 10.0, True)}


@cache
def hcs(alpha: float) -> HomogeneousState:
    nv, c_max, damped = HCS_GRIDS[alpha]
    return homogeneous_cooling_state(operator(nv, c_max, alpha), grid(nv, c_max), damped=damped)


def test_compiled_sum_is_the_numpy_reference() -> None:
    g = grid(24, 7.0)
    op = operator(24, 7.0, 0.8)
    rng = np.random.default_rng(3)
    cx, cy = _velocities(g)
    f = np.exp(-(cx**2 + cy**2) / 2) * (1 + 0.3 * rng.standard_normal((2, *cx.shape)))
    ref, fast = op.bilinear_reference(f, f[::-1]), op.bilinear(f, f[::-1])
    assert np.max(np.abs(fast - ref)) < 1e-13 * np.max(np.abs(ref))


def test_elastic_maxwellian_is_a_fixed_point() -> None:
    g = grid(40, 10.0)
    f = g.state(np.ones(1), np.array([[0.3, -0.2]]), np.ones(1))
    Q = operator(40, 10.0, 1.0)(f, g)
    assert np.max(np.abs(Q)) < EQUILIBRIUM_TOL * np.max(f)


def test_mass_is_kept_exactly_and_momentum_restored() -> None:
    """G(0, m) = 0: the raw sum has no mass to round-off; the restored operator has no
    momentum either, and its energy moment is the collision rule's loss."""
    g = grid(24, 7.0)
    op = BoltzmannOperator.on(g, 0.7)
    cx, cy = _velocities(g)
    f = np.exp(-((cx - 1) ** 2 + cy**2) / 2) + 0.5 * np.exp(-((cx + 1) ** 2 + (cy - 1) ** 2) / 1.5)
    raw = op.bilinear(f[None], f[None])[0]
    assert abs(g.weight * raw.sum()) < 1e-15 * g.weight * np.abs(raw).sum()
    Q = op(f[None, None], g)
    q = conserved(Q, g)[:, 0]
    scale = g.weight * np.abs(Q).sum()
    assert np.all(np.abs(q[:3]) < 1e-14 * scale)
    assert q[3] == pytest.approx(op.energy_loss(f[None])[0] / 2, rel=1e-12)


@pytest.mark.parametrize("alpha", [0.9, 0.5])
def test_maxwellian_loses_energy_at_the_exact_rate(alpha: float) -> None:
    """For a Maxwellian at n = T = 1 the hard-disk loss is -(1 - alpha^2) d n T per unit
    s (zeta* = (1 - alpha^2)/2 without a2, beta = -2 zeta*): both the Fourier-Galerkin
    sum and the direct quadrature."""
    g = grid(40, 10.0)
    cx, cy = _velocities(g)
    f = np.exp(-(cx**2 + cy**2) / 2) / (2 * math.pi)
    op = operator(40, 10.0, alpha)
    exact = -(1 - alpha**2) * 2
    galerkin = g.weight * np.sum(op.bilinear(f[None], f[None])[0] * (cx**2 + cy**2))
    assert galerkin == pytest.approx(exact, rel=ENERGY_TOL)
    assert op.energy_loss(f[None])[0] == pytest.approx(exact, rel=ENERGY_TOL)


def test_entropy_decreases() -> None:
    """The H theorem: int Q log f < 0 for a distribution off equilibrium (elastic)."""
    g = grid(32, 8.0)
    cx, cy = _velocities(g)
    f = np.exp(-((cx - 1.5) ** 2 + cy**2) / 1.2) + np.exp(-((cx + 1.5) ** 2 + cy**2) / 0.8)
    f = f + 1e-12  # positive where it has fallen to nothing
    Q = operator(32, 8.0, 1.0)(f[None, None], g)[0, 0]
    production = g.weight * np.sum(Q * np.log(f))
    assert production < -1e-3 * g.weight * np.sum(np.abs(Q * np.log(f)))


@pytest.mark.parametrize("t", [0.5, 2.0])
def test_bkw_solution(t: float) -> None:
    """The 2D BKW solution of the elastic Maxwell gas (isotropic kernel 1/(2 pi)):
    f = exp(-v^2/2K)/(2 pi K^2) (2K - 1 + (1 - K) v^2 / 2K), K = 1 - exp(-t/8)/2."""
    g = grid(40, 8.0)
    cx, cy = _velocities(g)
    v2 = cx**2 + cy**2

    def bkw(s: float) -> np.ndarray:
        K = 1 - math.exp(-s / 8) / 2
        return np.exp(-v2 / (2 * K)) / (2 * math.pi * K**2) * (2 * K - 1 + (1 - K) * v2 / (2 * K))

    op = operator(40, 8.0, 1.0, MAXWELL, 1 / (2 * math.pi))
    dt = 1e-4
    dfdt = (bkw(t + dt) - bkw(t - dt)) / (2 * dt)
    Q = op.bilinear(bkw(t)[None], bkw(t)[None])[0]
    assert np.max(np.abs(Q - dfdt)) < BKW_TOL * np.max(np.abs(dfdt))


@pytest.mark.parametrize("alpha", sorted(HCS_GRIDS))
def test_hcs_against_the_dsmc_and_the_sonine_theory(alpha: float) -> None:
    """The cooling per collision within COOLING_TOL of the DSMC's and within
    SONINE_COOLING_TOL of the first Sonine theory's; a2 within the DSMC's error, and off
    the first Sonine value by the amount the DSMC measures (3e-3 at 0.9, 5e-3 at 0.8)."""
    state = hcs(alpha)
    runs = json.loads((ROOT / "docs/data/boltzmann_hcs.json").read_text())["runs"]
    dsmc = runs[f"{alpha:g}"]
    a2 = np.array([r["a2"] for r in dsmc])
    cooling = np.mean([r["dlnT_dtau"] for r in dsmc])
    a2_error = a2.std(ddof=1) / math.sqrt(a2.size)
    assert state.cooling_per_collision == pytest.approx(cooling, rel=COOLING_TOL)
    assert state.cooling_per_collision == pytest.approx(
        hcs_cooling_per_collision(alpha, 2), rel=SONINE_COOLING_TOL
    )
    assert abs(state.a2 - a2.mean()) < A2_SIGMAS * a2_error
    assert 2e-3 < c_star(alpha, 2) / 2 - state.a2 < 5e-3


def test_elastic_viscosity_is_chapman_enskogs() -> None:
    """The linearised operator's shear mode decays at eta* k^2 / 2: eta* from two wave
    numbers is the Chapman-Enskog viscosity with the Sonine series converged, 2.2% above
    the first Sonine approximation (Appendix A's eta_0)."""
    g = grid(32, 8.0)
    op = operator(32, 8.0, 1.0)
    lin = linearised_hcs(op, homogeneous_cooling_state(op, g))
    (k1, k2) = (0.02, 0.01)
    eta = -2 * (lin.rates(k1).transverse - lin.rates(k2).transverse) / (k1**2 - k2**2)
    assert eta == pytest.approx(CONVERGED_SONINE_VISCOSITY, rel=VISCOSITY_TOL)


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="alpha"):
        BoltzmannOperator(1.2, 24, 0.5)
    with pytest.raises(ValueError, match="gamma"):
        BoltzmannOperator(0.9, 24, 0.5, gamma=0.5)
    with pytest.raises(ValueError, match="cutoff"):
        BoltzmannOperator(0.9, 24, 0.5, cutoff=100.0)
    with pytest.raises(ValueError, match="disks"):
        BoltzmannOperator.on(PhaseGrid(3, 1.0, 3, 16, 6.0), 0.9)
