"""The kinetic models against physics: conservation, the HCS's exact cooling, the linear
rates of their own Navier-Stokes limits, the steady shear state and its error bound."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ns_granular.core.scene import Scene
from ns_granular.core.validate import ParameterError
from ns_granular.kinetic.kernels import derivative_matrix, local_terms
from ns_granular.kinetic.model import (
    HCSLinearisation,
    LocalFrame,
    Moments,
    PhaseGrid,
    collision,
    conserved,
    kinetic_model,
    resample,
    rhs,
    target,
)
from ns_granular.kinetic.steady import KineticConfig, solve_kinetic

MODELS = ("bgk", "shakhov")
#: Round-off of sums over about 10^4 velocity cells of order-one terms.
ROUND_OFF = 1e-13


def _random_state(
    dim: int, rng: np.random.Generator, *, nx: int = 9
) -> tuple[PhaseGrid, np.ndarray]:
    """A positive, non-equilibrium state with density, flow and temperature waves."""
    grid = PhaseGrid(dim, 20.0, nx, 24, 7.0)
    x = 2 * np.pi * grid.x / grid.l_M
    n, T = 1 + 0.1 * np.cos(x), 1 - 0.1 * np.cos(2 * x)
    u = np.stack([0.2 * np.sin(x), 0.5 * np.cos(x)], axis=1)
    f = grid.state(n, u, T) * (1 + 0.05 * rng.standard_normal(grid.shape))
    return grid, f


#: The spectral interpolants' error for states of smooth fields on these grids.
INTERPOLATION_TOLERANCE = 1e-9


@pytest.mark.parametrize("dim", [2, 3])
def test_resample_is_the_spectral_interpolant(dim: int, rng: np.random.Generator) -> None:
    """Onto its own grid a state is unchanged; local Maxwellians of fields that are
    trigonometric polynomials the coarser grid holds go onto it as that grid's own."""
    grid, f = _random_state(dim, rng, nx=9)
    np.testing.assert_allclose(resample(f, grid, grid), f, atol=ROUND_OFF)
    phase = 2 * np.pi * grid.x / grid.l_M
    zero = np.zeros((grid.nx, 2))
    # in x: a density of modes 0-2 at rest (f proportional to n): exact on 5 points
    fine, coarse = grid, PhaseGrid(dim, grid.l_M, 5, grid.nv, grid.c_max)
    wave = 1 + 0.1 * np.cos(phase) + 0.05 * np.sin(2 * phase)
    coarse_phase = 2 * np.pi * coarse.x / grid.l_M
    coarse_wave = 1 + 0.1 * np.cos(coarse_phase) + 0.05 * np.sin(2 * coarse_phase)
    got = resample(fine.state(wave, zero, np.ones(grid.nx)), fine, coarse)
    want = coarse.state(coarse_wave, np.zeros((5, 2)), np.ones(5))
    np.testing.assert_allclose(got, want, atol=ROUND_OFF)
    # in v: drifting Maxwellians of several temperatures onto a coarser velocity grid
    u = np.stack([0.2 * np.sin(phase), 0.5 * np.cos(phase)], axis=1)
    T = 1 - 0.1 * np.cos(2 * phase)
    fine = PhaseGrid(dim, grid.l_M, grid.nx, 40, grid.c_max)
    coarse = PhaseGrid(dim, grid.l_M, grid.nx, 30, grid.c_max)
    got = resample(fine.state(wave, u, T), fine, coarse)
    want = coarse.state(wave, u, T)
    assert np.max(np.abs(got - want)) < INTERPOLATION_TOLERANCE * np.max(want)
    with pytest.raises(ValueError, match="c_max"):
        resample(f, grid, PhaseGrid(dim, grid.l_M, 9, 24, 2 * grid.c_max))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("name", MODELS)
def test_local_terms_conserve_mass_and_momentum_and_cool_at_exactly_zeta(
    name: str, dim: int, rng: np.random.Generator
) -> None:
    """The drag and the relaxation keep every position's mass and momentum, and remove
    energy at d n T zeta exactly (zeta = zeta* n sqrt(T)), for any distribution."""
    model = kinetic_model(name, 0.9, dim)
    grid, f = _random_state(dim, rng)
    local, _ = collision(f, model, grid)
    mom = Moments.of(f, grid)
    dq = conserved(local, grid)
    scale = float(np.max(mom.n))
    assert np.max(np.abs(dq[:3])) < ROUND_OFF * scale
    loss = model.zeta_star * mom.n * np.sqrt(mom.T) * dim * mom.n * mom.T
    np.testing.assert_allclose(dq[3], -loss, rtol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("name", MODELS)
def test_kernel_matches_numpy_reference(name: str, dim: int, rng: np.random.Generator) -> None:
    """The compiled local terms are the numpy operator's, to round-off."""
    model = kinetic_model(name, 0.9, dim)
    grid, f = _random_state(dim, rng)
    local, dilation = collision(f, model, grid)
    got_local, got_dilation = np.empty_like(f), np.empty_like(f)
    D = derivative_matrix(grid.nv, grid.h)
    args = (model.nu_star, model.zeta_star, model.prandtl, dim)
    local_terms(f, grid.c, D, *args, got_local, got_dilation)
    np.testing.assert_allclose(got_local, local, atol=1e-12 * np.max(np.abs(local)))
    np.testing.assert_allclose(got_dilation, dilation, atol=1e-12 * np.max(np.abs(dilation)))


@pytest.mark.parametrize("name", MODELS)
def test_homogeneous_state_cools_at_its_exact_rate(name: str, rng: np.random.Generator) -> None:
    """A homogeneous state, Maxwellian or not, has beta = -2 zeta* n sqrt(T) in the
    frame; the Maxwellian is the steady HCS (right-hand side zero)."""
    model = kinetic_model(name, 0.9, 2)
    grid = PhaseGrid(2, 10.0, 3, 24, 7.0)
    ones = np.ones(grid.nx)
    hcs = grid.state(ones, np.zeros((grid.nx, 2)), ones)
    dfds, beta = rhs(hcs, model, grid)
    mom = Moments.of(hcs, grid)
    assert beta == pytest.approx(-2 * model.zeta_star * mom.n[0] * math.sqrt(mom.T[0]), rel=1e-12)
    assert np.max(np.abs(dfds)) < ROUND_OFF
    bumpy = hcs * (1 + 0.2 * np.cos(grid.c)[None, None, :, None] * np.ones(grid.shape))
    _, beta = rhs(bumpy, model, grid)
    mom = Moments.of(bumpy, grid)
    expected = -2 * model.zeta_star * mom.n[0] * math.sqrt(mom.T[0])
    assert beta == pytest.approx(expected, rel=1e-12)


def test_shakhov_target_relaxes_the_heat_flux_at_pr(rng: np.random.Generator) -> None:
    """Shakhov's target has the pressure tensor of the Maxwellian and (1 - Pr) q."""
    model = kinetic_model("shakhov", 0.9, 2)
    grid, f = _random_state(2, rng)
    frame = LocalFrame.of(f, grid)
    t = Moments.of(target(frame, f, model, grid), grid)
    mom = frame.mom
    np.testing.assert_allclose(t.q, (1 - model.prandtl) * mom.q, atol=1e-9)
    np.testing.assert_allclose(t.P[:, 0, 0], mom.n * mom.T, rtol=1e-9)
    np.testing.assert_allclose(t.P[:, 0, 1], 0, atol=1e-9)


# BGK's linear rates get the same checks as Shakhov's, with the slow tests
@pytest.fixture(scope="module", params=[pytest.param("bgk", marks=pytest.mark.slow), "shakhov"])
def linearised_d2(request: pytest.FixtureRequest) -> HCSLinearisation:
    """Each model's HCS linearisation at alpha 0.9, d = 2 (its Jacobian costs seconds)."""
    return HCSLinearisation(kinetic_model(request.param, 0.9, 2), nv=24)


def test_shear_mode_rate_is_navier_stokes_to_order_k2(linearised_d2: HCSLinearisation) -> None:
    """At small k the HCS's shear-mode rate differs from zeta* - eta* k^2 / 2 only at
    order k^4: the k^2 part of the difference, fitted from two wave numbers, is below
    1e-4 (a 1% error in eta* gives 5e-3)."""
    lin = linearised_d2
    coef = lin.model.coefficients
    (k1, k2) = ks = (0.0125, 0.025)
    d1, d2 = (lin.rates(k).transverse - (coef.zeta_star - coef.eta_star * k**2 / 2) for k in ks)
    assert abs((d1 / k1**4 - d2 / k2**4) / (1 / k1**2 - 1 / k2**2)) < 1e-4


def _check_measured_transport(lin: HCSLinearisation) -> None:
    coef = lin.model.coefficients
    coarse, fine = lin.measured_coefficients(0.02), lin.measured_coefficients(0.01)
    for key, value in fine.items():
        extrapolated = (4 * value - coarse[key]) / 3
        assert extrapolated == pytest.approx(getattr(coef, key), rel=2e-4), key


def test_measured_transport_is_the_chapman_enskog_limit(linearised_d2: HCSLinearisation) -> None:
    """The fluxes of the HCS's hydrodynamic modes give eta*, kappa* and mu* of the
    model's own Navier-Stokes limit (:class:`KineticRates`) up to O(k^2): extrapolated
    from k = 0.02 and 0.01, within 2e-4 relative (a 1% error in a coefficient is 1e-2)."""
    _check_measured_transport(linearised_d2)


@pytest.mark.slow
@pytest.mark.parametrize("name", MODELS)
def test_measured_transport_of_spheres(name: str) -> None:
    """As for disks, with the reduced third component."""
    _check_measured_transport(HCSLinearisation(kinetic_model(name, 0.9, 3), nv=24))


@pytest.mark.slow
@pytest.mark.parametrize("name", MODELS)
def test_critical_length_shifts_at_order_kc2(name: str) -> None:
    """The model's own L_c differs from its Navier-Stokes limit's by a relative amount
    proportional to k_c^2 (a Burnett-order effect): the ratio of the shifts at alpha 0.99
    and 0.95 is that of k_c^2 within a quarter."""
    shifts, kc2 = [], []
    for alpha in (0.99, 0.95):
        model = kinetic_model(name, alpha, 2)
        c = model.coefficients
        k_ns = math.sqrt(2 * c.zeta_star / c.eta_star)
        k_kin = HCSLinearisation(model, nv=20).critical_wavenumber()
        shifts.append(k_ns / k_kin - 1)
        kc2.append(k_ns**2)
    assert shifts[0] < 0 and shifts[1] < 0
    assert shifts[0] / shifts[1] == pytest.approx(kc2[0] / kc2[1], rel=0.25)


@pytest.fixture(scope="module")
def shakhov_fig1() -> object:
    """The Shakhov model's shear state at alpha 0.95, L/L_c 1.2, default grid."""
    return solve_kinetic(KineticConfig(Scene(0.95, 2, L_over_Lc=1.2)))


def test_shear_state_has_uniform_pxx(shakhov_fig1) -> None:
    """Steady momentum balance along the gradient: P_xx is uniform (u_x = 0)."""
    res = shakhov_fig1
    assert res.success
    mom = Moments.of(res.f, res.grid)
    pxx = mom.P[:, 0, 0]
    assert np.ptp(pxx) / np.mean(pxx) < 1e-8
    assert np.max(np.abs(mom.u[:, 0])) < 1e-9
    assert np.mean(mom.n) == pytest.approx(1, abs=1e-12)  # the iteration keeps the mass
    assert res.values["A_T"] > res.values["A_n"]  # beyond Navier-Stokes, as in the DSMC


@pytest.mark.claims
def test_error_estimate_bounds_distance_from_finer_grid(shakhov_fig1) -> None:
    """Every claimed error is at least the distance from a grid finer in x and in v
    with a larger cut-off, and below the goal of 1e-4."""
    res = shakhov_fig1
    fine = solve_kinetic(KineticConfig(res.scene, nx=21, nv=52, c_max=10.5, estimate_error=False))
    for key, claim in res.errors.items():
        assert abs(res.values[key] - fine.values[key]) <= claim, key
        assert claim < 1e-4, key


@pytest.mark.slow
def test_quasi_elastic_limit_is_the_models_navier_stokes() -> None:
    """At fixed L over the model's own L_c, the kinetic shear state differs from that of
    Navier-Stokes with the model's coefficients by O(k_c^2): the differences at alpha
    0.99 are those at 0.95 scaled by the ratio of k_c^2 (0.2), within a factor 2."""
    from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

    diffs = {}
    for alpha in (0.99, 0.95):
        model = kinetic_model("shakhov", alpha, 2)
        c = model.coefficients
        k_ns = math.sqrt(2 * c.zeta_star / c.eta_star)
        own = k_ns / HCSLinearisation(model, nv=20).critical_wavenumber()
        R = 1.1
        kin = solve_kinetic(KineticConfig(Scene(alpha, 2, L_over_Lc=R * own), estimate_error=False))
        ns = solve_steady(SteadyConfig(Scene(alpha, 2, L_over_Lc=R, coefficients="shakhov")))
        diffs[alpha] = {k: kin.values[k] / ns.values[k] - 1 for k in ("A_n", "A_T", "omega_tilde")}
        diffs[alpha]["kc2"] = k_ns**2
    scale = diffs[0.99]["kc2"] / diffs[0.95]["kc2"]
    for key in ("A_n", "A_T", "omega_tilde"):
        assert 0.5 * scale < diffs[0.99][key] / diffs[0.95][key] < 2 * scale, key


def test_bad_grid_and_unknown_model_are_named() -> None:
    with pytest.raises(ParameterError, match="nx"):
        KineticConfig(Scene(0.95, 2, L_over_Lc=1.2), nx=16)
    with pytest.raises(ValueError, match="registered: \\['bgk', 'shakhov'\\]"):
        KineticConfig(Scene(0.95, 2, L_over_Lc=1.2), model="es")


def test_wall_budget_stops_the_iteration_and_says_so() -> None:
    """A budget far below the iteration's need ends it unconverged, within the budget
    plus one iteration, with a message that names the budget and the option."""
    scene = Scene(0.95, 2, L_over_Lc=1.2)
    with pytest.raises(ParameterError, match="wall_budget_s"):
        KineticConfig(scene, wall_budget_s=0.0)
    res = solve_kinetic(KineticConfig(scene, wall_budget_s=0.05, estimate_error=False))
    assert not res.success
    assert "wall-time budget of 0.05 s" in res.message and "raise wall_budget_s" in res.message
    assert 0 < res.cost["iterations"] < KineticConfig(scene).max_iter
    assert res.wall_s < 2.0


def _usf_exact(model, shear_rate: float, n: float, T: float) -> tuple[float, float, float]:
    """The BGK-type model's uniform shear flow in the frame, from its closed second
    moments: P_yy = nu p / L, P_xy = -a P_yy / L, P_xx = (nu p - 2 a P_xy) / L with
    L = nu + zeta + beta and beta from the energy balance (rates per unit s)."""
    from scipy.optimize import brentq

    nu = 2 * model.nu_star * n * math.sqrt(T)
    z = 2 * model.zeta_star * n * math.sqrt(T)
    d, a, p = model.dim, shear_rate, n * T

    def balance(b: float) -> float:
        return b - (2 * a * a * nu / (d * (nu + z + b) ** 2) - z)

    beta = brentq(balance, -z - 0.5 * nu, 10.0)
    L = nu + z + beta
    pyy = nu * p / L
    pxy = -a * pyy / L
    return (nu * p - 2 * a * pxy) / L / p, pyy / p, pxy / p


@pytest.mark.parametrize(
    ("name", "dim", "shear_rate"),
    [
        pytest.param("bgk", 2, 0.3, marks=pytest.mark.slow),
        ("bgk", 2, 0.5),
        pytest.param("shakhov", 3, 0.4, marks=pytest.mark.slow),
    ],
)
def test_uniform_shear_flow_rheology_is_the_models_exact_one(
    name: str, dim: int, shear_rate: float
) -> None:
    """Homogeneous shear in the Lagrangian frame (the term a c_y d f / d c_x) relaxes to
    the model's exact uniform shear flow: shear thinning and normal-stress differences
    (the heat flux vanishes, so Shakhov's is BGK's), to 1e-5.  Stronger shear grows the
    model's algebraic high-velocity tails, which a cut-off of 8 thermal speeds truncates
    (1e-3 at a = 0.9)."""
    model = kinetic_model(name, 0.9, dim)
    grid = PhaseGrid(dim, 1.0, 3, 32, 8.0)
    ones = np.ones(grid.nx)
    f = grid.state(ones, np.zeros((grid.nx, 2)), ones)
    a = shear_rate

    def dfds(f: np.ndarray) -> np.ndarray:
        local, dilation = collision(f, model, grid)
        r0 = local + a * grid.c[None, None, None, :] * grid.velocity_derivative(f, axis=2)
        from ns_granular.kinetic.model import thermal_rate

        beta = -thermal_rate(f, r0, grid) / thermal_rate(f, dilation, grid)
        return r0 + beta * dilation

    dt = 0.06  # RK4 stable for the explicit shear term, a c_max pi / h < 2.8 / dt
    for _ in range(700):  # s = 42: twenty relaxation times of the slowest moment
        k1 = dfds(f)
        k2 = dfds(f + dt / 2 * k1)
        k3 = dfds(f + dt / 2 * k2)
        f = f + dt / 6 * (k1 + 2 * k2 + 2 * k3 + dfds(f + dt * k3))
    mom = Moments.of(f, grid)
    p = mom.n[0] * mom.T[0]
    got = (mom.P[0, 0, 0] / p, mom.P[0, 1, 1] / p, mom.P[0, 0, 1] / p)
    np.testing.assert_allclose(got, _usf_exact(model, a, mom.n[0], mom.T[0]), rtol=1e-5)


def test_solve_and_sweep_answer_with_the_kinetic_model(tmp_path, shakhov_fig1) -> None:
    """``solve(model="kinetic")`` and a kinetic sweep give the kinetic state, with its
    numerical errors; a_xx gets a model error where the DSMC's Boltzmann limit is known,
    and the Navier-Stokes models, which do not report it, are refused."""
    from ns_granular.app.solve import SolveRefused, solve
    from ns_granular.app.sweep import SweepConfig, run_sweep

    ans = solve(shakhov_fig1.scene, model="kinetic", observables=("A_n", "a_xx"))
    assert ans.model == "kinetic"
    assert ans.values["A_T"] == pytest.approx(shakhov_fig1.values["A_T"], rel=1e-9)
    assert ans.errors["A_n"] == pytest.approx(shakhov_fig1.errors["A_n"])
    assert 0 < ans.errors["a_xx"] < ans.model_errors["a_xx"] < abs(ans.values["a_xx"])
    with pytest.raises(SolveRefused, match="newton: does not report a_xx"):
        solve(shakhov_fig1.scene, model="newton", observables=("a_xx",))
    with pytest.raises(ParameterError, match="observables"):
        solve(shakhov_fig1.scene, model="newton", observables=("a_zz",))
    merged = run_sweep(SweepConfig("kinetic", (0.95,), (1.2,)), tmp_path, scheduler="serial")
    point = merged.sel(alpha=0.95, L_over_Lc=1.2)
    assert float(point["A_n_mean"]) == pytest.approx(shakhov_fig1.values["A_n"], rel=1e-9)
