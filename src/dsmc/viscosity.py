r"""Effective shear viscosity of the DSMC from the decay of a transverse velocity wave.

A box below the shear critical size is seeded with :math:`u_y = U\sin(k x)`.  In the
theta-rescaled frame its amplitude over the thermal speed decays as
:math:`\exp[(\zeta^* - \eta k^2/2) s]` (linear theory, :mod:`ns_granular.core.theory`), with
``k`` in scaled units and ``s`` the scaled time.  The fitted rate gives the DSMC's
effective reduced viscosity :math:`\eta_{eff} = 2(\zeta^* - \text{rate})/k^2`, to be
compared with the Navier-Stokes :math:`\eta^*` and followed against cell size and time
step (the discretisation errors scale as their squares).

The scaled time is accumulated from the simulation clock: :math:`ds = \nu(T)\,dt/2`
with :math:`\nu = 4\langle v\rangle_T/((2+d)\lambda)` (eq. 3.3) at the peculiar
temperature ``T`` of the simulation, which the velocity rescaling makes equivalent to
the physical clock.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import xarray as xr

from dsmc.core import DSMCConfig, DSMCSimulation, mean_speed
from dsmc.kernels import rescale, velocity_sums
from ns_granular.core.io import metadata
from ns_granular.core.results import RunResult
from ns_granular.core.status import STATUS_SUCCESS
from ns_granular.core.transport import eta_star, zeta_star
from ns_granular.core.units import l_per_lambda

__all__ = ["ViscosityMeasurement", "measure_viscosity"]

#: Collisions per particle skipped before fitting (initial non-local relaxation).
SKIP_TAU = 3.0
#: Fewest collisions per particle of decay fitted after them.
MIN_FIT_TAU = 1.0


@dataclass(kw_only=True)
class ViscosityMeasurement(RunResult):
    """Decay rate of the seeded shear wave and the effective viscosity, over seeds.

    The common :class:`~ns_granular.core.results.RunResult`: ``values`` holds ``eta_eff``
    and the decay ``rate``, ``errors`` their standard errors over seeds (NaN for one
    seed); ``dataset`` the rate of every seed.

    Attributes
    ----------
    rate, rate_stderr
        Decay rate of u / sqrt(T) in scaled time s (negative), mean and standard error
        over seeds.
    eta_eff, eta_stderr
        Effective reduced viscosity and its standard error.
    eta_star
        Navier-Stokes value for comparison.
    particle_steps
        Work done (particles x steps, all seeds).
    """

    #: ``errors`` are standard errors, not bounds (the summary shows ``<key>_stderr``).
    errors_are_bounds: ClassVar[bool] = False

    seeds: int
    rate: float
    rate_stderr: float
    eta_eff: float
    eta_stderr: float
    eta_star: float
    particle_steps: int

    def summary(self) -> dict[str, Any]:
        """The common summary, with the standard errors of the fitted viscosity."""
        out = super().summary()
        out.update(
            eta_eff_stderr=self.eta_stderr,
            seeds=self.seeds,
            particle_steps_per_s=self.particle_steps / self.wall_s if self.wall_s else None,
        )
        return out


def _run_one(config: DSMCConfig, amplitude: float, tau_end: float) -> tuple[float, int, float]:
    """Decay rate, particle-steps and mean collision separation of one seed."""
    sim = DSMCSimulation(config)
    d = config.dim
    k_lam = 2 * math.pi / config.L
    s_vel = sim.state.vel
    s_vel[:, 1] += amplitude * np.sin(k_lam * sim.state.pos[:, 0])
    sums = np.empty(d + 1)
    velocity_sums(s_vel, sums)
    rescale(s_vel, 0.5 * d, sums)
    s_time, s_scaled = [], []
    amp = []
    s = 0.0
    t_prev = 0.0
    while sim.tau < tau_end:
        sim.step()
        v = sim.state.vel
        a = 2 * float(np.mean(v[:, 1] * np.sin(k_lam * sim.state.pos[:, 0])))
        T_pec = float(np.mean(np.sum(v * v, axis=1))) / d - a * a / (2 * d)
        s += 2 * mean_speed(T_pec, d) / (2 + d) * (sim.state.time - t_prev)
        t_prev = sim.state.time
        if sim.tau >= SKIP_TAU:
            s_time.append(sim.tau)
            s_scaled.append(s)
            amp.append(a / math.sqrt(T_pec))
    rate = float(np.polyfit(np.array(s_scaled), np.log(np.abs(amp)), 1)[0])
    return rate, sim.state.step * config.particles, sim.state.mcs_over_lambda


def measure_viscosity(
    config: DSMCConfig,
    *,
    seeds: int = 4,
    amplitude: float = 0.3,
    tau_end: float = 40.0,
) -> ViscosityMeasurement:
    """Seeded shear-wave decay in ``config``'s box (must be below L_c), over ``seeds``.

    Parameters
    ----------
    config
        Box, particles, cell size and time step; its seed is the first of the seeds.
    seeds
        Number of independent runs.
    amplitude
        Initial wave amplitude over the thermal speed.
    tau_end
        Collisions per particle per run.
    """
    if not tau_end >= SKIP_TAU + MIN_FIT_TAU:
        msg = (
            f"tau_end = {tau_end} collisions per particle leaves too little decay to fit "
            f"after the first {SKIP_TAU} (the initial relaxation): use tau_end >= "
            f"{SKIP_TAU + MIN_FIT_TAU}"
        )
        raise ValueError(msg)
    t0 = time.perf_counter()
    rates, work, mcs = [], 0, []
    for i in range(seeds):
        cfg = dataclasses.replace(config, seed=config.seed + i)
        r, w, m = _run_one(cfg, amplitude, tau_end)
        rates.append(r)
        work += w
        mcs.append(m)
    rate = float(np.mean(rates))
    err = float(np.std(rates, ddof=1) / math.sqrt(seeds)) if seeds > 1 else float("nan")
    k = 2 * math.pi / (config.L * l_per_lambda(config.dim))
    z = float(zeta_star(config.alpha, config.dim))
    eta = 2 * (z - rate) / k**2
    eta_err = 2 * err / k**2
    eta_ns = float(eta_star(config.alpha, config.dim))
    ds = xr.Dataset(
        {"rate": ("seed", np.array(rates))},
        coords={"seed": config.seed + np.arange(seeds)},
        attrs=metadata(
            config,
            seeds=seeds,
            amplitude=amplitude,
            tau_end=tau_end,
            eta_eff=eta,
            mcs_over_lambda=float(np.mean(mcs)),
        ),
    )
    ds["rate"].attrs.update(
        units="1", long_name="decay rate of the shear wave per unit scaled time s"
    )
    return ViscosityMeasurement(
        scene=config.scene,
        config=config,
        status=STATUS_SUCCESS,
        message=f"{seeds} seed(s) to tau = {tau_end:g}",
        values={
            "eta_eff": eta,
            "rate": rate,
            "eta_star": float(eta_star(config.alpha, config.dim)),
        },
        errors={"eta_eff": eta_err, "rate": err},
        wall_s=time.perf_counter() - t0,
        cost={"particle_steps": work},
        extra={
            "mcs_over_lambda": float(np.mean(mcs)),
            "collisions_scheme": config.collisions,
            "rounding": config.rounding,
            "parallel": config.parallel,
        },
        dataset=ds,
        seeds=seeds,
        rate=rate,
        rate_stderr=err,
        eta_eff=eta,
        eta_stderr=eta_err,
        eta_star=eta_ns,
        particle_steps=work,
    )
