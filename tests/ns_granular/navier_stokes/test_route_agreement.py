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

import numpy as np
import pytest

from ns_granular.core.names import RHEOLOGY_NAMES
from ns_granular.core.results import RunResult
from ns_granular.core.scene import AnalyticShear, Scene
from ns_granular.navier_stokes.closures import get_rheology
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady
from ns_granular.navier_stokes.problem import SteadyProblem, linear_response, newton_iterate
from ns_granular.navier_stokes.schemes import get_scheme
from ns_granular.navier_stokes.shear_state import (
    SOLVER_SAFETY,
    error_keys,
    residual_sensitivity,
    state_values,
)

#: Every test here checks claimed errors: the CI runs them again on another floating-point
#: path (.ci/run).
pytestmark = pytest.mark.claims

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


#: Residual of the perturbed problems below: far above round-off (1e-14 here), far below
#: where the response leaves first order (the states' fields are of order one).
PERTURBATION = 1e-9
#: The bound is first order: the perturbed solve's change may exceed it by its second
#: order, about PERTURBATION times the first-order change.
FIRST_ORDER_SLACK = 1.01
#: The worst sign pattern reaches this fraction of the bound at least (a closure's
#: correction is held fixed in the bound, so it is not reached exactly there).
WORST_CASE_REACHED = 0.8


@pytest.mark.parametrize("rheology", ["newtonian", "maxwell"])
def test_residual_floor_bounds_every_sign_pattern(rheology: str) -> None:
    """The floor's sensitivity :math:`\\|J^{-T}\\nabla Q\\|_1` against the nonlinear
    problem itself: Newton on :math:`F(z) = p` for residuals p of max-norm
    :data:`PERTURBATION` (random signs, and the worst pattern sign(w)) moves each value
    by at most sensitivity times :math:`\\|p\\|_\\infty`, and the worst pattern reaches it."""
    problem = SteadyProblem(0.95, 2, 21, scheme="spectral")
    R = SCENE.ratio()
    rh = get_rheology(rheology)
    state = solve_steady(SteadyConfig(SCENE, rheology="newtonian"))
    f0 = state.fields.ravel()
    z0 = np.concatenate([f0, [0.0, 0.0]])
    jac = problem.jacobian(z0, R)
    base = state_values(problem, f0, R, rh)
    delta = np.ravel(base.fields) - f0
    keys = error_keys(rh)
    sens = residual_sensitivity(problem, f0, R, rh, delta, jac, keys)
    rng = np.random.default_rng(7)

    def shifted(p: np.ndarray) -> dict:
        z, _ = newton_iterate(
            lambda zz: problem.residual(zz, R) - p,
            lambda zz: problem.jacobian(zz, R),
            z0,
            tol=1e-14,
            max_iter=10,
            what="the perturbed problem",
        )
        return state_values(problem, z[: problem.size], R, rh).values

    for _ in range(3):
        moved = shifted(PERTURBATION * rng.choice([-1.0, 1.0], size=z0.size))
        for k in keys:
            assert abs(moved[k] - base.values[k]) <= FIRST_ORDER_SLACK * sens[k] * PERTURBATION, k
    # the worst sign pattern of the cooling ratio attains its bound
    grad = np.array(
        [
            (state_values(problem, f0 + 1e-6 * np.eye(f0.size)[j], R, rh).values["cooling_ratio"]
             - base.values["cooling_ratio"]) / 1e-6
            for j in range(f0.size)
        ]
        + [0.0, 0.0]
    )  # fmt: skip
    worst = PERTURBATION * np.sign(np.linalg.solve(jac.T, grad))
    change = abs(shifted(worst)["cooling_ratio"] - base.values["cooling_ratio"])
    assert WORST_CASE_REACHED * sens["cooling_ratio"] * PERTURBATION <= change


@pytest.mark.parametrize("seed", range(6))
def test_linear_response_beats_the_finite_difference_jacobian(seed: int) -> None:
    """A smooth nonlinear map with an exact Jacobian: the solve with a Jacobian carrying
    1e-8 relative errors is off by about 1e-8 times the conditioning; refinement comes
    within 1e-10, and the last step's size, times the bound's safety factor, bounds
    what is left."""
    rng = np.random.default_rng(seed)
    n = 30
    A = np.eye(n) * 4 + rng.normal(size=(n, n))
    z = rng.uniform(0.5, 1.5, n)

    def fun(v: np.ndarray) -> np.ndarray:
        return A @ v + 0.3 * np.sin(v)

    exact_jac = A + 0.3 * np.diag(np.cos(z))
    b = rng.normal(size=n)
    exact = np.linalg.solve(exact_jac, b)
    noisy = exact_jac * (1 + 1e-8 * rng.normal(size=(n, n)))
    plain = np.abs(np.linalg.solve(noisy, b) - exact).max()
    refined, previous = linear_response(fun, noisy, z, b)
    left = np.abs(refined - exact).max()
    assert left < 1e-10 * np.abs(exact).max() < plain
    assert left <= SOLVER_SAFETY * np.abs(refined - previous).max()
