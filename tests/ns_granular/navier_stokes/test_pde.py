"""The rescaled Navier-Stokes PDE: numpy vs numba, exact HCS, linear rates, constraints."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from ns_granular.core import theory
from ns_granular.core.scene import GivenState, HCSNoise, Scene
from ns_granular.navier_stokes.evolve import (
    MIN_SAMPLES,
    S_MAX,
    SAMPLE_INTERVAL,
    SAMPLES_PER_EFOLD,
    EvolveConfig,
    evolve,
)
from ns_granular.navier_stokes.initial import (
    fields_from_array,
    hcs_state,
    hcs_with_mode,
    hcs_with_noise,
)
from ns_granular.navier_stokes.pde import GranularNS1D, GranularNS2D, make_grid
from ns_granular.navier_stokes.schemes import SCHEMES
from ns_granular.navier_stokes.stepping import KernelSolver, euler_steps

#: numpy and numba evaluate the same stencils in a different order: round-off only.
RHS_AGREEMENT = 1e-12


def _random_state(grid, rng):
    data = hcs_state(grid).data.copy()
    data[0] += 0.2 * rng.uniform(-1, 1, grid.shape)
    data[3] += 0.2 * rng.uniform(-1, 1, grid.shape)
    data[1:3] += 0.5 * rng.standard_normal((2, *grid.shape))
    return fields_from_array(grid, data)


def _cfg(R: float, *, alpha=0.95, dim=2, noise=1e-3, seed=0, initial=None, **kw):
    ic = initial if initial is not None else HCSNoise(noise, seed)
    return EvolveConfig(Scene(alpha, dim, L_over_Lc=R, initial=ic), **kw)


@pytest.mark.parametrize("scheme", sorted(SCHEMES))
@pytest.mark.parametrize(
    ("cls", "dim", "grid_dim"), [(GranularNS1D, 2, 1), (GranularNS1D, 3, 1), (GranularNS2D, 2, 2)]
)
def test_numpy_and_numba_rhs_agree(cls, dim, grid_dim, scheme, rng) -> None:
    eq = cls(0.8, dim, scheme=scheme)
    state = _random_state(make_grid(17.0, 25, grid_dim), rng)
    rhs, beta = eq.make_rate_functions(state)
    ref = eq.evolution_rate(state).data
    np.testing.assert_allclose(rhs(state.data, 0.0), ref, rtol=0, atol=RHS_AGREEMENT)
    assert beta(state.data) == pytest.approx(eq.beta(state), abs=RHS_AGREEMENT)
    eq.check_rhs_consistency(rhs, state, tol=RHS_AGREEMENT)  # py-pde's own check


def test_new_scenes_compile_nothing(rng) -> None:
    """Models that differ in alpha, d, scheme, box or grid each compute their own rate
    through the scheme's cached kernel, and share the stepper compiled for that kernel:
    numba keeps one specialisation per kernel, whatever the scene."""
    grid = make_grid(17.0, 25, 1)
    models = [
        GranularNS1D(0.8, 2, scheme="fd2"),
        GranularNS1D(0.9, 2, scheme="fd2"),
        GranularNS1D(0.8, 3, scheme="fd2"),
        GranularNS1D(0.8, 2, scheme="spectral"),
    ]
    for eq, state in [
        *[(eq, _random_state(grid, rng)) for eq in models],
        (models[0], _random_state(make_grid(19.0, 33, 1), rng)),
        (GranularNS2D(0.8, 2, scheme="fd2"), _random_state(make_grid(17.0, 16, 2), rng)),
    ]:
        rhs, _ = eq.make_rate_functions(state)
        ref = eq.evolution_rate(state).data
        np.testing.assert_allclose(rhs(state.data, 0.0), ref, rtol=0, atol=RHS_AGREEMENT)
        KernelSolver(eq, euler_steps).compile(state)
    # other tests of this process may have compiled it for the same kernels, no more
    assert len(euler_steps.overloads) == len({s.kernel for s in SCHEMES.values()})


@pytest.mark.parametrize("scheme", sorted(SCHEMES))
@pytest.mark.parametrize(("cls", "dim", "grid_dim"), [(GranularNS1D, 3, 1), (GranularNS2D, 2, 2)])
def test_hcs_is_exact_steady_state(cls, dim, grid_dim, scheme) -> None:
    eq = cls(0.9, dim, scheme=scheme)
    state = hcs_state(make_grid(30.0, 17, grid_dim))
    assert np.max(np.abs(eq.evolution_rate(state).data)) < 1e-14
    assert eq.beta(state) == pytest.approx(-2 * eq.coefficients.zeta_star, rel=1e-14)


@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_semi_discrete_constraints(scheme, rng) -> None:
    """Mass rate sums to zero; <n T> and <n u> relax at the chosen rate r exactly."""
    eq = GranularNS2D(0.9, relaxation_rate=0.7, scheme=scheme)
    state = _random_state(make_grid(20.0, 17, 2), rng)
    rate = eq.evolution_rate(state).data
    n, ux, uy, T = state.data
    assert abs(rate[0].mean()) < 1e-15
    d_nT = (T * rate[0] + n * rate[3]).mean()
    assert d_nT == pytest.approx(-0.7 * ((n * T).mean() - 1), abs=1e-14)
    for u, r_u in ((ux, rate[1]), (uy, rate[2])):
        assert (u * rate[0] + n * r_u).mean() == pytest.approx(-0.7 * (n * u).mean(), abs=1e-14)


def _mode_amplitude(ds, field: str, k_index: int = 1) -> np.ndarray:
    """|Fourier coefficient| of one field at wave number index k over the snapshots."""
    f = ds["snapshots"].sel(field=field).values
    return np.abs(np.fft.rfft(f, axis=-1)[:, k_index])


#: Points of the linear-rate runs per scheme: the second-order grid changes k^2 by
#: (k h)^2/12 = 8e-4 at 64 cells, well inside 1%; the spectral derivative is exact.
LINEAR_GRID = {"fd2": 64, "spectral": 17}


def _linear_run(R: float, field: str, s_max: float, scheme: str = "fd2", initial=None):
    grid = LINEAR_GRID[scheme]
    l_M = Scene(0.95, 2, L_over_Lc=R).l_M
    g = make_grid(l_M, grid, 1)
    state = hcs_with_mode(g, field, 1e-6) if initial is None else initial(g)
    cfg = _cfg(
        R,
        initial=GivenState(state),
        scheme=scheme,
        grid=grid,
        s_max=s_max,
        steady_tol=1e-300,
        sample_interval=s_max / 10,
        snapshot_interval=s_max / 10,
    )
    return cfg, evolve(cfg)


# each scheme on a decaying and on a growing mode by default; the other pairing is slow
@pytest.mark.parametrize(
    ("R", "scheme"),
    [
        (0.9, "fd2"),
        (1.1, "spectral"),
        pytest.param(0.9, "spectral", marks=pytest.mark.slow),
        pytest.param(1.1, "fd2", marks=pytest.mark.slow),
    ],
)
def test_transverse_mode_linear_rate(R: float, scheme: str) -> None:
    """A small u_y mode grows or decays at zeta* - eta* k^2 / 2 to 1% (design notes)."""
    cfg, res = _linear_run(R, "uy", 100.0, scheme)
    ds = res.dataset
    amp = _mode_amplitude(ds, "uy")
    s = ds["snapshot_s"].values
    measured = np.polyfit(s, np.log(amp), 1)[0]
    km = 2 * math.pi / cfg.l_M
    expected = theory.transverse_growth_rate(km, 0.95, 2)
    assert (expected > 0) == (R > 1)
    assert measured == pytest.approx(expected, rel=0.01)


@pytest.mark.parametrize("scheme", ["fd2", pytest.param("spectral", marks=pytest.mark.slow)])
def test_longitudinal_mode_linear_rate(scheme: str) -> None:
    """An eigenvector of the longitudinal operator evolves at its eigenvalue (1%)."""
    R = 1.1
    alpha, dim = 0.95, 2
    km = Scene(alpha, dim, L_over_Lc=R).k_m
    coeff = theory.transport_coefficients(alpha, dim)
    vals, vecs = np.linalg.eig(theory.longitudinal_matrix(km, coeff))
    lead = int(np.argmax(vals.real))
    v = vecs[:, lead] * 1e-6 / abs(vecs[0, lead])

    def initial(g):
        x = g.cell_coords[..., 0]
        data = hcs_state(g).data.copy()
        wave = np.exp(1j * km * x)
        data[0] += (v[0] * wave).real
        data[1] += (v[1] * wave).real
        data[3] += (v[2] * wave).real
        return fields_from_array(g, data)

    _, res = _linear_run(R, "n", 60.0, scheme, initial=initial)
    ds = res.dataset
    amp = _mode_amplitude(ds, "n")
    measured = np.polyfit(ds["snapshot_s"].values, np.log(amp), 1)[0]
    assert measured == pytest.approx(vals[lead].real, rel=0.01)


def test_below_threshold_returns_to_hcs() -> None:
    cfg = _cfg(0.9, noise=1e-2, seed=3, scheme="fd2", grid=32, s_max=3000, steady_tol=1e-9)
    res = evolve(cfg)
    assert res.success
    assert res.observables.state == "hcs"
    final = res.state.data
    # residual 1e-9 over the slowest decay rate zeta*(1/R^2 - 1) = 0.011 bounds |u| by 1e-7
    assert np.max(np.abs(final[1:3])) < 1e-6
    assert res.beta == pytest.approx(
        -2 * theory.transport_coefficients(0.95, 2).zeta_star, rel=1e-6
    )


# the fd2 run repeats the spectral one's checks (the schemes are compared elsewhere)
@pytest.fixture(scope="module", params=[pytest.param("fd2", marks=pytest.mark.slow), "spectral"])
def shear_run(request):
    """The 1D model from HCS + noise at alpha = 0.95, L/L_c = 1.1."""
    cfg = _cfg(1.1, noise=1e-3, seed=7, scheme=request.param, s_max=8000, steady_tol=1e-9)
    return evolve(cfg)


#: Allowed relative deviation from eqs. 3.20, 3.21, 3.24 at L/L_c = 1.1.  The paper's
#: theory drops the u*phi terms of eq. (3.4), which change beta by a relative O(A); as
#: 1 - zeta_S/zeta* and omega~^2 are themselves O(A), their relative error need not
#: vanish at threshold.  Measured: 2.2% (A_n), 1.8% (omega~), 0.9% (cooling ratio).
THEORY_TOL = 0.05


def test_shear_state_from_noise(shear_run) -> None:
    res = shear_run
    assert res.success and res.stop_reason == "steady"
    o, th = res.observables, res.theory
    assert o.state == "shear"
    assert o.A_n == pytest.approx(th.A, rel=THEORY_TOL)
    assert pytest.approx(th.A, rel=THEORY_TOL) == o.A_T
    assert o.omega_tilde == pytest.approx(th.omega_tilde, rel=THEORY_TOL)
    assert o.cooling_ratio == pytest.approx(th.cooling_ratio, rel=THEORY_TOL)
    assert o.energy_ratio == pytest.approx(th.energy_ratio, rel=THEORY_TOL)
    assert o.rho_2km_0 == pytest.approx(o.A_n / 2, rel=0.05)
    # the error estimate exists, and the 64-cell fd2 error is at the 1e-4..1e-2 level
    assert 0 < res.error("A_n") < 1e-2 * o.A_n


def test_conservation(shear_run) -> None:
    ds = shear_run.dataset
    mass = ds["mass"].values
    assert np.max(np.abs(mass / mass[0] - 1)) < 1e-12
    assert np.max(np.abs(ds["mean_nT"].values - 1)) < 1e-6
    # <n u> is quadratic in the fields, so each time step errs by O(dt^2 |rate|^2); the
    # relaxation removes it at rate r = 1: bounded at 1e-9, and round-off at the end
    mom = np.abs(ds[["momentum_x", "momentum_y"]].to_array().values)
    assert np.max(mom) < 1e-9
    assert np.max(mom[:, -1]) < 1e-15


def test_dataset_metadata(shear_run, tmp_path) -> None:
    from ns_granular.core.io import read_dataset, write_dataset

    ds = shear_run.dataset
    path = write_dataset(ds, tmp_path / "run.nc")
    back = read_dataset(path)
    assert back.attrs["seed"] == 7
    assert back.attrs["alpha"] == 0.95
    assert "ns_granular_version" in back.attrs
    np.testing.assert_allclose(back["A_n"].values, ds["A_n"].values)
    assert list(back["state"].values[-3:]) == ["shear"] * 3
    assert "approximate" in back["tau_approx"].attrs["long_name"]


def test_same_seed_same_run() -> None:
    g = make_grid(20.0, 32, 1)
    a, b = hcs_with_noise(g, 1e-3, seed=5), hcs_with_noise(g, 1e-3, seed=5)
    np.testing.assert_array_equal(a.data, b.data)
    assert not np.array_equal(a.data, hcs_with_noise(g, 1e-3, seed=6).data)


def test_step_budget_ends_run() -> None:
    cfg = _cfg(1.1, scheme="fd2", grid=32, max_steps=500, s_max=1e4)
    res = evolve(cfg)
    assert res.stop_reason == "step_budget"
    assert res.steps <= 501
    assert not res.success
    assert not res.success and res.status == 1
    assert "step_budget" in res.message
    assert np.isnan(res.error("A_n"))  # no error estimate for an unconverged state


def test_bad_time_step() -> None:
    cfg = _cfg(1.1, scheme="fd2", grid=64, dt=1.0, s_max=10)
    with pytest.raises(ValueError, match="exceeds the euler stability limit"):
        evolve(cfg)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"geometry": "3d"}, r"unknown geometry '3d'; registered: \['1d', '2d'\]"),
        ({"solver": "magic"}, "registered:"),
        ({"scheme": "magic"}, r"unknown scheme 'magic'; registered: \['fd2', 'spectral'"),
        ({"geometry": "2d", "dim": 3}, "dim must be 2"),
        ({"grid": 4}, ">= 8 points"),
        ({"grid": 32}, "is even, but the 'spectral' scheme needs an odd"),
        ({"grid": 32.5, "scheme": "fd2"}, "must be an integer"),
    ],
)
def test_bad_config(kwargs, match) -> None:
    dim = kwargs.pop("dim", 2)
    with pytest.raises(ValueError, match=match):
        _cfg(1.1, dim=dim, **kwargs)


def _euler_limit_of_jacobian(eq, state) -> float:
    """The forward-Euler step limit ``min 2a/(a^2+b^2)`` over the eigenvalues
    ``-a + ib`` (a > 0) of the finite-difference Jacobian of the compiled right-hand side."""
    rhs, _ = eq.make_rate_functions(state)
    x0 = state.data.copy()
    f0 = rhs(x0, 0.0).copy()
    jac = np.empty((x0.size, x0.size))
    eps = 1e-7
    for i in range(x0.size):
        x = x0.copy().ravel()
        x[i] += eps
        jac[:, i] = (rhs(x.reshape(x0.shape), 0.0) - f0).ravel() / eps
    rates = np.linalg.eigvals(jac)
    damped = rates[rates.real < -1e-9]
    return float(np.min(-2 * damped.real / np.abs(damped) ** 2))


#: The Euler limit from the continuous symbols against the discrete operator's own
#: spectrum (spectral: the symbols are exact; finite differences of 1e-7 in the Jacobian).
EULER_LIMIT_RTOL = 5e-3


@pytest.mark.parametrize(("alpha", "R", "grid"), [(0.99, 1.3, 11), (0.95, 1.2, 21), (0.9, 1.5, 13)])
def test_euler_limit_matches_the_discrete_spectrum(alpha: float, R: float, grid: int) -> None:
    """The forward-Euler limit is that of the discrete operator's spectrum about the HCS.
    At alpha 0.99 on 11 points it is set by weakly damped sound (2 Gamma / c_s^2, grid
    independent), 2.3 times below the grid-scale estimate that used to be the only one."""
    from ns_granular.navier_stokes.evolve import euler_disc_limit, make_model, stable_time_step

    cfg = _cfg(R, alpha=alpha, grid=grid, scheme="spectral")
    eq = make_model(cfg)
    state = hcs_state(make_grid(cfg.scene.l_M, cfg.points, 1))
    exact = _euler_limit_of_jacobian(eq, state)
    assert euler_disc_limit(eq, state) == pytest.approx(exact, rel=EULER_LIMIT_RTOL)
    assert stable_time_step(eq, state, "euler") <= exact * (1 + EULER_LIMIT_RTOL)


@pytest.mark.slow
def test_coarse_euler_run_of_a_large_box_is_stable() -> None:
    """alpha 0.99, L/L_c 1.3 on 11 spectral points (solve's fast preset is 13): forward
    Euler used to blow up at s = 280 with the grid-scale step limit; it now reaches the
    steady state, and agrees with RK4 at its own step to the steady tolerance."""
    euler = evolve(_cfg(1.3, alpha=0.99, grid=11))
    assert euler.success, euler.message
    rk4 = evolve(_cfg(1.3, alpha=0.99, grid=11, solver="rk4"))
    assert euler.values["A_n"] == pytest.approx(rk4.values["A_n"], rel=1e-6)


def test_euler_limit_with_a_flow_matches_the_discrete_spectrum() -> None:
    """A uniform flow along y Doppler-shifts the 2D modes; the Euler limit with
    ``flow`` equals that of the discrete operator's spectrum about the flowing state
    (alpha 0.99, L/L_c 1.3, 9 x 9 spectral points: 0.786 at rest, 0.267 at u = 1)."""
    from ns_granular.navier_stokes.evolve import euler_disc_limit, make_model

    cfg = _cfg(1.3, alpha=0.99, grid=9, geometry="2d")
    eq = make_model(cfg)
    grid = make_grid(cfg.scene.l_M, cfg.points, 2)
    for flow in (0.0, 1.0):
        data = hcs_state(grid).data.copy()
        data[2] = flow
        state = fields_from_array(grid, data)
        exact = _euler_limit_of_jacobian(eq, state)
        assert euler_disc_limit(eq, state, flow=flow) == pytest.approx(exact, rel=EULER_LIMIT_RTOL)


@pytest.mark.slow
def test_2d_euler_run_survives_its_own_shear_flow() -> None:
    """alpha 0.99, L/L_c 1.3, 15 x 15 spectral points: the 2D run's step now allows for
    the shear flow it will form (sqrt 2 omega~, Mach about 1); it used to blow up at
    s = 2110 once the flow was up. It ends in the 1D state."""
    two_d = evolve(_cfg(1.3, alpha=0.99, grid=15, geometry="2d"))
    assert two_d.success, two_d.message
    one_d = evolve(_cfg(1.3, alpha=0.99, grid=15))
    assert two_d.values["A_n"] == pytest.approx(one_d.values["A_n"], rel=1e-6)


#: Tracker time of a 21-point 1D run to steady (about 0.2 s: 100 samples of the
#: observables, residual and guard), with room for a loaded machine.
TRACKER_BUDGET_S = 0.5


@pytest.mark.parametrize("scene", [Scene(0.95, 2, L=39.0), Scene(0.99, 2, L_over_Lc=1.05)])
def test_integration_dominates_the_trackers(scene, caplog: pytest.LogCaptureFixture) -> None:
    """The trackers cost less than the integration, so py-pde has nothing to warn about,
    also near alpha = 1 and threshold, where the shear mode grows slowly and the run is
    long: the default interval there is a twentieth of the mode's e-folding time, and
    the run keeps at least MIN_SAMPLES samples."""
    with caplog.at_level(logging.WARNING, logger="pde"):
        res = evolve(EvolveConfig(scene, error_estimate=False))
    assert not [r for r in caplog.records if "trackers" in r.getMessage()]
    assert res.cost["tracker_s"] < max(res.cost["solver_s"], TRACKER_BUDGET_S)
    rate = abs(theory.transverse_growth_rate(scene.k_m, scene.alpha, scene.dim))
    interval = res.config.sample_interval
    assert interval == min(
        max(SAMPLE_INTERVAL, 1 / (SAMPLES_PER_EFOLD * rate)), S_MAX / MIN_SAMPLES
    )
    assert res.dataset.sizes["s"] >= min(MIN_SAMPLES, res.s_final / interval)
