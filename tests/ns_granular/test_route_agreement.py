"""Every claimed error is a bound: the two 1D routes (Newton and time integration), for
every normal-stress closure, against a finer grid and against each other.

If each route's claim :math:`e` bounds its distance from the exact solution, then two
results differ by at most the sum of their claims.  Against a finer grid of the same
route (whose own error is far below the default grid's, the spectral scheme converging
exponentially) this is :math:`|Q - Q_\\text{fine}| \\le e + e_\\text{fine}`; against the
other route, :math:`|Q_\\text{Newton} - Q_\\text{evolve}| \\le e_\\text{Newton} +
e_\\text{evolve}`.  The nonlinear solver's own tolerance is part of a claim: a
reference converged to round-off checks it where the grid's error is not the larger.
"""

from __future__ import annotations

import math
from functools import cache

import pytest

from ns_granular.core.names import RHEOLOGY_NAMES
from ns_granular.core.results import RunResult
from ns_granular.core.scene import AnalyticShear, Scene
from ns_granular.navier_stokes.closures import get_rheology
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady
from ns_granular.navier_stokes.schemes import get_scheme
from ns_granular.navier_stokes.shear_state import error_keys

SCENE = Scene(0.95, 2, L_over_Lc=1.2, initial=AnalyticShear())
#: The finer grid of each check, over the spectral default (21 points).
FINE_GRID = 29
ROUTES = ("newton", "evolve")
#: A claim this large would pass every check: the default grid's claims are 1e-11 to
#: 1e-7 (m_max, the largest, is a maximum over the grid points).
VACUOUS_CLAIM = 1e-5


@cache
def route(name: str, rheology: str, grid: int | None = None) -> RunResult:
    fine = grid is not None
    if name == "newton":
        return solve_steady(
            SteadyConfig(SCENE, grid=grid, rheology=rheology, error_estimate=not fine)
        )
    res = evolve(EvolveConfig(SCENE, grid=grid, rheology=rheology, error_estimate=not fine))
    assert res.success, res.message
    return res


def _keys(rheology: str) -> tuple[str, ...]:
    return error_keys(get_rheology(rheology))


# the time integrations on the finer grid (about 12 s each) run with the slow tests;
# Newton checks every closure on the finer grid in the default run, and the routes'
# agreement (below) checks the time integration's claims on the default grid
CASES = [
    pytest.param(name, rheology, marks=pytest.mark.slow) if name == "evolve" else (name, rheology)
    for name in ROUTES
    for rheology in RHEOLOGY_NAMES
]


@pytest.mark.parametrize(("name", "rheology"), CASES)
def test_claim_bounds_distance_from_a_finer_grid(name: str, rheology: str) -> None:
    assert FINE_GRID > get_scheme("spectral").default_grid
    res, fine = route(name, rheology), route(name, rheology, FINE_GRID)
    for k in _keys(rheology):
        claim = res.error(k)
        assert math.isfinite(claim), k
        assert claim < VACUOUS_CLAIM, (k, claim)
        assert abs(res.values[k] - fine.values[k]) <= claim, (k, res.values[k], fine.values[k])


@pytest.mark.parametrize("rheology", RHEOLOGY_NAMES)
def test_claims_bound_the_distance_between_routes(rheology: str) -> None:
    newton, evolved = route("newton", rheology), route("evolve", rheology)
    for k in _keys(rheology):
        gap = abs(newton.values[k] - evolved.values[k])
        assert gap <= newton.error(k) + evolved.error(k), (k, gap, newton.error(k))


def test_newton_claim_includes_the_solver_tolerance() -> None:
    """At d = 3 the grid's error of the cooling ratio is below Newton's own tolerance; a
    reference converged to round-off on the same grid checks the claim."""
    scene = Scene(0.95, 3, L_over_Lc=1.2)
    default = solve_steady(SteadyConfig(scene))
    tight = solve_steady(SteadyConfig(scene, tol=1e-15, error_estimate=False))
    for k in error_keys(get_rheology("newtonian")):
        assert abs(default.values[k] - tight.values[k]) <= default.error(k), k
