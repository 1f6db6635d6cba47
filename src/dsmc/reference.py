"""Slow, plain-python references of the numba kernels in :mod:`dsmc.kernels`.

They follow the same random-number sequence, so the tests can compare them with the
kernels result for result.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from dsmc.kernels import POISSON_PIECE
from dsmc.rng import uniform

__all__ = [
    "collide_cells_reference",
    "collide_pair_reference",
    "counting_sort_reference",
    "move_and_index_reference",
    "nearest_partner_reference",
    "plane_moments_reference",
    "poisson_candidates_reference",
    "poisson_reference",
    "rescale_reference",
    "sample_direction_reference",
    "slab_moments_reference",
]


def move_and_index_reference(pos, vel, dt: float, box: float, cells_per_side: int):
    """Vectorised numpy free flight and cell index; returns (pos, cell)."""
    new = np.mod(pos + vel * dt, box)
    new[new >= box] = 0.0
    idx = np.minimum((new * (cells_per_side / box)).astype(np.int64), cells_per_side - 1)
    cell = np.zeros(len(pos), dtype=np.int64)
    for k in range(pos.shape[1]):
        cell = cell * cells_per_side + idx[:, k]
    return new, cell


def counting_sort_reference(cell, n_cells: int, pos, vel, tags=None):
    """Stable argsort by cell; returns (pos, vel, start) or (pos, vel, start, tags)."""
    order = np.argsort(cell, kind="stable")
    start = np.zeros(n_cells + 1, dtype=np.int64)
    start[1:] = np.cumsum(np.bincount(cell, minlength=n_cells))
    if tags is None:
        return pos[order], vel[order], start
    return pos[order], vel[order], start, tags[order]


def nearest_partner_reference(pos, tags, i: int, first: int, nc: int) -> int:
    """Brute-force nearest other particle of the cell, not i's last partner (or -1)."""
    others = [j for j in range(first, first + nc) if j != i and tags[j, 0] != tags[i, 1]]
    if not others:
        return -1
    r2 = [float(np.sum((pos[j] - pos[i]) ** 2)) for j in others]
    return others[int(np.argmin(r2))]  # argmin: the first of equal distances


def sample_direction_reference(g: NDArray[np.float64], rng: NDArray[np.uint64]):
    """Direction of the collision vector, same draws as the kernel."""
    gabs = float(np.linalg.norm(g))
    gh = g / gabs
    if g.size == 2:
        s = 2.0 * uniform(rng) - 1.0
        c = math.sqrt(1 - s * s)
        perp = np.array([-gh[1], gh[0]])
        return c * gh + s * perp
    c = math.sqrt(uniform(rng))
    s = math.sqrt(1 - c * c)
    phi = 2 * math.pi * uniform(rng)
    a = np.array([1.0, 0, 0]) if abs(gh[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(a, gh)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(gh, e1)
    return c * gh + s * (math.cos(phi) * e1 + math.sin(phi) * e2)


def collide_pair_reference(vi, vj, sigma, alpha: float):
    """Eqs. (4.1)-(4.2) on two velocity vectors; returns the new pair."""
    gs = float(np.dot(vi - vj, sigma))
    dv = 0.5 * (1 + alpha) * gs * sigma
    return vi - dv, vj + dv


def poisson_reference(mean: float, rng) -> int:
    """A Poisson number of the given mean, by inversion with one uniform draw."""
    u = uniform(rng)
    p = math.exp(-mean)
    cumulative, k = p, 0
    while u > cumulative and p > 0:
        k += 1
        p *= mean / k
        cumulative += p
    return k


def poisson_candidates_reference(mean: float, rng) -> int:
    """A Poisson number of candidates of the given mean, summed from pieces of at most
    ``POISSON_PIECE`` as the kernel draws it."""
    m = 0
    while mean > 0:
        m += poisson_reference(min(mean, POISSON_PIECE), rng)
        mean -= POISSON_PIECE
    return m


def collide_cells_reference(
    pos,
    vel,
    start,
    gmax,
    remainder,
    rate: float,
    alpha: float,
    rng,
    partner: int = 0,
    tags=None,
    separation=None,
    rounding: int = 1,
):
    """NTC collisions, one candidate at a time in python; modifies the arrays in place.

    ``partner`` 0 draws the second particle uniformly in the cell, 1 takes the nearest
    one that is not the first's last partner (``tags``: id, last partner id), 2 runs
    simplified Bernoulli trials instead of NTC candidates (no rounding, no g_max).
    ``rounding`` 0 rounds the expected number of candidates up with probability equal
    to its fractional part, 1 rounds it down and carries the fraction in ``remainder``,
    2 draws a Poisson number of that mean (in pieces of at most ``POISSON_PIECE``).
    ``separation`` accumulates the summed distance of colliding pairs and their count.
    """
    collisions = 0
    sep = np.zeros(2) if separation is None else separation
    for c in range(len(start) - 1):
        first, nc = int(start[c]), int(start[c + 1] - start[c])
        if nc < 2:
            continue
        if partner == 2:
            collisions += _bernoulli_cell_reference(pos, vel, first, nc, rate, alpha, rng, sep)
            continue
        expected = 0.5 * nc * (nc - 1) * gmax[c] * rate
        if rounding == 1:
            m = int(expected + remainder[c])
            remainder[c] = expected + remainder[c] - m
        elif rounding == 2:
            m = poisson_candidates_reference(expected, rng)
        else:
            m = int(expected + uniform(rng))
        for _ in range(m):
            i = first + int(uniform(rng) * nc)
            if partner == 1:
                j = nearest_partner_reference(pos, tags, i, first, nc)
                if j < 0:
                    continue
            else:
                j = first + int(uniform(rng) * (nc - 1))
                j += j >= i
            g = vel[i] - vel[j]
            gabs = float(np.linalg.norm(g))
            gmax[c] = max(gmax[c], gabs)
            if uniform(rng) * gmax[c] < gabs:
                sigma = sample_direction_reference(g, rng)
                vel[i], vel[j] = collide_pair_reference(vel[i], vel[j], sigma, alpha)
                collisions += 1
                sep[0] += float(np.linalg.norm(pos[j] - pos[i]))
                sep[1] += 1
                if partner == 1:
                    tags[i, 1], tags[j, 1] = tags[j, 0], tags[i, 0]
    return collisions


def _bernoulli_cell_reference(pos, vel, first: int, nc: int, rate: float, alpha: float, rng, sep):
    """SBT in one cell: the particles in a random order (swapped in place), each against
    a uniformly random later one, accepted with probability (nc - 1 - a) rate |g|."""
    collisions = 0
    for a in range(nc - 1):
        later = nc - 1 - a
        i = first + a
        k = i + int(uniform(rng) * (later + 1))  # a random order: Fisher-Yates
        pos[[i, k]], vel[[i, k]] = pos[[k, i]], vel[[k, i]]
        j = i + 1 + int(uniform(rng) * later)
        g = vel[i] - vel[j]
        gabs = float(np.linalg.norm(g))
        if uniform(rng) < later * rate * gabs:
            sigma = sample_direction_reference(g, rng)
            vel[i], vel[j] = collide_pair_reference(vel[i], vel[j], sigma, alpha)
            collisions += 1
            sep[0] += float(np.linalg.norm(pos[j] - pos[i]))
            sep[1] += 1
    return collisions


def rescale_reference(vel, energy_per_particle: float):
    """Zero mean velocity, fixed kinetic energy; returns (vel, log factor)."""
    v = vel - vel.mean(axis=0)
    e = 0.5 * float(np.sum(v * v)) / len(v)
    f = math.sqrt(energy_per_particle / e)
    return v * f, math.log(f)


def slab_moments_reference(pos, vel, box: float, slabs: int):
    """numpy ``bincount`` version of :func:`dsmc.kernels.slab_moments`."""
    _n, d = pos.shape
    out = np.zeros((d, slabs, 1 + 2 * d))
    for a in range(d):
        j = np.minimum((pos[:, a] * (slabs / box)).astype(np.int64), slabs - 1)
        out[a, :, 0] = np.bincount(j, minlength=slabs)
        for k in range(d):
            out[a, :, 1 + k] = np.bincount(j, weights=vel[:, k], minlength=slabs)
            out[a, :, 1 + d + k] = np.bincount(j, weights=vel[:, k] ** 2, minlength=slabs)
    return out


def plane_moments_reference(pos, vel, box: float, a: int, b: int, bins: int):
    """numpy ``bincount`` version of :func:`dsmc.kernels.plane_moments`."""
    idx = np.minimum((pos[:, [a, b]] * (bins / box)).astype(np.int64), bins - 1)
    flat = idx[:, 0] * bins + idx[:, 1]
    weights = (None, vel[:, a], vel[:, b], np.sum(vel**2, axis=1))
    out = [np.bincount(flat, weights=w, minlength=bins * bins) for w in weights]
    return np.stack(out, axis=-1).reshape(bins, bins, 4)
