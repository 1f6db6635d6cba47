"""Newton steady states and the continued branch, against time integration and theory."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from ns_granular.app.cli import main
from ns_granular.core import theory
from ns_granular.core.scene import Scene
from ns_granular.core.status import STATUS_FAILED
from ns_granular.navier_stokes.continuation import BranchConfig, continue_branch, critical_ratio
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady
from ns_granular.navier_stokes.problem import SteadyProblem

#: Newton vs long-time limit of evolve at matched grids (issue requirement).
MATCH = 1e-6


#: Spectral points at which Newton is at round-off for the near-threshold states.
SPECTRAL_POINTS = 25
#: Ratio of successive errors at R - 1 = 0.04, 0.02, 0.01: 2 to first order.
FIRST_ORDER_RTOL = 0.05


def _fd2(R: float, alpha: float = 0.95, dim: int = 2, grid: int = 64, **kw) -> SteadyConfig:
    return SteadyConfig(Scene(alpha, dim, L_over_Lc=R), scheme="fd2", grid=grid, **kw)


@pytest.mark.parametrize(
    ("R", "dim", "scheme", "grid"),
    [
        (1.1, 2, "fd2", 64),
        pytest.param(1.2, 2, "fd2", 64, marks=pytest.mark.slow),
        pytest.param(1.2, 3, "fd2", 64, marks=pytest.mark.slow),
        (1.2, 3, "spectral", 17),
    ],
)
def test_newton_equals_long_time_limit(R: float, dim: int, scheme: str, grid: int) -> None:
    scene = Scene(0.95, dim, L_over_Lc=R)
    newton = solve_steady(SteadyConfig(scene, scheme=scheme, grid=grid))
    timed = evolve(EvolveConfig(scene, scheme=scheme, grid=grid, steady_tol=1e-11, s_max=20000))
    assert timed.success
    for key in ("A_n", "omega_tilde", "cooling_ratio"):
        a, b = getattr(newton.observables, key), getattr(timed.observables, key)
        assert a == pytest.approx(b, rel=MATCH), key
    assert newton.residual < 1e-11
    assert newton.iterations <= 6  # quadratic convergence from the theory guess


def test_second_order_grid_convergence() -> None:
    """Differences between successive grids shrink by 4 (second-order scheme)."""
    A = [solve_steady(_fd2(1.2, grid=N)).observables.A_n for N in (32, 64, 128, 256)]
    d = np.abs(np.diff(A))
    np.testing.assert_allclose(d[:-1] / d[1:], 4.0, rtol=0.1)


def test_bifurcation_point_matches_theory() -> None:
    """The discrete HCS becomes unstable at R_c(N) = 1 + O(N^-2); Richardson -> L_c to 1e-6."""
    rc = {N: critical_ratio(SteadyProblem(0.95, 2, N, scheme="fd2")) for N in (64, 128)}
    assert abs(rc[64] - 1) > 1e-4  # the raw discrete value is off at O(h^2) ...
    extrapolated = (4 * rc[128] - rc[64]) / 3
    assert extrapolated == pytest.approx(1.0, abs=1e-6)  # ... the extrapolation is not
    assert (rc[64] - 1) / (rc[128] - 1) == pytest.approx(4.0, rel=1e-3)


def test_hcs_and_shear_stability() -> None:
    """At R = 1.1 the HCS is unstable at the transverse rate; the shear state is stable."""
    R, N = 1.1, 64
    prob = SteadyProblem(0.95, 2, N, scheme="fd2")
    lead = prob.leading_eigenvalues(prob.hcs(), R)[0].real
    h = prob.l_M(R) / N
    km = 2 * math.pi / prob.l_M(R)
    c = prob.eq.coefficients
    discrete = c.zeta_star - c.eta_star / 2 * (4 / h**2) * math.sin(km * h / 2) ** 2
    assert lead == pytest.approx(discrete, rel=1e-6)
    shear = solve_steady(_fd2(R, grid=N), problem=prob)
    assert prob.leading_eigenvalues(shear.fields.ravel(), R)[0].real < 0


@pytest.fixture(scope="module")
def branch_result():
    return continue_branch(BranchConfig(Scene(0.95, 2), R_to=2.0, scheme="fd2", grid=64))


def test_branch_from_bifurcation_to_two(branch_result) -> None:
    assert branch_result.success
    assert branch_result.fold_at is None
    branch = branch_result.dataset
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
    direct = solve_steady(_fd2(float(R[i])))
    assert direct.observables.A_n == pytest.approx(float(branch["A_n"].values[i]), rel=1e-8)


def test_branch_near_threshold_follows_pitchfork(branch_result) -> None:
    """Supercritical pitchfork: omega~^2 grows linearly from the discrete threshold."""
    branch = branch_result.dataset
    R = branch["L_over_Lc"].values[:3]
    om2 = branch["omega_tilde"].values[:3] ** 2
    slope = np.polyfit(R - branch.attrs["critical_ratio"], om2, 1)[0]
    wnl = theory.weakly_nonlinear_shear_state(0.95, 2, L_over_Lc=1.001)
    # omega~^2 = d (R^2 - 1)/(1 - B/4) ~ 2 d (R - 1)/(1 - B/4)
    assert slope == pytest.approx(2 * 2 * wnl.paper_factor, rel=0.02)


@pytest.mark.parametrize("alpha", [0.95, 0.5])
def test_full_ns_converges_to_weakly_nonlinear_theory(alpha: float) -> None:
    """NS/WNL - 1 vanishes linearly in R - 1; NS/paper tends to 1/(1 - B/4), not 1.

    Spectral Newton on 25 points is at round-off for these states, so R is measured
    from the true threshold (``critical_ratio`` checks that it is 1 on this grid).
    """
    prob = SteadyProblem(alpha, 2, SPECTRAL_POINTS, scheme="spectral")
    rc = critical_ratio(prob)
    assert rc == pytest.approx(1.0, abs=1e-9)
    errors = []
    init = None
    for dR in (0.04, 0.02, 0.01):
        cfg = SteadyConfig(
            Scene(alpha, 2, L_over_Lc=rc * (1 + dR)), scheme="spectral", grid=SPECTRAL_POINTS
        )
        res = solve_steady(cfg, problem=prob, initial=init)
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
    # first order: halving R - 1 halves the error, for A and omega~^2, up to the
    # next order's share (of order R - 1 = 4%)
    np.testing.assert_allclose(e[:-1, :2] / e[1:, :2], 2.0, rtol=FIRST_ORDER_RTOL)
    assert np.all(e[-1] < 0.01)
    paper = theory.free_shear_state(alpha, 2, L_over_Lc=1.01)
    factor = w.paper_factor
    assert o.A_n / paper.A == pytest.approx(factor, rel=0.02)
    assert abs(factor - 1) > 0.03  # the paper's eq. 3.20 misses a finite fraction


def test_pressure_uniform_so_AT_equals_An() -> None:
    """Full NS has n T = 1 exactly: A_T = A_n to O(A^3), unlike the DSMC of the paper."""
    res = solve_steady(_fd2(1.2))
    n, _, _, T = res.fields
    assert np.max(np.abs(n * T - 1)) < 1e-10
    o = res.observables
    assert abs(o.A_T / o.A_n - 1) < o.A_n**2


def test_newton_failure_reports_history() -> None:
    """A solve that does not converge returns a failed result, its residual history in
    the message, and no values."""
    res = solve_steady(_fd2(1.2, max_iter=1))
    assert res.status == STATUS_FAILED and not res.success
    assert re.search(r"residual history: .*smaller continuation step", res.message)
    assert res.values == {} and res.fields is None


def test_below_threshold_error() -> None:
    with pytest.raises(ValueError, match="only the HCS exists"):
        SteadyConfig(Scene(0.95, 2, L_over_Lc=0.95))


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
    assert out["A_n_numerical_error"] < 1e-8  # spectral default
    assert main(["branch", "--from", "1.1", "--to", "1.3", "--grid", "15", "--json"]) == 0
    branch = json.loads(capsys.readouterr().out)
    rows = branch["points"]
    assert branch["alpha"] == 0.95
    assert rows[-1]["L_over_Lc"] == pytest.approx(1.3)
    assert rows[0]["L_over_Lc"] >= 1.1  # --from means the first point recorded
    assert {"L_over_Lc", "stable", "A_n"} <= rows[0].keys()
    assert main(["steady", "--L-over-Lc", "0.9"]) == 2


# ------------------------------------------------------------------ spectral scheme
#: Spectral vs the Richardson extrapolation of fd2 at 128/256 cells (whose own error,
#: O(h^4), is below 1e-7 relative here): the issue's 1e-6.
SPECTRAL_VS_RICHARDSON = 1e-6


def _values(res) -> np.ndarray:
    o = res.observables
    return np.array([o.A_n, o.omega_tilde, o.cooling_ratio])


def _spectral_vs_richardson(alpha: float, dim: int, R: float, grids=(128, 256)) -> None:
    scene = Scene(alpha, dim, L_over_Lc=R)
    fd = [_values(solve_steady(_fd2(R, alpha, dim, grid=N, error_estimate=False))) for N in grids]
    richardson = (4 * fd[1] - fd[0]) / 3
    spec = _values(solve_steady(SteadyConfig(scene, scheme="spectral", grid=25)))
    np.testing.assert_allclose(spec, richardson, rtol=SPECTRAL_VS_RICHARDSON)


@pytest.mark.parametrize(("alpha", "dim", "R"), [(0.95, 2, 1.2), (0.9, 3, 1.1), (0.7, 2, 1.05)])
def test_spectral_matches_fd2_richardson(alpha: float, dim: int, R: float) -> None:
    _spectral_vs_richardson(alpha, dim, R)


@pytest.mark.slow
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("alpha", [0.97, 0.9, 0.7])
@pytest.mark.parametrize("R", [1.05, 1.2, 1.4])
def test_spectral_matches_fd2_richardson_matrix(alpha: float, dim: int, R: float) -> None:
    """Larger amplitudes (A = 0.22 at alpha 0.7, R 1.4) need 256/512 cells for fd2."""
    _spectral_vs_richardson(alpha, dim, R, grids=(256, 512))


def test_spectral_converges_exponentially() -> None:
    """Errors against 41 points fall by > 30x per 4 added points down to round-off."""
    scene = Scene(0.95, 2, L_over_Lc=1.3)
    run = {
        N: _values(
            solve_steady(SteadyConfig(scene, scheme="spectral", grid=N, error_estimate=False))
        )
        for N in (9, 13, 17, 41)
    }
    err = [np.max(np.abs(run[N] / run[41] - 1)) for N in (9, 13, 17)]
    assert err[0] / err[1] > 30
    assert err[1] / max(err[2], 1e-14) > 30
    assert err[2] < 1e-7


def test_spectral_bifurcation_at_Lc() -> None:
    """The spectral derivative is exact for sin(k_m x): the discrete L_c is L_c to 1e-8."""
    for dim in (2, 3):
        rc = critical_ratio(SteadyProblem(0.95, dim, 15, scheme="spectral"))
        assert rc == pytest.approx(1.0, abs=1e-8)


@pytest.mark.claims
@pytest.mark.parametrize(
    ("scheme", "grid"), [("fd2", 32), ("fd2", 64), ("spectral", 11), ("spectral", 13)]
)
def test_error_estimate_bounds_true_error(scheme: str, grid: int) -> None:
    """The reported error bounds |value - value(41-point spectral)|, and is not 1e3 x off."""
    scene = Scene(0.9, 2, L_over_Lc=1.25)
    exact = _values(solve_steady(SteadyConfig(scene, scheme="spectral", grid=41)))
    res = solve_steady(SteadyConfig(scene, scheme=scheme, grid=grid))
    est = np.array([res.error(k) for k in ("A_n", "omega_tilde", "cooling_ratio")])
    true = np.abs(_values(res) - exact)
    assert np.all(est >= true)
    assert np.all(est < 1e3 * np.maximum(true, 1e-13))


def test_no_coarser_grid_means_unknown_error() -> None:
    """At 9 spectral points there is no coarser odd grid: the estimate is NaN, not zero."""
    res = solve_steady(SteadyConfig(Scene(0.95, 2, L_over_Lc=1.2), grid=9))
    assert np.isnan(res.error("A_n"))


def test_newton_never_hangs_on_a_bad_guess() -> None:
    """At L/L_c = 2.8 the theory has A > 1 (negative density): refused, pointing to the
    branch; a guess with negative temperature is a clear failure, not an endless loop."""
    with pytest.raises(ValueError, match="follow the branch from threshold"):
        solve_steady(SteadyConfig(Scene(0.95, 2, L_over_Lc=2.8), grid=15))
    cfg = SteadyConfig(Scene(0.95, 2, L_over_Lc=1.2), grid=15)
    bad = SteadyProblem(0.95, 2, 15, scheme="spectral").theory_guess(1.2)
    bad[3 * 15] = -0.5  # a negative temperature: sqrt(T) is NaN
    res = solve_steady(cfg, initial=bad)
    assert res.status == STATUS_FAILED and "not finite" in res.message


def test_branch_config_rejects_nonsense() -> None:
    with pytest.raises(ValueError, match="R_to must exceed R_from"):
        BranchConfig(Scene(0.95, 2), R_from=1.5, R_to=1.2)
    with pytest.raises(ValueError, match="only above L/L_c = 1"):
        BranchConfig(Scene(0.95, 2), R_from=0.5, R_to=0.9)
    with pytest.raises(ValueError, match="ds_max must be positive"):
        BranchConfig(Scene(0.95, 2), ds_max=0.0)
    with pytest.raises(ValueError, match="spans box sizes"):
        BranchConfig(Scene(0.95, 2, L_over_Lc=1.2))
