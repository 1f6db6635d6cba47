"""The benchmarks' own kernels and reference values, held to the library's."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from dsmc import kernels as K
from dsmc.core import CANDIDATE_ROUNDINGS, DSMCConfig, DSMCSimulation
from ns_granular.core.scene import Scene
from study_loader import load_benchmark

flights = load_benchmark("dsmc_free_flights")

#: Free flights of a gas with many candidates a cell a step, 60 mean free times: R is
#: 0.12% +- 0.07% below the Boltzmann gas's at 100 per cell, 2.3% +- 0.14% at 10 per
#: cell; 0.6% is 7 sigma from the first and far from the second.
MANY_PER_CELL_R_TOLERANCE = 0.006


@pytest.mark.parametrize("rounding", sorted(CANDIDATE_ROUNDINGS))
def test_free_flight_pass_is_the_library_collision_pass(rounding) -> None:
    """Same draws, same collisions, bit for bit; every collision files two flights."""
    cfg = DSMCConfig(Scene(0.9, 2, L=3.2), 4000, cell_size=0.16, dt=0.09, seed=3, rounding=rounding)
    sim = DSMCSimulation(cfg)
    for _ in range(5):
        sim.step()
    s = sim.state
    code = CANDIDATE_ROUNDINGS[rounding]
    lib = [a.copy() for a in (s.vel, s.gmax, s.remainder, s.rng)]
    bench = [a.copy() for a in lib]
    none = np.zeros((0, 2), np.int64)
    vel, gmax, remainder, rng = lib
    n_lib = K.collide_cells(
        s.pos, vel, sim.cell_offsets, gmax, remainder, sim.candidate_rate, cfg.alpha, rng,
        np.zeros(3), K.PARTNER_CELL, none, np.zeros(2), False, code,
    )  # fmt: skip
    ids = np.repeat(np.arange(cfg.particles), 2).reshape(-1, 2)
    last = np.zeros((cfg.particles, 2), np.int64)  # all collided at step 0, with no one
    last[:, 1] = -1
    hist = np.zeros(flights.MAX_STEPS + 2, np.int64)
    vel, gmax, remainder, rng = bench
    n_bench = flights.flight_pass(
        vel,
        sim.cell_offsets,
        gmax,
        remainder,
        sim.candidate_rate,
        cfg.alpha,
        rng,
        code,
        ids,
        7,
        last,
        hist,
    )
    assert n_bench == n_lib > 100
    for a, b in zip(lib, bench, strict=True):
        np.testing.assert_array_equal(a, b)
    assert hist[:-1].sum() == 2 * n_lib
    # flights of 7 steps, and of 0 for second collisions in the step, the only repeats
    assert hist[7] + hist[0] == 2 * n_lib
    assert hist[-1] <= hist[0]


def test_boltzmann_ratio_by_quadrature() -> None:
    """<nu><1/nu> with nu(v) = <|v - w|> computed as a 2D integral over w."""

    def nu(v: float) -> float:
        def integrand(r: float, phi: float) -> float:  # w - v in polar coordinates
            w2 = v * v + r * r + 2 * v * r * math.cos(phi)
            return r * r * math.exp(-w2 / 2) / (2 * math.pi)

        return integrate.dblquad(integrand, 0, 2 * math.pi, 0, 12)[0]

    speeds = np.linspace(0.0, 6.0, 25)
    nus = np.array([nu(v) for v in speeds])
    weight = speeds * np.exp(-(speeds**2) / 2)
    ratio = integrate.simpson(nus * weight, x=speeds) * integrate.simpson(weight / nus, x=speeds)
    assert flights.boltzmann_ratio() == pytest.approx(ratio, rel=1e-3)


def test_many_per_cell_flights_are_the_boltzmann_gas() -> None:
    """At 100 per cell the flights' R is the Boltzmann gas's; at 10 per cell it is
    below it by more than the tolerance (the benchmark's finding, about 2%)."""
    target = flights.boltzmann_ratio()
    many = flights.flights(0.16, 0.09, 100, "carry", run=60.0)
    few = flights.flights(0.16, 0.09, 10, "carry", run=60.0)
    assert many["R"] == pytest.approx(target, rel=MANY_PER_CELL_R_TOLERANCE)
    assert few["R"] < target * (1 - MANY_PER_CELL_R_TOLERANCE)
