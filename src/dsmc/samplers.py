"""Samplers: measurements of a running DSMC, recorded on a schedule in tau.

Each sampler returns one record (a dict of floats or arrays) per call; the records are
kept so that they can be checkpointed and turned into an :class:`xarray.Dataset`.
Samplers are looked up by name in :data:`SAMPLERS`.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from dsmc.core import T0, DSMCSimulation, reference_frequency
from ns_granular.observables import shear_observables
from ns_granular.transport import zeta_star

__all__ = ["SAMPLERS", "FieldSampler", "HCSSampler", "ModeSampler", "Sampler", "make_sampler"]


class Sampler:
    """Base class: ``sample(sim)`` appends a record; ``arrays()``/``load()`` checkpoint."""

    name: ClassVar[str] = "base"

    def __init__(self) -> None:
        self.records: list[dict[str, Any]] = []

    def measure(self, sim: DSMCSimulation) -> dict[str, Any]:
        raise NotImplementedError

    def sample(self, sim: DSMCSimulation) -> None:
        self.records.append({"tau": sim.tau, **self.measure(sim)})

    def arrays(self) -> dict[str, np.ndarray]:
        """Records stacked into arrays, one per key."""
        if not self.records:
            return {}
        return {k: np.array([r[k] for r in self.records]) for k in self.records[0]}

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore records from :meth:`arrays` output."""
        keys = list(arrays)
        n = len(arrays[keys[0]]) if keys else 0
        self.records = [{k: arrays[k][i] for k in keys} for i in range(n)]


class HCSSampler(Sampler):
    """theta, theta / T_H (Haff's law, eq. 2.11), energy, velocity moments, a2."""

    name = "hcs"

    def measure(self, sim: DSMCSimulation) -> dict[str, Any]:
        c = sim.config
        d = c.dim
        mean_c2, m4 = sim.speed_moments()  # one compiled pass, the state left as it is
        t_sim = mean_c2 / d
        a2 = m4 / (d * (d + 2) * t_sim**2) - 1
        theta = t_sim * math.exp(-2 * sim.log_scale)
        nu0 = reference_frequency(T0, d)  # eq. 3.3 at T0, lambda = 1
        zeta0 = float(zeta_star(c.alpha, d)) * nu0
        t_haff = T0 / (1 + 0.5 * zeta0 * sim.physical_time) ** 2
        return {
            "theta": theta,
            "log_theta": math.log(t_sim) - 2 * sim.log_scale,
            "theta_over_TH": theta / t_haff,
            "energy_per_particle": 0.5 * mean_c2,
            "v4_moment": m4,
            "a2": a2,
            "physical_time": sim.physical_time,
            "log_scale": sim.log_scale,
        }


class FieldSampler(Sampler):
    """Binned hydrodynamic fields n, u, T and the shear observables computed from them.

    Observables from the bins are named ``binned_*`` (the :class:`ModeSampler` measures
    the density modes from the particles themselves).
    """

    name = "fields"

    def __init__(self, bins: int = 16) -> None:
        super().__init__()
        self.bins = int(bins)

    def binned(self, sim: DSMCSimulation) -> dict[str, np.ndarray]:
        """n / n_H, u, T per bin (d = 2: a bins x bins grid, d = 3: averaged over z)."""
        c, s = sim.config, sim.state
        b = self.bins
        idx = np.minimum((s.pos[:, :2] * (b / c.L)).astype(np.int64), b - 1)
        flat = idx[:, 0] * b + idx[:, 1]
        count = np.bincount(flat, minlength=b * b).astype(float)
        safe = np.maximum(count, 1)
        u = [np.bincount(flat, weights=s.vel[:, k], minlength=b * b) / safe for k in (0, 1)]
        e = np.bincount(flat, weights=np.sum(s.vel**2, axis=1), minlength=b * b) / safe
        T = (e - u[0] ** 2 - u[1] ** 2) / c.dim  # u_z averages to zero in the bins
        shape = (b, b)
        return {
            "n": (count / count.mean()).reshape(shape),
            "ux": u[0].reshape(shape),
            "uy": u[1].reshape(shape),
            "T": T.reshape(shape),
        }

    def measure(self, sim: DSMCSimulation) -> dict[str, Any]:
        f = self.binned(sim)
        obs = shear_observables(f["n"], f["ux"], f["uy"], f["T"], sim.config.L, sim.config.dim)
        out: dict[str, Any] = {
            f"binned_{k}": v
            for k, v in obs.as_dict().items()
            if k not in ("direction", "state", "cooling_ratio")
        }
        out["state"] = obs.state
        out.update({f"field_{k}": v for k, v in f.items()})
        return out


class ModeSampler(Sampler):
    """Fourier modes rho_k = (1/N) sum_j exp(i k.r_j) from particle positions."""

    name = "modes"

    def measure(self, sim: DSMCSimulation) -> dict[str, Any]:
        c, s = sim.config, sim.state
        km = 2 * math.pi / c.L
        x, y = s.pos[:, 0], s.pos[:, 1]

        def mode(kx: float, ky: float) -> float:
            return float(abs(np.mean(np.exp(1j * (kx * x + ky * y)))))

        out = {
            "rho_2km_0": mode(2 * km, 0),
            "rho_0_2km": mode(0, 2 * km),
            "rho_km_km": mode(km, km),
        }
        # transverse velocity modes: u_y at k_m along x and u_x at k_m along y
        out["uy_km_0"] = float(abs(np.mean(s.vel[:, 1] * np.exp(1j * km * x)))) * 2
        out["ux_0_km"] = float(abs(np.mean(s.vel[:, 0] * np.exp(1j * km * y)))) * 2
        return out


#: Registered samplers by name.
SAMPLERS: dict[str, type[Sampler]] = {
    cls.name: cls for cls in (HCSSampler, FieldSampler, ModeSampler)
}


def make_sampler(name: str, **kwargs: Any) -> Sampler:
    """Construct a registered sampler; unknown names list the registered ones."""
    try:
        cls = SAMPLERS[name]
    except KeyError:
        msg = f"unknown sampler {name!r}; registered: {sorted(SAMPLERS)}"
        raise ValueError(msg) from None
    return cls(**kwargs)
