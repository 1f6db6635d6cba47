r"""The free shear state measured by DSMC, with error bars.

Protocol (the paper's, section IV)
----------------------------------
1. Start from a homogeneous Gaussian state (``initial="homogeneous"``) or from particles
   sampled from the paper's profiles (``initial="theory"``), which skips the growth of
   the shear mode from noise and ends in the same state.
2. Every ``sample_every`` collisions per particle, sum the particles' velocity moments in
   ``slabs`` thin slabs across every axis (``dsmc.kernels.slab_moments``), find the
   shear: the gradient axis ``a`` and flow component ``f`` whose slab profile
   :math:`u_f(x_a)` carries most energy in the fundamental mode; and label the state
   (:func:`ns_granular.core.observables.classify_state` on a ``bins`` x ``bins`` grid in the
   (a, f) plane, its sampling noise removed).
3. Run until the label has been ``shear``, with the same (a, f), for ``settle + window``
   collisions per particle, or stop at ``tau_max`` and say which state the gas is in.
4. Average the observables of each sample in the last ``window`` (each sample rotated
   so that the flow is along y and measured at its own phase, which is the same as
   shifting the profiles before averaging them).

Observables of one sample
-------------------------
With the flow along y and the gradient along x, slab j (width w, centre x_j) holds
:math:`N_j` particles; :math:`n_j = N_j/\langle N\rangle`, :math:`u_j`,
:math:`T_{xx,j}`, :math:`T_{yy,j}` (peculiar velocity variances) and
:math:`T_j = \mathrm{tr}\,T_{ij}/d`.  :math:`\theta = \sum N_j T_j/\sum N_j`.  The
phase :math:`x_0` makes :math:`u \propto \sin k_m(x - x_0)`, and with
:math:`c_2 = \cos 2k_m(x - x_0)`:

.. math::
    A_n = -2\langle (n - 1) c_2\rangle/s_2, \quad
    A_T = 2\langle (T/\theta - 1) c_2\rangle/s_2, \quad
    \tilde\omega = |\hat u_1|/(s_1\sqrt\theta),

    A_{P_{xx}} = 2\langle (P_{xx}/\langle P_{xx}\rangle - 1) c_2\rangle/s_2, \quad
    a_{ii} = 2\langle (T_{ii}/T - 1) c_2\rangle/s_2,

where :math:`P_{xx} = n T_{xx}`, :math:`\hat u_1 = 2\langle u e^{-ik_m x}\rangle` and
:math:`s_m = \sin(m k_m w/2)/(m k_m w/2)` undoes the slab average of a mode.  The flow
inside a slab adds :math:`(u')^2 w^2/12` to :math:`T_{yy}`; it is removed.  In the
steady state the x-momentum balance makes :math:`P_{xx}` uniform, so to first order
:math:`A_{P_{xx}} = A_T - A_n + a_{xx} = 0`.

The cooling ratio is :math:`\zeta^*_S/\zeta^* = -\beta/(2\zeta^*)` with
:math:`\beta = d\ln\theta/ds` over the window, the scaled time s of eq. (3.2)
integrated in simulation units (:math:`ds = \nu(\theta_{sim})\,dt_{sim}/2`), and the
energy ratio is the kinetic energy per particle over :math:`d\theta/2`.

Units: lengths in mean free paths, tau in collisions per particle (counted).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import xarray as xr
from numpy.typing import NDArray
from tqdm.auto import tqdm

from dsmc.core import T0, DSMCConfig, DSMCSimulation, reference_frequency
from dsmc.kernels import plane_moments, slab_moments
from dsmc.protocol import (
    BATCH_RELAXATIONS,
    MIN_WINDOW_TAU,
    SETTLE_RELAXATIONS,
    WINDOW_RELAXATIONS,
    relaxation_tau,
)
from dsmc.rng import initial_generator
from dsmc.run import TAU_BAR, CheckpointError, RunInterrupted, Runner, resume_runner
from dsmc.samplers import Sampler
from dsmc.statistics import MIN_BATCHES, Estimate, ensemble_estimate, estimate
from ns_granular.core.io import metadata
from ns_granular.core.names import DSMC_INITIAL_NAMES
from ns_granular.core.observables import classify_state
from ns_granular.core.results import RunResult
from ns_granular.core.status import STATUS_STOPPED, STATUS_SUCCESS
from ns_granular.core.transport import zeta_star
from ns_granular.core.validate import ParameterError, check_integer, check_positive

__all__ = [
    "INITIAL_STATES",
    "OBSERVABLES",
    "RunInterrupted",
    "ShearConfig",
    "ShearResult",
    "ShearSampler",
    "combine_seeds",
    "measure_shear",
    "relaxation_tau",
    "run_shear",
    "sample_observables",
    "scaled_time_and_log_theta",
    "theory_particles",
]

logger = logging.getLogger(__name__)

#: Observables reported with a standard error (``<name>_stderr``).
OBSERVABLES = (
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
)
#: Starting states of a shear run.
INITIAL_STATES = DSMC_INITIAL_NAMES
#: Fewest particles per slab and per label bin on average.
MIN_PER_SLAB = 100
MIN_PER_BIN = 20
#: Fewest samples in the averaging window (the error estimate needs batches).
MIN_WINDOW_SAMPLES = 10
#: Fewest slabs (the 2 k_m mode needs several per wavelength).
MIN_SLABS = 16


@dataclass(frozen=True)
class ShearConfig:
    """A DSMC measurement of the free shear state.

    Attributes
    ----------
    dsmc
        The particle run (:class:`dsmc.core.DSMCConfig`); its scene must lie above L_c.
    tau_max
        Collisions per particle after which the run stops in whatever state it is.
    window
        Collisions per particle averaged (default: ``WINDOW_RELAXATIONS``
        relaxation times of the amplitude, at least ``MIN_WINDOW_TAU``).
    settle
        Collisions per particle of shear state waited before the window (default:
        ``SETTLE_RELAXATIONS`` relaxation times).
    initial
        ``"homogeneous"`` (the paper's start) or ``"theory"`` (the paper's profiles).
    slabs
        Slabs across the gradient for the profiles.
    bins
        Bins per side of the grid the state label is taken from.
    sample_every
        Sampling interval in collisions per particle.

    Examples
    --------
    >>> from dsmc import DSMCConfig, ShearConfig
    >>> from ns_granular import Scene
    >>> dsmc = DSMCConfig.from_per_cell(Scene(0.9, 2, L_over_Lc=1.2), 10, seed=0)
    >>> cfg = ShearConfig(dsmc, initial="theory")
    >>> cfg.dsmc.scene.L_over_Lc, cfg.initial
    (1.2, 'theory')
    """

    dsmc: DSMCConfig
    _: dataclasses.KW_ONLY
    tau_max: float = 5000.0
    window: float | None = None
    settle: float | None = None
    initial: str = "homogeneous"
    slabs: int = 128
    bins: int = 16
    sample_every: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.dsmc, DSMCConfig):
            msg = f"ShearConfig needs a DSMCConfig, got {self.dsmc!r}"
            raise ValueError(msg)
        self.dsmc.scene.require_shear_box()
        check_positive(self.tau_max, "tau_max")
        check_positive(self.sample_every, "sample_every")
        if self.initial not in INITIAL_STATES:
            raise ParameterError(
                f"{{initial}} {self.initial!r} is not one of {INITIAL_STATES}", "initial"
            )
        for name, value in (("window", self.window), ("settle", self.settle)):
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ParameterError(
                    f"{{{name}}} must be a finite number >= 0 of collisions per particle, "
                    f"got {value}",
                    name,
                )
        check_integer(self.slabs, "slabs", minimum=MIN_SLABS)
        check_integer(self.bins, "bins", minimum=4)
        per_slab = self.dsmc.particles / self.slabs
        if per_slab < MIN_PER_SLAB:
            raise ParameterError(
                f"{per_slab:.3g} particles per slab is too few for the profiles (need >= "
                f"{MIN_PER_SLAB}): use fewer {{slabs}} (<= "
                f"{self.dsmc.particles // MIN_PER_SLAB}) or more particles",
                "slabs",
            )
        per_bin = self.dsmc.particles / self.bins**2
        if per_bin < MIN_PER_BIN:
            raise ParameterError(
                f"{per_bin:.3g} particles per label bin is too few (need >= {MIN_PER_BIN}): "
                f"use fewer {{bins}} or more particles",
                "bins",
            )
        if self.window_tau < MIN_WINDOW_SAMPLES * self.sample_every:
            raise ParameterError(
                f"{{window}} {self.window_tau:g} holds fewer than {MIN_WINDOW_SAMPLES} samples "
                f"(one every {self.sample_every:g} collisions per particle): use {{window}} >= "
                f"{MIN_WINDOW_SAMPLES * self.sample_every:g}",
                "window",
            )

    @property
    def seed(self) -> int:
        """Seed of the particle run."""
        return self.dsmc.seed

    @property
    def relaxation_tau(self) -> float:
        """Relaxation time of the shear amplitude (:func:`relaxation_tau`)."""
        return relaxation_tau(self.dsmc.scene)

    @property
    def window_tau(self) -> float:
        if self.window is not None:
            return float(self.window)
        return max(MIN_WINDOW_TAU, WINDOW_RELAXATIONS * self.relaxation_tau)

    @property
    def settle_tau(self) -> float:
        if self.settle is not None:
            return float(self.settle)
        return SETTLE_RELAXATIONS[self.initial] * self.relaxation_tau

    @property
    def batch_samples(self) -> int:
        """Samples per batch of the batch-means errors."""
        return max(1, round(BATCH_RELAXATIONS * self.relaxation_tau / self.sample_every))

    def with_seed(self, seed: int) -> ShearConfig:
        return dataclasses.replace(self, dsmc=dataclasses.replace(self.dsmc, seed=seed))

    def as_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["dsmc"] = self.dsmc.as_dict()
        return out


def theory_particles(config: DSMCConfig) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""Particles sampled from the paper's free shear state (eqs. 3.19-3.21).

    Gradient along x, flow along y: density :math:`\propto 1 - A\cos 2k_m x`, local
    Maxwellian at :math:`T \propto 1 + A\cos 2k_m x` around the flow
    :math:`u_y = \sqrt{2\theta}\,\tilde\omega\sin k_m x` (eq. 3.21).  The simulation then
    removes the momentum and sets the energy.  Uses the run's seed.
    """
    scene = config.scene
    th = scene.theory("paper")
    rng = initial_generator(config.seed)
    n, d, L = config.particles, config.dim, config.L
    k = 2 * math.pi / L
    x = np.empty(0)
    while x.size < n:  # rejection sampling of 1 - A cos 2kx
        trial = rng.uniform(0.0, L, size=2 * n)
        keep = rng.uniform(0.0, 1 + th.A, size=2 * n) < 1 - th.A * np.cos(2 * k * trial)
        x = np.concatenate([x, trial[keep]])
    pos = rng.uniform(0.0, L, size=(n, d))
    pos[:, 0] = x[:n]
    temperature = T0 * (1 + th.A * np.cos(2 * k * pos[:, 0]))
    vel = rng.standard_normal((n, d)) * np.sqrt(temperature)[:, None]
    vel[:, 1] += math.sqrt(2 * T0) * th.omega_tilde * np.sin(k * pos[:, 0])
    return pos, vel


def _shear_axes(sums: NDArray[np.float64]) -> tuple[int, int]:
    """(gradient axis, flow component) whose slab profile has most fundamental-mode energy."""
    d, slabs = sums.shape[0], sums.shape[1]
    phase = np.exp(-2j * math.pi * (np.arange(slabs) + 0.5) / slabs)
    best, pair = -1.0, (0, 1)
    for a in range(d):
        count = np.maximum(sums[a, :, 0], 1.0)
        for f in range(d):
            if f == a:
                continue
            e = abs(np.mean(sums[a, :, 1 + f] / count * phase))
            if e > best:
                best, pair = e, (a, f)
    return pair


def _slab_fields(
    sums: NDArray[np.float64], axis: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Counts, mean velocities (slabs, d) and velocity variances (slabs, d) of the
    slabs across ``axis``."""
    d = sums.shape[0]
    s = sums[axis]
    count = s[:, 0]
    if np.any(count < 2):
        msg = (
            f"a slab holds fewer than 2 particles ({int(count.min())}): use fewer slabs or "
            f"more particles"
        )
        raise ValueError(msg)
    u = s[:, 1 : 1 + d] / count[:, None]
    return count, u, s[:, 1 + d :] / count[:, None] - u**2


def sample_observables(
    sums: NDArray[np.float64], axis: int, flow: int, length: float
) -> dict[str, float]:
    """The observables of one sample from its slab sums (see the module docstring).

    Also returns ``theta_sim``, the granular temperature in simulation units, for the
    scaled time, and ``phase`` (x0 in mean free paths).
    """
    d, slabs = sums.shape[0], sums.shape[1]
    s = sums[axis]
    count, u, tii = _slab_fields(sums, axis)
    w = length / slabs
    k = 2 * math.pi / length
    # the flow inside a slab adds (du/dx)^2 w^2 / 12 to the variance along the flow
    dudx = (np.roll(u[:, flow], -1) - np.roll(u[:, flow], 1)) / (2 * w)
    tii[:, flow] -= dudx**2 * w**2 / 12
    T = tii.sum(axis=1) / d
    theta = float(np.sum(count * T) / np.sum(count))
    n = count / count.mean()
    x = (np.arange(slabs) + 0.5) * w
    c1 = np.mean(u[:, flow] * np.exp(-1j * k * x))
    x0 = float((-np.angle(2j * c1) / k) % length)
    cos2 = np.cos(2 * k * (x - x0))
    s1 = math.sin(k * w / 2) / (k * w / 2)
    s2 = math.sin(k * w) / (k * w)

    def amp(f: NDArray[np.float64]) -> float:
        return 2 * float(np.mean((f - 1) * cos2)) / s2

    pxx = n * tii[:, axis]
    A_n = -amp(n)
    A_T = amp(T / theta)
    return {
        "A_n": A_n,
        "A_T": A_T,
        "omega_tilde": 2 * abs(c1) / s1 / math.sqrt(2 * theta),
        "energy_ratio": float(s[:, 1 + d :].sum() / count.sum()) / (d * theta),
        "A_Pxx": amp(pxx / pxx.mean()),
        "a_xx": amp(tii[:, axis] / T),
        "a_yy": amp(tii[:, flow] / T),
        "Txx_over_T": float(np.sum(count * tii[:, axis]) / np.sum(count * T)),
        "Tyy_over_T": float(np.sum(count * tii[:, flow]) / np.sum(count * T)),
        "A_T_minus_A_n": A_T - A_n,
        "theta_sim": theta,
        "phase": x0,
    }


def aligned_profiles(
    sums: NDArray[np.float64], axis: int, flow: int, phase: float, length: float
) -> dict[str, NDArray[np.float64]]:
    """n, T/theta, u/sqrt(theta), T_xx/T, T_yy/T of one sample, shifted by ``phase``
    (a Fourier phase shift) so that u ~ sin(k_m x)."""
    d, slabs = sums.shape[0], sums.shape[1]
    count, u, tii = _slab_fields(sums, axis)
    T = tii.sum(axis=1) / d
    theta = float(np.sum(count * T) / np.sum(count))
    fields = {
        "n": count / count.mean(),
        "T": T / theta,
        "u": u[:, flow] / math.sqrt(theta),
        "Txx_over_T": tii[:, axis] / T,
        "Tyy_over_T": tii[:, flow] / T,
    }
    shift = np.exp(2j * math.pi * np.fft.rfftfreq(slabs, 1.0 / slabs) * phase / length)
    return {k: np.fft.irfft(np.fft.rfft(v) * shift, slabs) for k, v in fields.items()}


class ShearSampler(Sampler):
    """Slab sums across every axis, the shear axes and the state label of each sample."""

    name: ClassVar[str] = "shear"

    def __init__(self, slabs: int = 128, bins: int = 16) -> None:
        super().__init__()
        self.slabs = int(slabs)
        self.bins = int(bins)

    def measure(self, sim: DSMCSimulation) -> dict[str, Any]:
        c, s = sim.config, sim.state
        d = c.dim
        sums = np.empty((d, self.slabs, 1 + 2 * d))
        slab_moments(s.pos, s.vel, c.L, sums)
        axis, flow = _shear_axes(sums)
        grid = np.empty((self.bins, self.bins, 4))
        plane_moments(s.pos, s.vel, c.L, axis, flow, grid)
        count = np.maximum(grid[..., 0], 1.0)
        ua, uf = grid[..., 1] / count, grid[..., 2] / count
        T = np.maximum(grid[..., 3] / count - ua**2 - uf**2, 1e-12) / d
        label = classify_state(count, ua, uf, T, particles_per_bin=c.particles / self.bins**2)
        return {
            "time": s.time,
            "log_scale": s.log_scale,
            "physical_time": sim.physical_time,
            "axis": axis,
            "flow": flow,
            "label": label,
            "sums": sums,
        }


def _shear_run(labels: NDArray[Any], pairs: NDArray[np.int64]) -> int:
    """Index of the first sample of the current run of ``shear`` labels with one (a, f)."""
    i = len(labels)
    while i > 0 and labels[i - 1] == "shear" and np.array_equal(pairs[i - 1], pairs[-1]):
        i -= 1
    return i


@dataclass(kw_only=True)
class ShearResult(RunResult):
    """A DSMC free-shear-state measurement (a :class:`~ns_granular.core.results.RunResult`).

    ``values`` holds the observables of ``OBSERVABLES`` (NaN when the shear state
    was not reached and held), ``errors`` their standard errors, and ``extra`` the
    state, ``tau_shear`` (when the shear state formed), ``tau_final``, the collisions
    and the mean collision separation.
    """

    estimates: dict[str, Estimate] = dataclasses.field(default_factory=dict)

    #: ``errors`` are standard errors, not bounds: the summary shows ``<key>_stderr``.
    errors_are_bounds: ClassVar[bool] = False

    def sweep_data(self) -> xr.Dataset:
        """The measurement without its time series: the mean aligned profiles, and the
        attributes of the run."""
        return self.dataset.drop_dims("tau") if "tau" in self.dataset.dims else self.dataset

    def summary(self) -> dict[str, Any]:
        """The common summary, with ``<key>_stderr`` (standard errors) for every observable."""
        out = super().summary()
        for k in OBSERVABLES:
            out[f"{k}_stderr"] = self.errors.get(k, math.nan)
        return out


def _window_estimates(
    config: ShearConfig,
    obs: dict[str, NDArray[np.float64]],
    s: NDArray[np.float64],
    log_theta: NDArray[np.float64],
) -> dict[str, Estimate]:
    """Estimates of every observable over the window samples."""
    zs = float(zeta_star(config.dsmc.alpha, config.dsmc.dim))
    out = {
        k: estimate(obs[k], min_batch=config.batch_samples)
        for k in OBSERVABLES
        if k != "cooling_ratio"
    }
    ratio = -np.diff(log_theta) / np.diff(s) / (2 * zs)
    e = estimate(ratio, min_batch=config.batch_samples)
    chord = -(log_theta[-1] - log_theta[0]) / (s[-1] - s[0]) / (2 * zs)
    out["cooling_ratio"] = dataclasses.replace(e, mean=float(chord))
    return out


def run_shear(
    config: ShearConfig,
    *,
    checkpoint: str | Path | None = None,
    checkpoint_every: float = 50.0,
    resume: str | Path | None = None,
    check_every: float = 10.0,
    wall_budget_s: float | None = None,
    progress: bool = False,
    desc: str = "dsmc shear",
    stop: Callable[[], bool] | None = None,
) -> ShearResult:
    """One seed of the shear-state protocol (module docstring); resumable bit for bit.

    Parameters
    ----------
    config
        The measurement.
    checkpoint, checkpoint_every
        Checkpoint file and interval in tau (a final checkpoint is always written).
    resume
        Continue from this checkpoint (the same DSMC configuration).
    check_every
        Interval in tau at which the stopping rule is evaluated.
    wall_budget_s
        Wall-time budget in seconds: the run stops, with its state named, at the end of
        the first ``check_every`` chunk past it (``None``: no budget).  A run stopped so
        is not a measurement.
    progress
        Show a progress bar, to the expected end: the shear label plus the settle and
        the window (while no shear state is labelled, the end if it came now).
    desc
        The progress bar's label.
    stop
        Polled after every ``check_every`` chunk: when it returns True the run writes
        its checkpoint and raises :class:`~ns_granular.core.interrupts.RunInterrupted`
        (a sweep's client stopping its members on another machine).
    """
    if wall_budget_s is not None:
        check_positive(wall_budget_s, "wall_budget_s")
    started = time.perf_counter()
    c = config.dsmc
    sampler = ShearSampler(config.slabs, config.bins)
    if resume is not None:
        runner = resume_runner(resume, [sampler], c, checkpoint)
    else:
        particles = theory_particles(c) if config.initial == "theory" else None
        runner = Runner(
            DSMCSimulation(c, particles=particles),
            [sampler],
            sample_every=config.sample_every,
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
        )
    need = config.settle_tau + config.window_tau
    done = out_of_time = False
    bar = tqdm(
        total=min(config.tau_max, runner.sim.tau + need),
        initial=runner.sim.tau,
        disable=not progress,
        desc=desc,
        leave=False,
        bar_format=TAU_BAR,
    )

    def chunk_end(tau: float) -> float:
        return min(config.tau_max, (math.floor(tau / check_every) + 1) * check_every)

    # the stopping rule is evaluated where chunks end, as in an uninterrupted run: a run
    # resumed from a checkpoint written inside a chunk (at a signal, or a periodic
    # checkpoint) first completes that chunk
    at_check = resume is None or runner.sim.tau >= chunk_end(runner.tau_previous)
    while True:
        records = sampler.records
        if at_check and records:
            labels = np.array([r["label"] for r in records])
            pairs = np.array([(r["axis"], r["flow"]) for r in records], dtype=np.int64)
            first = _shear_run(labels, pairs)
            tau_now = float(records[-1]["tau"])
            if first < len(records) and tau_now - float(records[first]["tau"]) >= need:
                done = True
                break
            # the run ends when the current shear state has lasted settle + window: the
            # bar's total follows that end, or the earliest end while there is no shear
            start = float(records[first]["tau"]) if first < len(records) else tau_now
            end = start + need
            bar.total = min(config.tau_max, end)
            bar.set_postfix_str("shear" if first < len(records) else "no shear yet")
        if runner.sim.tau >= config.tau_max:
            break
        try:
            runner.run(chunk_end(runner.sim.tau), final_checkpoint=False, bar=bar)
            if stop is not None and stop():
                runner.stop(signal.SIGTERM, "stopped by its client")
        except RunInterrupted:
            bar.close()
            raise
        at_check = True
        # checked after a chunk, so that a stopped run has samples to name its state by
        if wall_budget_s is not None and time.perf_counter() - started > wall_budget_s:
            out_of_time = True
            break
    bar.close()
    if checkpoint is not None or resume is not None:
        runner.save(runner.checkpoint)  # type: ignore[arg-type]
    budget = f"the wall-time budget of {wall_budget_s:g} s" if out_of_time else None
    return _shear_result(config, runner, sampler, done, budget)


def scaled_time_and_log_theta(
    arr: dict[str, NDArray[Any]], config: DSMCConfig
) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """Scaled time s, log of the physical theta and the per-sample observables of the
    records of a :class:`ShearSampler`.

    s is integrated in simulation units, :math:`ds = \nu(\theta_{sim})\\,dt_{sim}/2`
    (trapezoid rule over the samples; theta_sim changes by < 1% between samples), and
    :math:`\\ln\theta = \\ln\theta_{sim} - 2\\ln\\Lambda`.
    """
    per_sample = [
        sample_observables(sums, int(a), int(f), config.L)
        for sums, a, f in zip(arr["sums"], arr["axis"], arr["flow"], strict=True)
    ]
    obs = {k: np.array([p[k] for p in per_sample]) for k in per_sample[0]}
    nu = np.array([reference_frequency(t, config.dim) for t in obs["theta_sim"]])
    s = np.concatenate([[0.0], np.cumsum(0.25 * (nu[1:] + nu[:-1]) * np.diff(arr["time"]))])
    log_theta = np.log(obs["theta_sim"]) - 2 * arr["log_scale"]
    return s, log_theta, obs


def _shear_message(
    config: ShearConfig,
    tau: NDArray[np.float64],
    in_window: NDArray[np.bool_],
    tau_shear: float,
    state_now: str,
    rough: list[str],
    stop: str | None,
) -> str:
    """What the run did: its averaging window, or where it stopped and what to do."""
    if in_window.any():
        message = (
            f"shear state from tau = {tau_shear:.6g}, averaged over tau {tau[in_window][0]:.6g}"
            f"-{tau[-1]:.6g}"
        )
        if rough:
            which = "all observables" if len(rough) == len(OBSERVABLES) else ", ".join(rough)
            message += (
                f"; error bars rough (the window holds fewer than 4 batches of 2 relaxation "
                f"times): {which}"
            )
        return message
    held = tau[-1] - tau_shear if math.isfinite(tau_shear) else 0.0
    where = f"at tau {tau[-1]:.6g}, at {stop}," if stop else f"at tau_max {config.tau_max:g}"
    return (
        f"stopped {where} in state {state_now!r}"
        + (
            f" (shear for {held:.4g} of the {config.settle_tau + config.window_tau:.4g} "
            f"collisions per particle needed)"
            if state_now == "shear"
            else ""
        )
        + (
            "; give it more time, or resume from the checkpoint"
            if stop
            else "; raise tau_max, or resume from the checkpoint with a larger tau_max"
        )
    )


def _window_profiles(
    arr: dict[str, NDArray[Any]],
    phase: NDArray[np.float64],
    in_window: NDArray[np.bool_],
    L: float,
    min_batch: int,
) -> dict[str, NDArray[np.float64]]:
    """The window's mean profiles, each sample aligned on its shear mode's phase, and
    their standard errors slab by slab (``<name>_stderr``, batch means as for the
    observables; left out when the window is too short for an error bar)."""
    stack = [
        aligned_profiles(arr["sums"][i], int(arr["axis"][i]), int(arr["flow"][i]), phase[i], L)
        for i in np.flatnonzero(in_window)
    ]
    out = {k: np.mean([p[k] for p in stack], axis=0) for k in stack[0]}
    if len(stack) >= 2 * MIN_BATCHES:
        for k in list(out):
            series = np.array([p[k] for p in stack])
            out[f"{k}_stderr"] = np.array(
                [estimate(series[:, j], min_batch=min_batch).stderr for j in range(series.shape[1])]
            )
    return out


def _shear_result(
    config: ShearConfig,
    runner: Runner,
    sampler: ShearSampler,
    done: bool,
    stop: str | None = None,
) -> ShearResult:
    c = config.dsmc
    arr = sampler.arrays()
    tau = arr["tau"]
    labels = arr["label"].astype(str)
    pairs = np.stack([arr["axis"], arr["flow"]], axis=1).astype(np.int64)
    s, log_theta, obs = scaled_time_and_log_theta(arr, c)
    first = _shear_run(labels, pairs)
    tau_final = float(runner.sim.tau)
    state_now = str(labels[-1])
    tau_shear = float(tau[first]) if first < len(tau) else math.nan
    in_window = np.zeros(len(tau), dtype=bool)
    estimates: dict[str, Estimate] = {}
    if done:
        in_window = tau >= tau[-1] - config.window_tau
        w = in_window
        estimates = _window_estimates(config, {k: v[w] for k, v in obs.items()}, s[w], log_theta[w])
    values: dict[str, Any] = {k: (estimates[k].mean if done else math.nan) for k in OBSERVABLES}
    errors = {k: (estimates[k].stderr if done else math.nan) for k in OBSERVABLES}
    rough = sorted(k for k, e in estimates.items() if e.rough)
    state = runner.sim.state
    message = _shear_message(config, tau, in_window, tau_shear, state_now, rough, stop)
    profiles = (
        _window_profiles(arr, obs["phase"], in_window, c.L, config.batch_samples) if done else {}
    )
    ds = _shear_dataset(config, tau, labels, obs, s, log_theta, in_window, profiles)
    extra = {
        "state": state_now,
        "tau_shear": tau_shear,
        "tau_final": tau_final,
        "collisions": state.collisions,
        "mcs_over_lambda": state.mcs_over_lambda,
        "particles": c.particles,
        "cell_size": c.cell_length,
        "dt": c.dt,
        "initial": config.initial,
        "window": config.window_tau,
        "settle": config.settle_tau,
        "relaxation_tau": config.relaxation_tau,
        "direction": "xyz"[int(pairs[-1][1])],
    }
    ds.attrs.update({k: v for k, v in extra.items() if isinstance(v, int | float | str)})
    ds.attrs.update({f"{k}_stderr": errors[k] for k in OBSERVABLES})
    ds.attrs.update({k: values[k] for k in OBSERVABLES})
    ds.attrs["wall_s"] = runner.wall_s
    return ShearResult(
        scene=c.scene,
        config=config,
        status=STATUS_SUCCESS if done else STATUS_STOPPED,
        message=message,
        values=values,
        errors=errors,
        wall_s=runner.wall_s,
        cost={
            "steps": state.step,
            "particle_steps": state.step * c.particles,
        },
        dataset=ds,
        extra=extra,
        estimates=estimates,
    )


def _shear_dataset(
    config: ShearConfig,
    tau: NDArray[np.float64],
    labels: NDArray[Any],
    obs: dict[str, NDArray[np.float64]],
    s: NDArray[np.float64],
    log_theta: NDArray[np.float64],
    in_window: NDArray[np.bool_],
    profiles: dict[str, NDArray[np.float64]],
) -> xr.Dataset:
    series = {k: ("tau", obs[k]) for k in ("A_n", "A_T", "omega_tilde", "A_Pxx", "energy_ratio")}
    data: dict[str, Any] = {
        **series,
        "state": ("tau", labels.astype("U8")),
        "s": ("tau", s),
        "log_theta": ("tau", log_theta),
        "in_window": ("tau", in_window.astype(np.int8)),
    }
    coords: dict[str, Any] = {"tau": tau}
    if profiles:
        slabs = config.slabs
        coords["x_slab"] = (np.arange(slabs) + 0.5) * config.dsmc.L / slabs
        data.update({f"profile_{k}": ("x_slab", v) for k, v in profiles.items()})
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(metadata(config.dsmc, seed=config.dsmc.seed))
    ds.attrs["shear_config_json"] = json.dumps(config.as_dict(), default=str)
    return ds


def measure_shear(
    config: ShearConfig,
    *,
    seeds: int = 1,
    checkpoint: str | Path | None = None,
    checkpoint_every: float = 50.0,
    resume: bool = False,
    wall_budget_s: float | None = None,
    progress: bool = False,
    stop: Callable[[], bool] | None = None,
) -> ShearResult:
    """The shear-state measurement over ``seeds`` seeds (config's seed, seed + 1, ...).

    ``wall_budget_s`` is the budget of each seed, ``stop`` polled as in ``run_shear``.

    The ensemble values are the means over the seeds, their errors the spread over the
    seeds over sqrt(K), never below the runs' own errors combined
    (:func:`dsmc.statistics.ensemble_estimate`).  With ``checkpoint``, seed S uses the
    file ``<stem>.seedS<suffix>`` (one seed: the file itself); ``resume`` continues
    from those that exist (one seed: the file must exist).
    """
    check_integer(seeds, "seeds", minimum=1)
    results = []
    for k in range(seeds):
        cfg = config.with_seed(config.dsmc.seed + k)
        path = None
        if checkpoint is not None:
            p = Path(checkpoint)
            path = p if seeds == 1 else p.with_name(f"{p.stem}.seed{cfg.dsmc.seed}{p.suffix}")
        if resume and seeds == 1 and path is not None and not path.exists():
            msg = f"the checkpoint {path} does not exist: there is nothing to resume"
            raise CheckpointError(msg)
        res = run_shear(
            cfg,
            checkpoint=path,
            checkpoint_every=checkpoint_every,
            resume=path if resume and path is not None and path.exists() else None,
            wall_budget_s=wall_budget_s,
            progress=progress,
            desc=f"dsmc shear, seed {k + 1} of {seeds}" if seeds > 1 else "dsmc shear",
            stop=stop,
        )
        results.append(res)
    if seeds == 1:
        return results[0]
    return combine_seeds(config, results)


def combine_seeds(config: ShearConfig, results: list[ShearResult]) -> ShearResult:
    """One ensemble result from runs of several seeds."""
    ok = [r for r in results if r.success]
    values: dict[str, Any] = {}
    errors: dict[str, float] = {}
    for k in OBSERVABLES:
        if len(ok) == len(results):
            values[k], errors[k] = ensemble_estimate(
                [r.values[k] for r in ok], [r.errors[k] for r in ok]
            )
        else:
            values[k], errors[k] = math.nan, math.nan
    seeds = [r.config.dsmc.seed for r in results]
    per_seed = xr.Dataset(
        {
            **{k: ("seed", [r.values[k] for r in results]) for k in OBSERVABLES},
            **{f"{k}_stderr": ("seed", [r.errors[k] for r in results]) for k in OBSERVABLES},
            "tau_shear": ("seed", [r.extra["tau_shear"] for r in results]),
            "tau_final": ("seed", [r.extra["tau_final"] for r in results]),
            "state": ("seed", np.array([r.extra["state"] for r in results], dtype="U8")),
        },
        coords={"seed": seeds},
    )
    names = [str(v) for v in results[0].dataset.data_vars if str(v).startswith("profile_")]
    means = [n for n in names if not n.endswith("_stderr")]
    parts = [per_seed]
    if ok and means:
        stacked = xr.concat([r.dataset[names] for r in ok], dim="seed")
        parts.append(stacked[means].mean("seed"))
        # the mean of independent seeds: its error from theirs
        stderrs = [n for n in names if n.endswith("_stderr")]
        parts.append((stacked[stderrs] ** 2).sum("seed") ** 0.5 / len(ok))
    ds = xr.merge(parts)
    ds.attrs.update(results[0].dataset.attrs)
    ds.attrs.update({k: values[k] for k in OBSERVABLES})
    ds.attrs.update({f"{k}_stderr": errors[k] for k in OBSERVABLES})
    ds.attrs["seeds"] = len(results)
    wall = sum(r.wall_s for r in results)
    ds.attrs["wall_s"] = wall
    failed = [r.config.dsmc.seed for r in results if not r.success]
    extra = dict(results[0].extra)
    extra.update(
        state=",".join(sorted({r.extra["state"] for r in results})),
        tau_shear=float(np.nanmax([r.extra["tau_shear"] for r in results])),
        tau_final=float(max(r.extra["tau_final"] for r in results)),
        collisions=int(sum(r.extra["collisions"] for r in results)),
        mcs_over_lambda=float(np.mean([r.extra["mcs_over_lambda"] for r in results])),
        seeds=len(results),
    )
    return ShearResult(
        scene=config.dsmc.scene,
        config=config,
        status=STATUS_STOPPED if failed else STATUS_SUCCESS,
        message=(
            f"{len(results)} seeds, mean and ensemble error"
            if not failed
            else f"seeds {failed} did not reach and hold the shear state: {results[0].message}"
        ),
        values=values,
        errors=errors,
        wall_s=wall,
        cost={k: sum(r.cost[k] for r in results) for k in results[0].cost},
        dataset=ds,
        extra=extra,
    )
