"""DSMC runs: elastic gas, HCS cooling and a2, reproducibility and restarts, bad input."""

from __future__ import annotations

import dataclasses
import json
import math

import numba
import numpy as np
import pytest
from scipy import stats

from dsmc.core import (
    COLLISION_SCHEMES,
    DEFAULT_CELL,
    DEFAULT_DT,
    DSMCConfig,
    DSMCSimulation,
    DSMCState,
    mean_speed,
)
from dsmc.run import MD_HCS, HCSResult, RunInterrupted, Runner, load_checkpoint, run_hcs
from dsmc.samplers import HCSSampler, ModeSampler, make_sampler
from ns_granular.app.cli import main
from ns_granular.core.scene import Scene
from ns_granular.core.theory import critical_length

P_MIN = 1e-3
#: First Sonine approximation vs DSMC for a2: deviations of a few 1e-3 are known for
#: 0.7 <= alpha < 1 (measured here: 3.3e-3 at alpha = 0.9, 3.6e-3 at 0.7, disks).
SONINE_MARGIN = 5e-3
#: Cooling per collision against theory (issue requirement).
COOLING_TOL = 0.005


def _hcs_config(alpha: float, dim: int, seed: int = 1) -> DSMCConfig:
    """A box below the shear instability (0.8 L_c, at most 10 lambda in 3D)."""
    cell = 0.5 if dim == 2 else 1.0
    L = min(0.8 * float(critical_length(alpha, dim)), 10.0 if dim == 3 else 20.0)
    m = round(L / cell)
    return DSMCConfig(
        Scene(alpha, dim, L=m * cell), 30 * m**dim, cell_size=cell, dt=0.15, seed=seed
    )


@pytest.mark.filterwarnings("ignore:the expected mean collision")  # HCS: blind to cells
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("alpha", [0.9, 0.7])
def test_hcs_cooling_and_a2(alpha: float, dim: int) -> None:
    res = run_hcs(_hcs_config(alpha, dim), 150)
    assert res.dlnT_dtau == pytest.approx(res.dlnT_dtau_theory, rel=COOLING_TOL)
    assert abs(res.a2 - res.a2_theory) < 3 * res.a2_stderr + SONINE_MARGIN
    ds = res.dataset
    # Haff's law in physical time.  The initial Gaussian cools at another rate until a2
    # has relaxed (a few collisions), which shifts the prefactor by up to 2% (alpha = 0.7)
    assert np.all(np.abs(ds["theta_over_TH"].values - 1) < 0.03)
    assert ds.attrs["seed"] == 1


#: theta / T_H of a long run against one: the cooling rate per unit physical time
#: differs from zeta_0 by the Sonine error, which shifts the ratio's limit (zeta_0 /
#: zeta)^2 (measured: 1.006 at alpha 0.5, disks).
HAFF_LIMIT_TOL = 0.02


@pytest.mark.slow  # 4500 collisions per particle
@pytest.mark.filterwarnings("ignore:the expected mean collision")
def test_hcs_past_the_range_of_a_double() -> None:
    """alpha 0.5 for 4500 collisions per particle: the cumulated rescale Lambda passes
    the largest double (ln Lambda > 709.8, at tau of about 3700) and theta underflows.
    The run goes on (it used to stop with an OverflowError), and the HCS is the same
    on both sides of the crossing: the cooling per collision (slopes of ln theta
    within the cooling tolerance; 0.15-0.26% apart for two seeds with a shorter second
    window) and Haff's law in physical time (the late theta / T_H, whose limit is the
    constant (zeta_0 / zeta)^2, equal within 3 standard errors)."""
    from dsmc.core import LOG_FLOAT_MAX

    res = run_hcs(_hcs_config(0.5, 2), 4500, sample_every=10.0)
    ds = res.dataset
    tau, log_scale = ds["tau"].values, ds["log_scale"].values
    assert log_scale[-1] > LOG_FLOAT_MAX
    assert ds["theta"].values[-1] == 0.0  # underflow: ln theta is the observable
    assert math.isinf(ds["physical_time"].values[-1])
    log_theta, ratio = ds["log_theta"].values, ds["theta_over_TH"].values
    assert np.all(np.isfinite(log_theta)) and np.all(np.isfinite(ratio))
    cross = tau[np.argmax(log_scale > LOG_FLOAT_MAX)]
    before, after = (tau > 100) & (tau < cross), tau >= cross
    slopes = [np.polyfit(tau[m], log_theta[m], 1)[0] for m in (before, after)]
    assert slopes[1] == pytest.approx(slopes[0], rel=COOLING_TOL)
    means = [ratio[m].mean() for m in (before, after)]
    errors = [ratio[m].std() / math.sqrt(m.sum()) for m in (before, after)]
    assert abs(means[1] - means[0]) < 3 * math.hypot(*errors)
    assert all(abs(m - 1) < HAFF_LIMIT_TOL for m in means)


def _relax_from_uniform_speed(
    dim: int, seed: int, collisions: str = "cell", *, parallel: bool = False
) -> DSMCSimulation:
    # cells of lambda/2: an equilibrium gas is blind to the cell size
    cfg = DSMCConfig(
        Scene(1.0, dim, L=10.0 if dim == 2 else 5.0),
        30 * (20 if dim == 2 else 10) ** dim,
        cell_size=0.5,
        dt=0.15,
        seed=seed,
        collisions=collisions,
        parallel=parallel,
    )
    sim = DSMCSimulation(cfg)
    v = sim.state.vel
    v /= np.linalg.norm(v, axis=1, keepdims=True)  # every speed equal: far from Maxwell
    v *= math.sqrt(dim)
    v -= v.mean(axis=0)
    return sim


@pytest.mark.filterwarnings("ignore:the expected mean collision")  # equilibrium: blind to it
@pytest.mark.parametrize(
    ("collisions", "parallel"), [*((c, False) for c in sorted(COLLISION_SCHEMES)), ("cell", True)]
)
@pytest.mark.parametrize("dim", [2, 3])
def test_elastic_gas_relaxes_to_maxwellian_and_collides_at_boltzmann_rate(
    dim: int, collisions: str, parallel: bool
) -> None:
    sim = _relax_from_uniform_speed(dim, seed=4, collisions=collisions, parallel=parallel)
    before = sim.state.vel[:, 0] / math.sqrt(sim.temperature_sim())
    assert stats.kstest(before, "norm").pvalue < P_MIN  # the test can fail
    while sim.tau < 10:
        sim.step()
    t0, c0 = sim.state.time, sim.state.collisions
    while sim.tau < 30:
        sim.step()
    v = sim.state.vel[:, 0] / math.sqrt(sim.temperature_sim())
    assert stats.kstest(v, "norm").pvalue > P_MIN
    n = sim.config.particles
    freq = 2 * (sim.state.collisions - c0) / n / (sim.state.time - t0)
    # Boltzmann frequency of a Maxwellian: sqrt(2) n S_d <v> = <v> / lambda
    assert freq == pytest.approx(mean_speed(1.0, dim), rel=0.01)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
@pytest.mark.parametrize("collisions", sorted(COLLISION_SCHEMES))
def test_parallel_run_is_the_same_for_any_thread_count(collisions: str) -> None:
    """The parallel step sorts alike for any number of chunks, and its collision blocks
    have their own streams: one and two threads give the same run bit for bit."""
    cfg = dataclasses.replace(_hcs_config(0.8, 2), collisions=collisions, parallel=True)
    runs = []
    before = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            sim = DSMCSimulation(cfg)
            for _ in range(30):
                sim.step()
            runs.append(sim.state)
    finally:
        numba.set_num_threads(before)
    for key in ("pos", "vel", "gmax", "remainder", "rng", "tags", "separation"):
        np.testing.assert_array_equal(getattr(runs[0], key), getattr(runs[1], key))
    serial = DSMCSimulation(dataclasses.replace(cfg, parallel=False))
    for _ in range(30):
        serial.step()
    assert not np.array_equal(serial.state.vel, runs[0].vel)  # another realisation


def test_same_seed_same_run() -> None:
    cfg = _hcs_config(0.9, 2)
    a, b = DSMCSimulation(cfg), DSMCSimulation(cfg)
    for _ in range(20):
        a.step()
        b.step()
    np.testing.assert_array_equal(a.state.vel, b.state.vel)
    np.testing.assert_array_equal(a.state.pos, b.state.pos)
    c = DSMCSimulation(dataclasses.replace(cfg, seed=2))
    c.step()
    assert not np.array_equal(a.state.vel[:10], c.state.vel[:10])


@pytest.mark.parametrize(
    ("collisions", "parallel"), [*((c, False) for c in sorted(COLLISION_SCHEMES)), ("cell", True)]
)
def test_restart_is_bit_for_bit(tmp_path, collisions: str, parallel: bool) -> None:
    cfg = dataclasses.replace(_hcs_config(0.8, 2), collisions=collisions, parallel=parallel)
    path = tmp_path / "ck.npz"
    straight = Runner(DSMCSimulation(cfg), [HCSSampler(), ModeSampler()], sample_every=2.0)
    straight.run(30)
    first = Runner(
        DSMCSimulation(cfg),
        [HCSSampler(), ModeSampler()],
        sample_every=2.0,
        checkpoint=path,
        checkpoint_every=1e9,
    )
    first.run(12)
    first.save(path)
    resumed = load_checkpoint(path, [HCSSampler(), ModeSampler()])
    resumed.run(30)
    for key in ("pos", "vel", "gmax", "remainder", "rng", "tags", "separation"):
        np.testing.assert_array_equal(
            getattr(resumed.sim.state, key), getattr(straight.sim.state, key)
        )
    assert resumed.sim.state.collisions == straight.sim.state.collisions
    for s1, s2 in zip(resumed.samplers, straight.samplers, strict=True):
        for k, v in s2.arrays().items():
            np.testing.assert_array_equal(s1.arrays()[k], v)


def test_signal_writes_checkpoint(tmp_path) -> None:
    import os
    import signal

    cfg = _hcs_config(0.9, 2)
    path = tmp_path / "sig.npz"
    sampler = HCSSampler()
    runner = Runner(DSMCSimulation(cfg), [sampler], checkpoint=path, checkpoint_every=1e9)
    orig = sampler.measure

    def measure_then_signal(sim):
        if sim.tau > 3:
            os.kill(os.getpid(), signal.SIGTERM)
        return orig(sim)

    sampler.measure = measure_then_signal  # type: ignore[method-assign]
    with pytest.raises(RunInterrupted, match="signal"):
        runner.run(50)
    back = load_checkpoint(path, [HCSSampler()])
    assert back.sim.state.step == runner.sim.state.step


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"particles": 100}, "too few for the .cell. partners"),
        ({"alpha": 1.5}, r"alpha must lie in \(0, 1\]"),
        ({"dim": 4}, "dim must be 2"),
        ({"L": -1.0}, "L must be positive"),
    ],
)
def test_bad_config(kwargs, match) -> None:
    base = {"alpha": 0.9, "dim": 2, "L": 10.0, "particles": 20000, "cell_size": 0.5}
    p = {**base, **kwargs}
    with pytest.raises(ValueError, match=match):
        DSMCConfig(Scene(p["alpha"], p["dim"], L=p["L"]), p["particles"], cell_size=p["cell_size"])


def test_unsafe_settings_warn() -> None:
    with pytest.warns(UserWarning, match="dt = 0.8 mean free times"):
        DSMCConfig(Scene(0.9, 2, L=10.0), 20000, cell_size=0.5, dt=0.8)
    with pytest.warns(UserWarning, match="mean collision separation 1.04 lambda"):
        DSMCConfig(Scene(0.9, 2, L=10.0), 2000, cell_size=2.0)


def test_candidate_rounding_choice() -> None:
    """Bird's carried remainder is the default; an unknown name lists the registered
    ones; a checkpoint's configuration from before the choice existed reads as
    ``carry``, the rounding its run used, so that it resumes bit for bit."""
    cfg = DSMCConfig(Scene(0.9, 2, L=10.0), 20000, cell_size=0.5, rounding="random")
    with pytest.raises(ValueError, match=r"registered: \['carry', 'poisson', 'random'\]"):
        dataclasses.replace(cfg, rounding="round")
    legacy = cfg.as_dict()
    del legacy["rounding"]
    assert DSMCConfig.from_dict(legacy).rounding == "carry"
    assert dataclasses.replace(cfg, rounding="carry") == DSMCConfig(cfg.scene, 20000, cell_size=0.5)
    assert DSMCConfig.from_dict(cfg.as_dict()) == cfg


def test_sampler_registry() -> None:
    assert isinstance(make_sampler("hcs"), HCSSampler)
    with pytest.raises(ValueError, match=r"registered: \['fields', 'hcs', 'modes', 'pairs'\]"):
        make_sampler("nope")


def test_state_roundtrip() -> None:
    sim = DSMCSimulation(_hcs_config(0.9, 2))
    sim.step()
    back = DSMCState.from_arrays(sim.state.arrays())
    np.testing.assert_array_equal(back.vel, sim.state.vel)
    assert back.collisions == sim.state.collisions
    assert back.physical_time_over_scale == sim.state.physical_time_over_scale
    # a state without an entry is refused (load_checkpoint names the file and the entry)
    partial = sim.state.arrays()
    del partial["physical_time_over_scale"]
    with pytest.raises(KeyError, match="physical_time_over_scale"):
        DSMCState.from_arrays(partial)


def test_cli_dsmc_hcs(capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(["dsmc", "hcs", "--alpha", "0.9", "--particles", "30000", "--tau", "40", "--json"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out.keys() >= {
        "dlnT_dtau",
        "dlnT_dtau_theory",
        "a2",
        "a2_theory",
        "a2_stderr",
        "collisions",
        "particle_steps_per_s",
    }
    assert main(["dsmc", "hcs", "--particles", "10", "--tau", "40"]) == 2


def test_cli_dsmc_viscosity_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    """``dsmc viscosity --json`` reports the issue's keys, and without --cell-size and
    --dt it runs at the DSMCConfig defaults (one short seed: a smoke run)."""
    args = ["dsmc", "viscosity", "--alpha", "0.95", "--dim", "2", "--L", "8", "--seeds", "1"]
    assert main([*args, "--particles-per-cell", "10", "--tau", "12", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out.keys() >= {
        "eta_eff", "eta_eff_stderr", "eta_star", "mcs_over_lambda", "particle_steps", "wall_s"
    }  # fmt: skip
    assert out["cell_size"] == pytest.approx(DEFAULT_CELL)
    assert out["dt"] == DEFAULT_DT
    assert out["rounding"] == "carry"
    assert out["particles"] == 10 * round(8 / DEFAULT_CELL) ** 2
    assert math.isfinite(out["eta_eff"]) and out["eta_eff"] > 0


def test_field_sampler_dataset(tmp_path) -> None:
    """Binned fields reach the Dataset; the binned density mode agrees with the particle
    Fourier mode (the binning only smooths at the bin scale)."""
    from dsmc.samplers import FieldSampler
    from ns_granular.core.io import read_dataset, write_dataset

    cfg = _hcs_config(0.9, 2)
    sim = DSMCSimulation(cfg)
    # imprint a density wave rho = 1 + 0.2 cos(2 k_m x) by thinning-free displacement
    k = 2 * math.pi / cfg.L
    x = sim.state.pos[:, 0]
    sim.state.pos[:, 0] = np.mod(x - 0.1 / k * np.sin(2 * k * x), cfg.L)
    runner = Runner(sim, [FieldSampler(bins=16), ModeSampler()], sample_every=1.0)
    runner.run(0.5)
    ds = runner.dataset()
    assert ds["field_n"].dims == ("tau", "bin_x", "bin_y")
    np.testing.assert_allclose(ds["field_n"].mean(("bin_x", "bin_y")).values, 1.0, rtol=1e-12)
    assert float(ds["rho_2km_0"][0]) == pytest.approx(0.1, rel=0.1)
    # averaging over 16 bins multiplies the mode at 2 k_m by sin(pi/8)/(pi/8) = 0.974
    assert float(ds["binned_rho_2km_0"][0]) == pytest.approx(float(ds["rho_2km_0"][0]), rel=0.05)
    back = read_dataset(write_dataset(ds, tmp_path / "f.nc"))
    assert back["field_T"].shape == ds["field_T"].shape


def test_run_hcs_resume_equals_straight_run(tmp_path) -> None:
    """An interrupted HCS run resumed from its checkpoint gives the same result."""
    cfg = _hcs_config(0.9, 2)
    straight = run_hcs(cfg, 30)
    ck = tmp_path / "h.npz"
    runner = Runner(DSMCSimulation(cfg), [HCSSampler()], sample_every=0.5)
    runner.run(14)
    runner.save(ck)
    resumed = run_hcs(cfg, 30, resume=ck)
    assert resumed.dlnT_dtau == straight.dlnT_dtau
    assert resumed.a2 == straight.a2
    assert resumed.collisions == straight.collisions
    other = DSMCConfig(Scene(0.8, 2, L=cfg.L), cfg.particles, cell_size=cfg.cell_size, dt=cfg.dt)
    with pytest.raises(ValueError, match="resume with the same parameters"):
        run_hcs(other, 30, resume=ck)


def test_resume_checks_and_keeps_statistics(tmp_path) -> None:
    """A resumed run reports the total wall time, refuses a shorter --tau, and a damaged
    or foreign checkpoint is a clear CheckpointError."""
    from dsmc.run import CheckpointError

    cfg = _hcs_config(0.9, 2)
    ck = tmp_path / "h.npz"
    first = run_hcs(cfg, 25, checkpoint=ck)  # the final checkpoint is always written
    resumed = run_hcs(cfg, 25, resume=ck)  # nothing left to do: same numbers, same cost
    assert resumed.dlnT_dtau == first.dlnT_dtau
    assert resumed.wall_s >= first.wall_s
    assert resumed.particle_steps_per_s == pytest.approx(first.particle_steps_per_s, rel=0.5)
    with pytest.raises(ValueError, match="past tau_end"):
        run_hcs(cfg, 21, resume=ck)
    data = dict(np.load(ck))
    data["state/pos"] = data["state/pos"][:-1]
    np.savez(tmp_path / "cut.npz", **data)
    with pytest.raises(CheckpointError, match="damaged or inconsistent"):
        run_hcs(cfg, 30, resume=tmp_path / "cut.npz")
    data = dict(np.load(ck))
    data.pop("format")
    np.savez(tmp_path / "foreign.npz", **data)
    with pytest.raises(CheckpointError, match="format"):
        run_hcs(cfg, 30, resume=tmp_path / "foreign.npz")


@pytest.mark.parametrize("kill_after", [0.4, pytest.param(1.2, marks=pytest.mark.slow)])
def test_sigkill_then_resume_equals_straight_run(tmp_path, kill_after: float) -> None:
    """SIGKILL at a random point of `dsmc hcs` (checkpoint writes included), then resume:
    the same numbers as an uninterrupted run, and no orphan temporary files."""
    import os
    import signal
    import subprocess
    import sys
    import time

    args = ["dsmc", "hcs", "--alpha", "0.9", "--particles", "40000", "--tau", "60", "--json"]
    straight = subprocess.run(
        [sys.executable, "-m", "ns_granular.app.cli", *args],
        capture_output=True,
        text=True,
        check=True,
    )
    ck = tmp_path / "k.npz"
    cmd = [sys.executable, "-m", "ns_granular.app.cli", *args, "--checkpoint", str(ck)]
    proc = subprocess.Popen([*cmd, "--checkpoint-every", "2"], stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not ck.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(kill_after)
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    resumed = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, check=True)
    a, b = json.loads(straight.stdout), json.loads(resumed.stdout)
    for key in ("dlnT_dtau", "a2", "collisions", "steps", "dlnT_dtau_stderr"):
        assert a[key] == b[key], key
    resumed_again = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, check=True)
    assert json.loads(resumed_again.stdout)["a2"] == a["a2"]
    assert not list(tmp_path.glob(".*.tmp"))


def _assert_matches_md(res: HCSResult, alpha: float) -> None:
    """Cooling per collision and a2 within 3 combined sigma of the MD values."""
    slope, slope_err, a2, a2_err = MD_HCS[alpha]
    assert abs(res.dlnT_dtau - slope) < 3 * math.hypot(res.dlnT_dtau_stderr, slope_err)
    assert abs(res.a2 - a2) < 3 * math.hypot(res.a2_stderr, a2_err)


@pytest.mark.filterwarnings("ignore:the expected mean collision")
@pytest.mark.parametrize(
    ("alpha", "parallel"), [*((a, False) for a in sorted(MD_HCS)), (0.9, True)]
)
def test_hcs_matches_event_driven_md(alpha: float, parallel: bool) -> None:
    """Random partners (the default) reproduce MD's cooling per collision and a2 within
    3 combined sigma (hard spheres, cells of one lambda, dt 0.15, tau 300); so do the
    parallel run's block streams."""
    cfg = DSMCConfig(
        Scene(alpha, 3, L=10.0), 30 * 10**3, cell_size=1.0, dt=0.15, seed=1, parallel=parallel
    )
    res = run_hcs(cfg, 300)
    _assert_matches_md(res, alpha)


@pytest.mark.filterwarnings("ignore:the expected mean collision")
@pytest.mark.parametrize(
    "alpha",
    [pytest.param(0.8, marks=pytest.mark.slow), 0.9],  # 0.8: the same check again
)
def test_sbt_hcs_matches_event_driven_md(alpha: float) -> None:
    """Simplified Bernoulli trials reproduce MD's cooling per collision and a2 within 3
    combined sigma, in the set-up of the default scheme's test at a third of its time
    step (at dt 0.15 they cool 0.18% fast at alpha 0.8, with 30 or 100 per cell: the
    validation record)."""
    cfg = DSMCConfig(
        Scene(alpha, 3, L=10.0), 30 * 10**3, cell_size=1.0, dt=0.05, seed=1, collisions="sbt"
    )
    res = run_hcs(cfg, 300)
    _assert_matches_md(res, alpha)


@pytest.mark.slow
@pytest.mark.parametrize("alpha", sorted(MD_HCS))
def test_hcs_at_the_default_cells_matches_md(alpha: float) -> None:
    """At the default cells and time step, with 30 per cell, the HCS agrees with MD
    within 3 combined sigma (box of 4 lambda, tau 300; about a minute each).  With 10
    per cell it does not at alpha 0.8: +0.20% +- 0.04% (README, "The HCS in small
    cells")."""
    m = round(4.0 / DEFAULT_CELL)
    cfg = DSMCConfig(Scene(alpha, 3, L=m * DEFAULT_CELL), 30 * m**3, seed=1)
    res = run_hcs(cfg, 300)
    _assert_matches_md(res, alpha)


@pytest.mark.slow
def test_hcs_with_random_rounding_converges_in_dt_at_10_per_cell() -> None:
    """With 10 per cell in the default cells, random rounding of the candidate numbers
    lets the HCS converge to MD as dt falls: at dt 0.03 within 3 combined sigma
    (alpha 0.8, box of 4 lambda, tau 300; about a minute).  Carrying the fraction
    instead stays 0.20% +- 0.04% fast there (4 seeds), about 4 of this test's combined
    sigma (README, "The HCS in small cells")."""
    m = round(4.0 / DEFAULT_CELL)
    cfg = DSMCConfig(
        Scene(0.8, 3, L=m * DEFAULT_CELL), 10 * m**3, dt=0.03, seed=1, rounding="random"
    )
    res = run_hcs(cfg, 300)
    _assert_matches_md(res, 0.8)
