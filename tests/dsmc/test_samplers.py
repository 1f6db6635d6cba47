"""The pair-correlation sampler: against a brute-force count and analytic limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dsmc.core import DSMCConfig, DSMCSimulation
from dsmc.run import run_hcs
from dsmc.samplers import PairSampler, pair_correlations
from ns_granular.core.scene import Scene

#: Sampling error bars allowed for a statistical check (fixed seeds).
Z_MAX = 4.0


def _brute_force(pos, vel, box, m, tags):
    """rho over all same-cell pairs and over (i, nearest allowed partner), by loops."""
    idx = np.minimum((pos * (m / box)).astype(int), m - 1)
    flat = np.ravel_multi_index(idx.T, (m,) * pos.shape[1])
    v2 = np.mean(np.sum(vel * vel, axis=1))
    dots, nearest = [], []
    for i in range(len(pos)):
        best, best_r2 = -1, math.inf
        for j in range(len(pos)):
            if j == i or flat[j] != flat[i]:
                continue
            if j > i:
                dots.append(vel[i] @ vel[j])
            if tags.shape[0] and tags[j, 0] == tags[i, 1]:
                continue
            r2 = float(np.sum((pos[j] - pos[i]) ** 2))
            if r2 < best_r2:
                best, best_r2 = j, r2
        if best >= 0:
            nearest.append(vel[i] @ vel[best])
    return np.mean(dots) / v2, np.mean(nearest) / v2, len(dots)


@pytest.mark.filterwarnings("ignore:the expected mean collision")
@pytest.mark.parametrize(("collisions", "dim"), [("cell", 2), ("nearest", 3)])
def test_pair_correlations_equal_brute_force(collisions: str, dim: int) -> None:
    """After a few steps (sorted state, last-partner tags), the vectorised pass gives the
    loops' correlations to round-off."""
    cfg = DSMCConfig(
        Scene(0.8, dim, L=4.0), 20 * 4**dim, cell_size=1.0, dt=0.15, seed=3,
        collisions=collisions,
    )  # fmt: skip
    sim = DSMCSimulation(cfg)
    for _ in range(30):
        sim.step()
    s = sim.state
    got = pair_correlations(s.pos, s.vel, cfg.L, cfg.cells_per_side, s.tags)
    rho_cell, rho_nearest, pairs = _brute_force(s.pos, s.vel, cfg.L, cfg.cells_per_side, s.tags)
    assert got["pair_count"].sum() == pairs
    assert got["rho_cell"] == pytest.approx(rho_cell, rel=1e-12, abs=1e-14)
    assert got["rho_nearest"] == pytest.approx(rho_nearest, rel=1e-12, abs=1e-14)


def _cell_correlated_gas(rho: float, rng: np.random.Generator, per_cell: int = 30, m: int = 12):
    """Disks sorted by cell, velocities sqrt(rho) u_cell + sqrt(1 - rho) xi (Gaussian)."""
    n = per_cell * m * m
    cell = np.repeat(np.arange(m * m), per_cell)
    ix, iy = np.divmod(cell, m)
    pos = np.column_stack([ix, iy]) + rng.uniform(0.0, 1.0, (n, 2))
    shared = rng.standard_normal((m * m, 2))[cell]
    vel = math.sqrt(rho) * shared + math.sqrt(1 - rho) * rng.standard_normal((n, 2))
    return pos, vel - vel.mean(axis=0), m


@pytest.mark.parametrize("rho", [0.0, 0.05])
def test_gaussian_pair_correlation_and_its_dissipation(rho: float, rng) -> None:
    """Velocities correlated with coefficient rho inside each cell: rho_cell is rho, and
    the energy lost per collision (sum |g|^3 / sum |g|) falls by the fraction rho, since
    the relative velocity is Gaussian at (1 - rho) times the temperature.  Averaged over
    20 independent gases; each check within Z_MAX of the scatter."""
    runs = [pair_correlations(*_cell_correlated_gas(rho, rng)[:2], 12.0, 12) for _ in range(20)]

    def check(name: str, expected: float) -> None:
        v = np.array([r[name] for r in runs])
        assert abs(v.mean() - expected) < Z_MAX * v.std(ddof=1) / math.sqrt(len(v)), name

    check("rho_cell", rho)
    check("dissipation_cell", -rho)
    # the nearest partner is a same-cell pair too
    check("rho_nearest", rho)
    check("dissipation_nearest", -rho)


def test_pair_correlations_needs_sorted_particles(rng) -> None:
    pos, vel, m = _cell_correlated_gas(0.0, rng, m=4)
    with pytest.raises(ValueError, match="sorted by cell"):
        pair_correlations(pos[::-1], vel, 4.0, m)


@pytest.mark.filterwarnings("ignore:the expected mean collision")
def test_pair_sampler_thins_its_schedule() -> None:
    """Sampled every 5 tau while the HCS samples every 0.5; the records join the result."""
    cfg = DSMCConfig(Scene(0.8, 2, L=8.0), 30 * 64, cell_size=1.0, dt=0.15, seed=2)
    h = run_hcs(cfg, 25.0, samplers=[PairSampler(bins=4, every=5.0)])
    taus = h.dataset["rho_cell"].dropna("tau")["tau"].values
    assert len(taus) == 5
    assert np.all(np.diff(taus) >= 5.0)
    assert h.dataset["rho_by_distance"].dims == ("tau", "pairs_bin")


def _rho_cell(alpha: float, per_cell: int, seed: int) -> np.ndarray:
    """rho_cell samples (every 5 tau after the transient) of a short HCS run of spheres
    in a box of 10 lambda with cells of one lambda."""
    cfg = DSMCConfig(Scene(alpha, 3, L=10.0), per_cell * 1000, cell_size=1.0, dt=0.15, seed=seed)
    h = run_hcs(cfg, 60.0, samplers=[PairSampler(every=5.0)])
    rho = h.dataset["rho_cell"].dropna("tau")
    return rho.where(rho["tau"] >= 10.0, drop=True).values


@pytest.mark.filterwarnings("ignore:the expected mean collision")
def test_collisional_correlation_needs_inelasticity_and_falls_with_the_pool() -> None:
    """Random partners: an elastic collision leaves the pair's v_i . v_j unchanged, so the
    elastic gas keeps molecular chaos (rho_cell zero within Z_MAX sigma); an inelastic
    one adds the energy it dissipates to it, spread over the cell's pairs, so at alpha
    0.8 rho_cell is positive and scales as 1 / (particles per cell): the ratio between
    10 and 30 per cell is 3 (measured 3.0 +- 0.1 by studies/dsmc_pair_correlation.py;
    allowed here 2 to 4.5 for two short runs)."""
    elastic = _rho_cell(1.0, 30, seed=4)
    assert abs(elastic.mean()) < Z_MAX * elastic.std(ddof=1) / math.sqrt(len(elastic))
    dense, sparse = _rho_cell(0.8, 30, seed=4).mean(), _rho_cell(0.8, 10, seed=4).mean()
    assert dense > 0
    assert 2.0 < sparse / dense < 4.5
