"""Newton steady states and the continued branch, against time integration and theory."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ns_granular import theory
from ns_granular.cli import main
from ns_granular.evolve import EvolveConfig, evolve
from ns_granular.steady import (
    BranchConfig,
    NewtonError,
    SteadyConfig,
    SteadyProblem,
    continue_branch,
    critical_ratio,
    solve_steady,
)

#: Newton vs long-time limit of evolve at matched grids (issue requirement).
MATCH = 1e-6


@pytest.mark.parametrize(("R", "dim"), [(1.1, 2), (1.2, 2), (1.2, 3)])
def test_newton_equals_long_time_limit(R: float, dim: int) -> None:
    newton = solve_steady(SteadyConfig(0.95, dim, R, grid=64))
    timed = evolve(EvolveConfig(0.95, dim, R, grid=64, steady_tol=1e-11, s_max=20000))
    assert timed.converged
    for key in ("A_n", "omega_tilde", "cooling_ratio"):
        a, b = getattr(newton.observables, key), getattr(timed.observables, key)
        assert a == pytest.approx(b, rel=MATCH), key
    assert newton.residual < 1e-11
    assert newton.iterations <= 6  # quadratic convergence from the theory guess


def test_second_order_grid_convergence() -> None:
    """Differences between successive grids shrink by 4 (second-order scheme)."""
    A = [
        solve_steady(SteadyConfig(0.95, 2, 1.2, grid=N)).observables.A_n for N in (32, 64, 128, 256)
    ]
    d = np.abs(np.diff(A))
    np.testing.assert_allclose(d[:-1] / d[1:], 4.0, rtol=0.1)


def test_bifurcation_point_matches_theory() -> None:
    """The discrete HCS becomes unstable at R_c(N) = 1 + O(N^-2); Richardson -> L_c to 1e-6."""
    rc = {N: critical_ratio(SteadyProblem(0.95, 2, N)) for N in (64, 128)}
    assert abs(rc[64] - 1) > 1e-4  # the raw discrete value is off at O(h^2) ...
    extrapolated = (4 * rc[128] - rc[64]) / 3
    assert extrapolated == pytest.approx(1.0, abs=1e-6)  # ... the extrapolation is not
    assert (rc[64] - 1) / (rc[128] - 1) == pytest.approx(4.0, rel=1e-3)


def test_hcs_and_shear_stability() -> None:
    """At R = 1.1 the HCS is unstable at the transverse rate; the shear state is stable."""
    R, N = 1.1, 64
    prob = SteadyProblem(0.95, 2, N)
    lead = prob.leading_eigenvalues(prob.hcs(), R)[0].real
    h = prob.l_M(R) / N
    km = 2 * math.pi / prob.l_M(R)
    c = prob.eq.coefficients
    discrete = c.zeta_star - c.eta_star / 2 * (4 / h**2) * math.sin(km * h / 2) ** 2
    assert lead == pytest.approx(discrete, rel=1e-6)
    shear = solve_steady(SteadyConfig(0.95, 2, R, grid=N), problem=prob)
    assert prob.leading_eigenvalues(shear.fields.ravel(), R)[0].real < 0


@pytest.fixture(scope="module")
def branch():
    return continue_branch(BranchConfig(0.95, 2, R_to=2.0, grid=64))


def test_branch_from_bifurcation_to_two(branch) -> None:
    R = branch["L_over_Lc"].values
    assert branch.attrs["critical_ratio"] < R[0] < 1.001
    assert R[-1] == pytest.approx(2.0, abs=1e-10)
    assert np.all(np.diff(R) > 0)  # no fold on this branch
    assert branch.attrs["fold_at"] == "none"
    assert np.all(np.diff(branch["A_n"].values) > 0)
    assert bool(branch["stable"].all())  # stable within the 1D model, u_x included
    assert np.all(branch["residual"].values < 1e-10)
    # a branch point equals a direct Newton solve at its L/L_c
    i = len(R) // 2
    direct = solve_steady(SteadyConfig(0.95, 2, float(R[i]), grid=64))
    assert direct.observables.A_n == pytest.approx(float(branch["A_n"].values[i]), rel=1e-8)


def test_branch_near_threshold_follows_pitchfork(branch) -> None:
    """Supercritical pitchfork: omega~^2 grows linearly from the discrete threshold."""
    R = branch["L_over_Lc"].values[:3]
    om2 = branch["omega_tilde"].values[:3] ** 2
    slope = np.polyfit(R - branch.attrs["critical_ratio"], om2, 1)[0]
    wnl = theory.weakly_nonlinear_shear_state(0.95, 2, L_over_Lc=1.001)
    # omega~^2 = d (R^2 - 1)/(1 - B/4) ~ 2 d (R - 1)/(1 - B/4)
    assert slope == pytest.approx(2 * 2 * wnl.paper_factor, rel=0.02)


@pytest.mark.parametrize("alpha", [0.95, 0.5])
def test_full_ns_converges_to_weakly_nonlinear_theory(alpha: float) -> None:
    """NS/WNL - 1 vanishes linearly in R - 1; NS/paper tends to 1/(1 - B/4), not 1.

    R is measured from the discrete threshold R_c(N) (256 cells), which removes the
    O(h^2) shift of L_c that would otherwise dominate as R -> 1.
    """
    N = 256
    prob = SteadyProblem(alpha, 2, N)
    rc = critical_ratio(prob)
    errors = []
    init = None
    for dR in (0.04, 0.02, 0.01):
        res = solve_steady(
            SteadyConfig(alpha, 2, rc * (1 + dR), grid=N), problem=prob, initial=init
        )
        init = res.fields.ravel()
        w = theory.weakly_nonlinear_shear_state(alpha, 2, L_over_Lc=1 + dR)
        o = res.observables
        errors.append(
            [
                o.A_n / w.A - 1,
                o.omega_tilde**2 / w.omega_tilde**2 - 1,
                (1 - o.cooling_ratio) / (1 - w.cooling_ratio) - 1,
            ]
        )
    e = np.abs(np.array(errors))
    # first order: halving R - 1 halves the error (to 25%), for A and omega~^2
    np.testing.assert_allclose(e[:-1, :2] / e[1:, :2], 2.0, rtol=0.25)
    assert np.all(e[-1] < 0.01)
    paper = theory.free_shear_state(alpha, 2, L_over_Lc=1.01)
    factor = w.paper_factor
    assert o.A_n / paper.A == pytest.approx(factor, rel=0.02)
    assert abs(factor - 1) > 0.03  # the paper's eq. 3.20 misses a finite fraction


def test_pressure_uniform_so_AT_equals_An() -> None:
    """Full NS has n T = 1 exactly: A_T = A_n to O(A^3), unlike the DSMC of the paper."""
    res = solve_steady(SteadyConfig(0.95, 2, 1.2, grid=64))
    n, _, _, T = res.fields
    assert np.max(np.abs(n * T - 1)) < 1e-10
    o = res.observables
    assert abs(o.A_T / o.A_n - 1) < o.A_n**2


def test_newton_failure_reports_history() -> None:
    with pytest.raises(NewtonError, match=r"residual history: .*smaller continuation step"):
        solve_steady(SteadyConfig(0.95, 2, 1.2, grid=64, max_iter=1))


def test_below_threshold_error() -> None:
    with pytest.raises(ValueError, match="only the HCS exists"):
        SteadyConfig(0.95, 2, 0.95)


def test_cli_steady_and_branch(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["steady", "--L-over-Lc", "1.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out.keys() >= {
        "A_n",
        "A_T",
        "omega_tilde",
        "cooling_ratio",
        "energy_ratio",
        "residual",
        "iterations",
    }
    assert main(["branch", "--from", "1.0", "--to", "1.3", "--grid", "32", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[-1]["L_over_Lc"] == pytest.approx(1.3)
    assert {"L_over_Lc", "stable", "A_n"} <= rows[0].keys()
    assert main(["steady", "--L-over-Lc", "0.9"]) == 2
