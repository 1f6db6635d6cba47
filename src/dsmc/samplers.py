"""Samplers: measurements of a running DSMC, recorded on a schedule in tau.

Each sampler returns one record (a dict of floats or arrays) per call; the records are
kept so that they can be checkpointed and turned into an ``xarray.Dataset``.
Samplers are looked up by name in :data:`SAMPLERS`.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from dsmc.core import T0, DSMCSimulation, reference_frequency
from ns_granular.core.names import SAMPLER_NAMES
from ns_granular.core.observables import shear_observables
from ns_granular.core.registry import registry
from ns_granular.core.transport import zeta_star
from ns_granular.core.validate import check_positive

__all__ = [
    "SAMPLERS",
    "FieldSampler",
    "HCSSampler",
    "ModeSampler",
    "PairSampler",
    "Sampler",
    "make_sampler",
    "pair_correlations",
]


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
        theta = t_sim * math.exp(-2 * sim.log_scale)  # underflows to zero in long runs
        nu0 = reference_frequency(T0, d)  # eq. 3.3 at T0, lambda = 1
        zeta0 = float(zeta_star(c.alpha, d)) * nu0
        # theta / T_H with T_H = T0 / (1 + zeta0 t / 2)^2, t = Lambda * (t / Lambda):
        # (theta_sim / T0) (1 / Lambda + zeta0 (t / Lambda) / 2)^2, finite at any Lambda
        inverse_scale = math.exp(-sim.log_scale)
        haff = inverse_scale + 0.5 * zeta0 * sim.physical_time_over_scale
        return {
            "theta": theta,
            "log_theta": math.log(t_sim) - 2 * sim.log_scale,
            "theta_over_TH": t_sim / T0 * haff**2,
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


#: Shifts of the particle list that pair each particle with independent ones, for the
#: reference of the ``dissipation_*`` figures of :func:`pair_correlations`: the ratio
#: of the mean cube to the mean relative speed fluctuates by about 0.5% over n pairs.
FAR_SHIFTS = 15


def pair_correlations(
    pos: np.ndarray,
    vel: np.ndarray,
    box: float,
    cells_per_side: int,
    tags: np.ndarray | None = None,
    bins: int = 8,
) -> dict[str, Any]:
    r"""Velocity correlations of the particles that share a collision cell.

    For a pair (i, j) the correlation is :math:`v_i\cdot v_j/\langle v^2\rangle`, with
    :math:`\langle v^2\rangle` the mean square velocity of all particles (the total
    momentum is zero).  Molecular chaos makes it zero on average for every pair; the
    inelastic collisions of a DSMC make it positive for particles that collided with
    each other or with common partners, and the ``cell`` and ``nearest`` schemes
    draw partners from different pools of such particles.  If the velocities of a
    candidate pair are correlated with coefficient :math:`\rho`, their relative speed
    is that of independent particles at :math:`(1-\rho)` times the temperature, so the
    energy lost per collision, and :math:`d\ln T/d\tau`, fall by the fraction
    :math:`\rho` (to first order).  Exactly, a candidate is accepted with probability
    proportional to :math:`|g|` and then loses energy proportional to :math:`g^2` (the
    direction kernel's mean of :math:`(\hat g\cdot s)^2` is a constant), so the energy
    lost per collision is proportional to :math:`\sum|g|^3/\sum|g|` over the
    candidates.  The ``dissipation_*`` entries compare that ratio with its value over
    ``FAR_SHIFTS`` n pairs of particles far apart in the (cell-sorted) particle
    list: different cells, independent.  They describe the pairs at the moment of
    sampling; a run's cooling bias has the same sign but is smaller, and not in a
    fixed ratio (``studies/dsmc_pair_correlation.py``).

    Parameters
    ----------
    pos, vel
        Positions (mean free paths) and velocities, sorted by cell as after a step.
    box, cells_per_side
        The periodic box side (mean free paths) and the cells along each axis.
    tags
        (id, last partner id) per particle (``nearest`` runs); with them the nearest
        partner excludes the last one, as the ``nearest`` scheme's draw does.
    bins
        Bins of the pair distance over ``[0, sqrt(d)]`` cell lengths.

    Returns
    -------
    dict
        ``rho_cell``: mean correlation over all pairs of a cell (the ``cell`` scheme's
        candidates); ``rho_nearest``: over the pairs (i, nearest other particle of i's
        cell, the last partner excluded when ``tags`` are given; the ``nearest``
        scheme's candidates); ``dissipation_cell`` and ``dissipation_nearest``: the
        relative change of the energy lost per collision that the correlations of
        those candidates cause (negative: less cooling); ``pair_count`` and
        ``rho_by_distance``: the number of same-cell pairs per distance bin and their
        mean correlation (NaN where empty).
    """
    n, d = pos.shape
    cell_length = box / cells_per_side
    # the cell index as the move kernel computes it
    idx = np.minimum((pos * (cells_per_side / box)).astype(np.int64), cells_per_side - 1)
    flat = np.zeros(n, dtype=np.int64)
    for k in range(d):
        flat = flat * cells_per_side + idx[:, k]
    if np.any(np.diff(flat) < 0):
        msg = "pair_correlations needs particles sorted by cell (the state after a step)"
        raise ValueError(msg)
    v2 = float(np.mean(np.sum(vel * vel, axis=1)))
    occupancy = int(np.bincount(flat).max())
    edges = np.linspace(0.0, math.sqrt(d), bins + 1)
    count = np.zeros(bins)
    dot_sum = np.zeros(bins)
    g1_cell = g3_cell = 0.0
    best_r2 = np.full(n, np.inf)
    best_dot = np.zeros(n)
    best_g = np.zeros(n)
    ids = None if tags is None or tags.shape[0] != n else tags
    for k in range(1, occupancy):  # pairs (i, i + k) of one cell, each once
        i = np.flatnonzero(flat[k:] == flat[:-k])
        if i.size == 0:
            break
        j = i + k
        r2 = np.sum((pos[j] - pos[i]) ** 2, axis=1)
        dot = np.sum(vel[i] * vel[j], axis=1)
        g = np.sqrt(np.sum((vel[i] - vel[j]) ** 2, axis=1))
        g1_cell += float(g.sum())
        g3_cell += float(np.sum(g**3))
        b = np.minimum(np.searchsorted(edges, np.sqrt(r2) / cell_length) - 1, bins - 1)
        count += np.bincount(b, minlength=bins)
        dot_sum += np.bincount(b, weights=dot, minlength=bins)
        for a, o in ((i, j), (j, i)):  # a's nearest so far, o the other of the pair
            closer = r2 < best_r2[a]
            if ids is not None:
                closer &= ids[o, 0] != ids[a, 1]
            best_r2[a[closer]] = r2[closer]
            best_dot[a[closer]] = dot[closer]
            best_g[a[closer]] = g[closer]
    has = np.isfinite(best_r2)
    far1 = far3 = 0.0
    for shift in range(1, FAR_SHIFTS + 1):  # (i, i + shift n / (S + 1)): independent
        far = np.sqrt(np.sum((vel - np.roll(vel, shift * n // (FAR_SHIFTS + 1), axis=0)) ** 2, 1))
        far1 += float(far.sum())
        far3 += float(np.sum(far**3))
    far_ratio = far3 / far1
    near_ratio = float(np.sum(best_g[has] ** 3) / best_g[has].sum()) if has.any() else math.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        by_distance = dot_sum / (count * v2)
    return {
        "rho_cell": float(dot_sum.sum() / (count.sum() * v2)) if count.sum() else math.nan,
        "rho_nearest": float(best_dot[has].mean() / v2) if has.any() else math.nan,
        "dissipation_cell": g3_cell / g1_cell / far_ratio - 1 if g1_cell else math.nan,
        "dissipation_nearest": near_ratio / far_ratio - 1,
        "pair_count": count,
        "rho_by_distance": by_distance,
    }


class PairSampler(Sampler):
    """Velocity correlations of particles sharing a cell (:func:`pair_correlations`).

    A pass over all same-cell pairs costs several steps, so it samples only every
    ``every`` collisions per particle, whatever the runner's schedule (the records
    carry the schedule through a checkpoint).
    """

    name = "pairs"

    def __init__(self, bins: int = 8, every: float = 5.0) -> None:
        super().__init__()
        self.bins = int(bins)
        self.every = float(every)
        check_positive(self.every, "every")

    def sample(self, sim: DSMCSimulation) -> None:
        if self.records and sim.tau < self.records[-1]["tau"] + self.every:
            return
        super().sample(sim)

    def measure(self, sim: DSMCSimulation) -> dict[str, Any]:
        c, s = sim.config, sim.state
        return pair_correlations(s.pos, s.vel, c.L, c.cells_per_side, s.tags, bins=self.bins)


#: Registered samplers by name.
SAMPLERS: dict[str, type[Sampler]] = registry(
    "sampler",
    SAMPLER_NAMES,
    {cls.name: cls for cls in (HCSSampler, FieldSampler, ModeSampler, PairSampler)},
)


def make_sampler(name: str, **kwargs: Any) -> Sampler:
    """Construct a registered sampler; unknown names list the registered ones."""
    try:
        cls = SAMPLERS[name]
    except KeyError:
        msg = f"unknown sampler {name!r}; registered: {sorted(SAMPLERS)}"
        raise ValueError(msg) from None
    return cls(**kwargs)
