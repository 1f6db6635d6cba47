"""The DSMC shear-state measurement: kernels, estimators, observables, protocol, resume."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dsmc import kernels as K
from dsmc import reference as R
from dsmc.core import DSMCConfig, DSMCSimulation
from dsmc.run import Runner
from dsmc.shear import (
    ShearConfig,
    ShearSampler,
    aligned_profiles,
    run_shear,
    sample_observables,
    scaled_time_and_log_theta,
    theory_particles,
)
from dsmc.statistics import autocorrelation_time, ensemble_estimate, estimate
from ns_granular.core.observables import classify_state
from ns_granular.core.scene import Scene
from ns_granular.core.transport import zeta_star

#: A cheap shear box: alpha = 0.7 has a small L_c (about 15 lambda), so few particles.
ALPHA = 0.7
#: Coarse cells: the viscosity is about 6% high there, which does not matter for the
#: protocol and balance checks below.
CELL = 0.5


def _config(ratio: float, *, seed: int = 3, per_cell: float = 10.0) -> DSMCConfig:
    scene = Scene(ALPHA, 2, L_over_Lc=ratio)
    cells = round(scene.L / CELL) ** 2
    return DSMCConfig(scene, round(per_cell * cells), cell_size=CELL, dt=0.1, seed=seed)


@pytest.mark.parametrize("dim", [2, 3])
def test_slab_and_plane_moments_equal_numpy(dim, rng) -> None:
    box = 7.0
    pos = rng.uniform(0, box, (5000, dim))
    pos[0] = box - 1e-16  # the upper edge goes into the last slab
    vel = rng.standard_normal((5000, dim))
    out = np.empty((dim, 24, 1 + 2 * dim))
    K.slab_moments(pos, vel, box, out)
    np.testing.assert_allclose(out, R.slab_moments_reference(pos, vel, box, 24), rtol=1e-12)
    grid = np.empty((9, 9, 4))
    K.plane_moments(pos, vel, box, 0, 1, grid)
    np.testing.assert_allclose(
        grid, R.plane_moments_reference(pos, vel, box, 0, 1, 9), rtol=1e-12, atol=1e-12
    )


def _ar1(phi: float, n: int, rng) -> np.ndarray:
    x = np.empty(n)
    x[0] = rng.standard_normal() / math.sqrt(1 - phi**2)
    eps = rng.standard_normal(n)
    for i in range(1, n):
        x[i] = phi * x[i - 1] + eps[i]
    return x


def test_error_of_a_correlated_mean_matches_ar1_theory(rng) -> None:
    """AR(1) with phi = 0.9: tau_int = (1 + phi) / (2 (1 - phi)) = 9.5, and the standard
    error of the mean is sqrt(2 tau_int var / n).  The estimate must be within 25% (the
    estimator's own scatter at n / tau_int ~ 2000 is about 10%), and the plain
    std/sqrt(n) would be 4.4 times too small."""
    phi, n = 0.9, 20000
    x = _ar1(phi, n, rng)
    tau_exact = (1 + phi) / (2 * (1 - phi))
    assert autocorrelation_time(x) == pytest.approx(tau_exact, rel=0.25)
    exact = math.sqrt(2 * tau_exact / (1 - phi**2) / n)
    e = estimate(x, min_batch=50)
    assert e.stderr == pytest.approx(exact, rel=0.25)
    assert not e.rough


def test_error_bars_cover_the_truth_chi_square(rng) -> None:
    """Over 40 AR(1) series the normalised deviations of the mean from 0 have a reduced
    chi-square near one (0.5-1.6 holds with probability > 0.99 for 40 degrees of freedom)
    when the errors are right; with the naive std/sqrt(n) it would be about 19."""
    z = []
    for _ in range(40):
        x = _ar1(0.9, 4000, rng)
        e = estimate(x, min_batch=40)
        z.append(e.mean / e.stderr)
    chi2 = float(np.mean(np.square(z)))
    assert 0.5 < chi2 < 1.6


def test_ensemble_error_is_spread_but_not_below_the_runs_errors() -> None:
    mean, err = ensemble_estimate([1.0, 1.2, 0.8, 1.0], [0.01] * 4)
    assert mean == pytest.approx(1.0)
    assert err == pytest.approx(np.std([1.0, 1.2, 0.8, 1.0], ddof=1) / 2)
    _, err = ensemble_estimate([1.0, 1.0], [0.1, 0.1])
    assert err == pytest.approx(math.sqrt(0.02) / 2)


def _synthetic_sums(
    L: float,
    slabs: int,
    A_n: float,
    A_T: float,
    omega: float,
    a_xx: float,
    x0: float,
    theta: float = 0.7,
    count: float = 1e6,
) -> np.ndarray:
    """Slab sums of slab-averaged analytic profiles (exact Fourier content):
    n = 1 - A_n c2, T/theta = 1 + A_T c2, u = sqrt(2 theta) omega sin, T_xx/T = 1 + a_xx c2."""
    w = L / slabs
    k = 2 * math.pi / L
    x = (np.arange(slabs) + 0.5) * w
    s1 = math.sin(k * w / 2) / (k * w / 2)
    s2 = math.sin(k * w) / (k * w)
    c2 = np.cos(2 * k * (x - x0)) * s2
    n = 1 - A_n * c2
    T = theta * (1 + A_T * c2)
    u = math.sqrt(2 * theta) * omega * np.sin(k * (x - x0)) * s1
    txx = T * (1 + a_xx * c2)
    tyy = 2 * T - txx
    N = count * n
    sums = np.zeros((2, slabs, 5))
    sums[0, :, 0] = N
    sums[0, :, 2] = N * u
    sums[0, :, 3] = N * txx
    dudx = (np.roll(u, -1) - np.roll(u, 1)) / (2 * w)
    sums[0, :, 4] = N * (tyy + u**2 + dudx**2 * w**2 / 12)
    sums[1, :, 0] = count  # a flat profile along y
    return sums


@pytest.mark.parametrize("x0", [0.0, 3.1, 17.9])
def test_sample_observables_recover_a_known_profile_at_any_phase(x0) -> None:
    L, slabs = 20.0, 64
    sums = _synthetic_sums(L, slabs, 0.08, 0.11, 0.9, -0.03, x0)
    obs = sample_observables(sums, 0, 1, L)
    # theta of the sampled profile differs from its mean T by O(A_n A_T); A_T is
    # measured against it, as the paper's T / theta
    theta = obs["theta_sim"]
    assert obs["A_n"] == pytest.approx(0.08, rel=1e-10)
    assert obs["A_T"] == pytest.approx(0.11 * 0.7 / theta, rel=1e-3)
    assert obs["omega_tilde"] == pytest.approx(0.9 * math.sqrt(0.7 / theta), rel=1e-3)
    assert obs["a_xx"] == pytest.approx(-0.03, rel=2e-2)
    gap = abs(obs["phase"] - x0) % L
    assert min(gap, L - gap) < 1e-9
    prof = aligned_profiles(sums, 0, 1, obs["phase"], L)
    x = (np.arange(slabs) + 0.5) * L / slabs
    k = 2 * math.pi / L
    # aligned: u ~ sin(k x) with no phase left
    c1 = np.mean(prof["u"] * np.exp(-1j * k * x))
    assert abs(np.angle(2j * c1)) < 1e-9


def test_classify_state_removes_bin_noise(rng) -> None:
    """A homogeneous gas binned with 50 particles per bin: the bin means scatter with
    rms sqrt(T/50) = 0.14 sqrt(T), above the HCS threshold of 0.05.  With the noise
    removed it reads hcs (in 20 draws); a shear flow still reads shear."""
    bins, per_bin = 16, 50
    n = np.ones((bins, bins))
    T = np.ones((bins, bins))
    for _ in range(20):
        ux = rng.standard_normal((bins, bins)) / math.sqrt(per_bin)
        uy = rng.standard_normal((bins, bins)) / math.sqrt(per_bin)
        assert classify_state(n, ux, uy, T) != "hcs"
        assert classify_state(n, ux, uy, T, particles_per_bin=per_bin) == "hcs"
    x = (np.arange(bins) + 0.5) / bins
    shear = uy + np.sin(2 * math.pi * x)[:, None]
    assert classify_state(n, ux, shear, T, particles_per_bin=per_bin) == "shear"


def test_cooling_ratio_is_one_below_Lc() -> None:
    """Below L_c the gas stays homogeneous, so d ln theta / ds = -2 zeta*: the cooling
    ratio measured through the shear code path (slab theta, scaled time integrated in
    simulation units) must be 1 within 1.5% (the first-Sonine zeta* is within 0.3% of
    the DSMC's HCS cooling, and the statistical error of this run is about 0.5%)."""
    scene = Scene(ALPHA, 2, L_over_Lc=0.8)
    cells = round(scene.L / CELL) ** 2
    cfg = DSMCConfig(scene, 30 * cells, cell_size=CELL, dt=0.1, seed=5)
    sampler = ShearSampler(32, 8)
    runner = Runner(DSMCSimulation(cfg), [sampler], sample_every=1.0)
    runner.run(150.0)
    arr = sampler.arrays()
    s, log_theta, _ = scaled_time_and_log_theta(arr, cfg)
    keep = arr["tau"] >= 20
    ratio = -(log_theta[keep][-1] - log_theta[keep][0]) / (s[keep][-1] - s[keep][0])
    ratio /= 2 * float(zeta_star(ALPHA, 2))
    assert ratio == pytest.approx(1.0, abs=0.015)
    assert set(arr["label"]) == {"hcs"}


def test_theory_particles_have_the_theory_profiles() -> None:
    cfg = _config(1.3, per_cell=40)
    pos, vel = theory_particles(cfg)
    sums = R.slab_moments_reference(pos, vel, cfg.L, 32)
    obs = sample_observables(sums, 0, 1, cfg.L)
    from ns_granular.core.theory import free_shear_state

    th = free_shear_state(ALPHA, 2, cfg.L)
    # sampling noise of 7e4 particles in 32 slabs: about 1% of A and of omega
    assert obs["A_n"] == pytest.approx(th.A, rel=0.08)
    assert obs["A_T"] == pytest.approx(th.A, rel=0.1)
    assert obs["omega_tilde"] == pytest.approx(th.omega_tilde, rel=0.03)


@pytest.fixture(scope="module")
def shear_run():
    cfg = ShearConfig(
        _config(1.3, seed=3), initial="theory", window=60.0, settle=15.0, slabs=64, tau_max=400.0
    )
    return run_shear(cfg)


def test_shear_run_records_its_own_start(shear_run) -> None:
    """A DSMC file records the DSMC's start, not the scene's PDE initial condition."""
    attrs = shear_run.dataset.attrs
    assert attrs["initial"] == "theory"
    assert "initial_kind" not in attrs and "amplitude" not in attrs


def test_shear_run_forms_and_balances_momentum(shear_run) -> None:
    """The protocol ends in the shear state, and the DSMC's own x-momentum balance holds:
    n T_xx is uniform (A_Pxx = A_T - A_n + a_xx to first order) within 3 sigma plus 5%
    of A_T - A_n (second-order terms of the amplitudes), while A_T - A_n itself is many
    sigma from zero: Navier-Stokes' uniform n T fails and the normal stresses make up
    the difference."""
    r = shear_run
    assert r.success and r.extra["state"] == "shear"
    v, e = r.values, r.errors
    gap = v["A_T_minus_A_n"]
    assert gap > 5 * e["A_T_minus_A_n"]
    assert abs(v["A_Pxx"]) < 3 * e["A_Pxx"] + 0.05 * gap
    assert v["a_xx"] < 0 < v["a_yy"]
    assert 0.2 < v["cooling_ratio"] < 1.0
    assert v["energy_ratio"] > 1.0
    for key in ("A_n", "A_T", "omega_tilde", "cooling_ratio", "A_Pxx"):
        assert 0 < e[key] < 0.1 * abs(v[key]) + 0.01


def test_shear_run_summary_keys(shear_run) -> None:
    out = shear_run.summary()
    for key in (
        "A_n",
        "A_T",
        "omega_tilde",
        "cooling_ratio",
        "energy_ratio",
        "A_Pxx",
        "a_xx",
        "a_yy",
        "Txx_over_T",
        "Tyy_over_T",
        "A_T_minus_A_n",
    ):
        assert math.isfinite(out[key]) and math.isfinite(out[f"{key}_stderr"])
    for key in ("state", "tau_shear", "tau_final", "collisions", "mcs_over_lambda", "wall_s"):
        assert key in out
    ds = shear_run.dataset
    assert {"profile_n", "profile_T", "profile_u", "A_n", "state"} <= set(ds.data_vars)


@pytest.mark.parametrize("stop", [20.0, 43.5])
def test_shear_run_resumes_bit_for_bit(tmp_path, stop: float) -> None:
    """A run stopped at tau_max ``stop`` and resumed with tau_max 400 equals the
    straight run, which checks its stopping rule every 10 collisions per particle and
    stops at the check at 50 (settle and window: 40).  Stopped at a check (20), or
    inside the last chunk (43.5, as a signal can stop a run): the resumed run must
    complete the chunk before it checks.  It used to check at once and stop at 43.5
    (the sweep's SIGINT kill test failed so in 3 of 8 runs)."""
    cfg = ShearConfig(
        _config(1.3, seed=4), initial="theory", window=30.0, settle=10.0, slabs=64, tau_max=400.0
    )
    straight = run_shear(cfg)
    ck = tmp_path / "ck.npz"
    first = run_shear(dataclasses.replace(cfg, tau_max=stop), checkpoint=ck)
    if stop < cfg.settle_tau + cfg.window_tau:
        assert not first.success and "raise tau_max" in first.message
    resumed = run_shear(cfg, checkpoint=ck, resume=ck)
    assert resumed.success
    for key in ("A_n", "A_T", "omega_tilde", "cooling_ratio", "A_Pxx"):
        assert resumed.values[key] == straight.values[key]
        assert resumed.errors[key] == straight.errors[key]
    assert resumed.extra["collisions"] == straight.extra["collisions"]


def test_shear_config_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="L/L_c"):
        ShearConfig(DSMCConfig(Scene(ALPHA, 2, L_over_Lc=0.9), 20000, cell_size=CELL))
    with pytest.raises(ValueError, match=r"^initial"):
        ShearConfig(_config(1.3), initial="vortex")
    with pytest.raises(ValueError, match="particles per slab"):
        ShearConfig(_config(1.3), slabs=4096)
    with pytest.raises(ValueError, match=r"^window"):
        ShearConfig(_config(1.3), window=float("nan"))
    with pytest.raises(ValueError, match=r"^tau_max"):
        ShearConfig(_config(1.3), tau_max=float("inf"))


def test_A_T_does_not_depend_on_the_slab_width_once_thin() -> None:
    """The same run sampled in 32 and 64 slabs (0.6 and 0.3 lambda): the window means of
    A_T differ by less than 3 standard errors of their paired difference, and by less
    than 1% of A_T (the sinc and within-slab-flow corrections remove the width effect)."""
    cfg = _config(1.3, seed=8)
    samplers = [ShearSampler(slabs, 8) for slabs in (32, 64)]
    runner = Runner(DSMCSimulation(cfg, particles=theory_particles(cfg)), samplers)
    runner.run(120.0)
    series = []
    for smp in samplers:
        arr = smp.arrays()
        _, _, obs = scaled_time_and_log_theta(arr, cfg)
        series.append(obs["A_T"][arr["tau"] >= 20])
    diff = estimate(series[0] - series[1], min_batch=5)
    assert abs(diff.mean) < 3 * diff.stderr + 1e-12
    assert abs(diff.mean) < 0.01 * float(np.mean(series[1]))


def test_seeds_are_independent_and_errors_honest() -> None:
    """Four seeds: different runs whose spread matches their own error bars (reduced
    chi-square of the A_n means within [0.05, 4]: a 99% range for 3 degrees of
    freedom), so the ensemble error falls like 1/sqrt(seeds)."""
    from dsmc.shear import measure_shear

    cfg = ShearConfig(_config(1.3, seed=20), initial="theory", window=60.0, settle=15.0, slabs=64)
    res = measure_shear(cfg, seeds=4)
    per_seed = res.dataset
    a = per_seed["A_n"].values
    e = per_seed["A_n_stderr"].values
    assert len(set(a)) == 4
    chi2 = float(np.sum(((a - a.mean()) / e) ** 2)) / 3
    assert 0.05 < chi2 < 4
    assert res.errors["A_n"] < 0.75 * float(np.mean(e))  # ~ 1/sqrt(4) of one run's


@pytest.mark.slow
def test_homogeneous_and_theory_starts_end_in_the_same_state() -> None:
    """The paper's homogeneous start (growth from noise, vortex stage) and the theory
    start reach the same shear state: 3 seeds each, A_n, A_T, omega~ and the cooling
    ratio within 3 combined standard errors (about 1.5 minutes)."""
    from dsmc.shear import measure_shear

    results = {}
    for initial in ("homogeneous", "theory"):
        cfg = ShearConfig(
            _config(1.3, seed=40),
            initial=initial,
            window=80.0,
            settle=20.0,
            slabs=64,
            tau_max=3000.0,
        )
        results[initial] = measure_shear(cfg, seeds=3)
        assert results[initial].success, results[initial].message
    h, t = results["homogeneous"], results["theory"]
    for k in ("A_n", "A_T", "omega_tilde", "cooling_ratio"):
        sigma = math.hypot(h.errors[k], t.errors[k])
        assert abs(h.values[k] - t.values[k]) < 3 * sigma, k


@pytest.mark.filterwarnings("ignore:the expected mean collision")  # coarse cells on purpose
def test_hard_spheres_shear_state_balances_x_momentum() -> None:
    """d = 3 (coarse cells of one lambda, theory start): the shear state forms, n T_xx is
    uniform within 3 sigma plus 5% of A_T - A_n, and A_T > A_n by many sigma."""
    scene = Scene(ALPHA, 3, L_over_Lc=1.3)
    dsmc = DSMCConfig.from_per_cell(scene, 10, cell_size=1.0, dt=0.1, seed=2)
    res = run_shear(ShearConfig(dsmc, initial="theory", window=60.0, settle=10.0, slabs=32))
    v, e = res.values, res.errors
    assert res.success and res.extra["state"] == "shear"
    gap = v["A_T_minus_A_n"]
    assert gap > 5 * e["A_T_minus_A_n"]
    assert abs(v["A_Pxx"]) < 3 * e["A_Pxx"] + 0.05 * gap
    # traceless: T_xx + T_yy + T_zz = 3 T, with T_zz between T_xx and T_yy
    assert v["Txx_over_T"] < 1 < v["Tyy_over_T"]


def test_wall_budget_stops_a_run_with_its_state_named(tmp_path) -> None:
    """A budget far below the run's cost stops it at the first check (every 10 tau),
    names the state and the budget, and is not a measurement; the checkpoint it leaves
    resumes to the run without a budget, bit for bit."""
    cfg = ShearConfig(
        _config(1.3, seed=4), initial="theory", window=30.0, settle=10.0, slabs=64, tau_max=400.0
    )
    ck = tmp_path / "ck.npz"
    stopped = run_shear(cfg, checkpoint=ck, wall_budget_s=1e-6)
    assert not stopped.success
    assert "wall-time budget of 1e-06 s" in stopped.message and "in state" in stopped.message
    assert stopped.extra["tau_final"] < 10.5  # one chunk, to within a time step
    resumed = run_shear(cfg, checkpoint=ck, resume=ck)
    straight = run_shear(cfg)
    assert resumed.values["A_n"] == straight.values["A_n"]
    with pytest.raises(ValueError, match="wall_budget_s"):
        run_shear(cfg, wall_budget_s=0.0)
