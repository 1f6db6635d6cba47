r"""numba kernels of the DSMC step: move, cell index, counting sort, NTC collisions, rescale.

Units: lengths in mean free paths :math:`\lambda`, mass one, velocities in the
simulation's (rescaled) units.  The number density of simulated particles and the
total cross section :math:`S_d` satisfy :math:`\sqrt 2 n S_d = 1`, so a pair in a cell
of volume :math:`V_c` collides at rate :math:`S_d|g|/V_c`.

Each kernel has a plain-python reference in :mod:`dsmc.reference` that the tests
compare it against.  The ``*_parallel`` kernels and :func:`collide_blocks` run the
same work on numba's threads: the tests hold the parallel move and sort to the serial
kernels bit for bit, and each collision block to the reference.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba import prange
from numpy.typing import NDArray

from dsmc.rng import RNGWords, draw, load, store

__all__ = [
    "PARTNER_CELL",
    "PARTNER_NEAREST",
    "PARTNER_SBT",
    "ROUND_CARRY",
    "ROUND_POISSON",
    "ROUND_RANDOM",
    "apply_rescale",
    "candidate_count",
    "collide_blocks",
    "collide_cells",
    "collide_pair",
    "counting_sort",
    "move_and_index",
    "move_and_index_parallel",
    "nearest_partner",
    "plane_moments",
    "poisson",
    "rescale",
    "rescale_factors",
    "sample_direction",
    "scatter_by_cell",
    "scatter_by_cell_parallel",
    "slab_moments",
    "speed_moments",
    "uniform_partner",
    "velocity_sums",
]


@nb.njit(inline="always", cache=True)
def _wrap(x: float, box: float) -> float:
    """``x`` folded into the periodic interval [0, box)."""
    if x >= box or x < 0.0:
        x -= box * math.floor(x / box)
        if x >= box:  # round-off at the upper edge
            x = 0.0
    return x


@nb.njit(cache=True)
def move_and_index(
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    dt: float,
    box: float,
    cells_per_side: int,
    cell: NDArray[np.int64],
    mean: NDArray[np.float64],
    factor: float,
    counts: NDArray[np.int64],
) -> None:
    """Apply a pending rescale, fly freely over ``dt`` (periodic), index and count cells.

    The velocities first become ``(v - mean) * factor`` (the rescale of the previous
    step, see :func:`rescale_factors`; pass zeros and one for none), in the same pass.
    Cells are numbered row-major over the d axes (x slowest); ``counts[c + 1]``
    receives the occupancy of cell c, ready for :func:`scatter_by_cell`.
    """
    counts[:] = 0
    _move_range(pos, vel, 0, pos.shape[0], dt, box, cells_per_side, cell, mean, factor, counts)


@nb.njit(parallel=True, cache=True)
def move_and_index_parallel(
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    dt: float,
    box: float,
    cells_per_side: int,
    cell: NDArray[np.int64],
    mean: NDArray[np.float64],
    factor: float,
    chunk_counts: NDArray[np.int64],
) -> None:
    """:func:`move_and_index` on numba's threads, in ``B = len(chunk_counts)`` chunks of
    consecutive particles; ``chunk_counts[b, c + 1]`` receives chunk b's occupancy of
    cell c, ready for :func:`scatter_by_cell_parallel`.  Positions, velocities and
    cells are the serial kernel's, bit for bit, for any B."""
    n = pos.shape[0]
    chunks = chunk_counts.shape[0]
    for b in prange(chunks):
        counts = chunk_counts[b]
        counts[:] = 0
        lo, hi = b * n // chunks, (b + 1) * n // chunks
        _move_range(pos, vel, lo, hi, dt, box, cells_per_side, cell, mean, factor, counts)


@nb.njit(cache=True)
def _move_range(
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    lo: int,
    hi: int,
    dt: float,
    box: float,
    cells_per_side: int,
    cell: NDArray[np.int64],
    mean: NDArray[np.float64],
    factor: float,
    counts: NDArray[np.int64],
) -> None:
    """The move of particles [lo, hi), adding to ``counts`` (see :func:`move_and_index`).

    The axes are written out (d is 2 or 3) rather than looped over, so that numba
    keeps the particle in registers.
    """
    d = pos.shape[1]
    scale = cells_per_side / box
    top = cells_per_side - 1
    mx, my = mean[0], mean[1]
    mz = mean[2] if d == 3 else 0.0
    for k in range(lo, hi):
        i = np.uint64(k)  # unsigned: no negative-index checks (see _scatter_range)
        vx = (vel[i, 0] - mx) * factor
        vy = (vel[i, 1] - my) * factor
        vel[i, 0] = vx
        vel[i, 1] = vy
        x = _wrap(pos[i, 0] + vx * dt, box)
        y = _wrap(pos[i, 1] + vy * dt, box)
        pos[i, 0] = x
        pos[i, 1] = y
        c = min(int(x * scale), top) * cells_per_side + min(int(y * scale), top)
        if d == 3:
            vz = (vel[i, 2] - mz) * factor
            vel[i, 2] = vz
            z = _wrap(pos[i, 2] + vz * dt, box)
            pos[i, 2] = z
            c = c * cells_per_side + min(int(z * scale), top)
        cell[i] = c
        counts[np.uint64(c + 1)] += 1


@nb.njit(cache=True)
def counting_sort(
    cell: NDArray[np.int64],
    n_cells: int,
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    pos_out: NDArray[np.float64],
    vel_out: NDArray[np.float64],
    start: NDArray[np.int64],
    tags: NDArray[np.int64],
    tags_out: NDArray[np.int64],
) -> None:
    """Stable counting sort of the particles by cell into the ``*_out`` arrays.

    ``start`` (length ``n_cells + 1``) receives the first index of each cell; the
    sorted cell indices are implied by it and not written.  ``tags`` (N, 2): particle
    id and last collision partner, moved along; pass (0, 2) arrays when unused.
    """
    start[:] = 0
    for i in range(cell.shape[0]):
        start[cell[i] + 1] += 1
    scatter_by_cell(cell, pos, vel, pos_out, vel_out, start, tags, tags_out)


@nb.njit(cache=True)
def scatter_by_cell(
    cell: NDArray[np.int64],
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    pos_out: NDArray[np.float64],
    vel_out: NDArray[np.float64],
    start: NDArray[np.int64],
    tags: NDArray[np.int64],
    tags_out: NDArray[np.int64],
) -> None:
    """Second half of :func:`counting_sort`: ``start[c + 1]`` holds the count of cell c
    on entry (from :func:`move_and_index`) and the first index of cell c + 1 on exit.

    ``tags`` (particle id, last partner id) move with the particles when not empty."""
    n_cells = start.shape[0] - 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    _scatter_range(cell, pos, vel, pos_out, vel_out, fill, 0, pos.shape[0], tags, tags_out)


@nb.njit(parallel=True, cache=True)
def scatter_by_cell_parallel(
    cell: NDArray[np.int64],
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    pos_out: NDArray[np.float64],
    vel_out: NDArray[np.float64],
    chunk_counts: NDArray[np.int64],
    start: NDArray[np.int64],
    tags: NDArray[np.int64],
    tags_out: NDArray[np.int64],
) -> None:
    """:func:`scatter_by_cell` on numba's threads, from the chunk counts of
    :func:`move_and_index_parallel` (overwritten); ``start`` receives the cell offsets.

    Chunk b's particles of cell c go after those of chunks < b, so the order is the
    serial stable sort's, bit for bit, for any number of chunks."""
    n = pos.shape[0]
    chunks = chunk_counts.shape[0]
    n_cells = start.shape[0] - 1
    start[0] = 0
    for c in range(n_cells):
        first = start[c]
        for b in range(chunks):
            k = chunk_counts[b, c + 1]
            chunk_counts[b, c + 1] = first
            first += k
        start[c + 1] = first
    for b in prange(chunks):
        lo, hi = b * n // chunks, (b + 1) * n // chunks
        fill = chunk_counts[b, 1:]
        _scatter_range(cell, pos, vel, pos_out, vel_out, fill, lo, hi, tags, tags_out)


@nb.njit(cache=True)
def _scatter_range(
    cell: NDArray[np.int64],
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    pos_out: NDArray[np.float64],
    vel_out: NDArray[np.float64],
    fill: NDArray[np.int64],
    lo: int,
    hi: int,
    tags: NDArray[np.int64],
    tags_out: NDArray[np.int64],
) -> None:
    """Particles [lo, hi) to ``fill[cell]``, advancing ``fill`` (see
    :func:`scatter_by_cell`).

    The arrays are read as flat views with unsigned indices: numba then drops its
    check for negative indices and the row arithmetic of 2D indexing (the scatter took
    6.3 and 8.9 ns a particle at N = 2e5 and 1e6 after, 6.8 and 10.8 before,
    ``benchmarks/dsmc_speed.py``); the copy is the same.  So they must be C-contiguous
    (a flat view of any other array would be a copy, and the writes would be lost).
    """
    contiguous = (
        pos.flags.c_contiguous and vel.flags.c_contiguous and pos_out.flags.c_contiguous
        and vel_out.flags.c_contiguous and tags.flags.c_contiguous
        and tags_out.flags.c_contiguous
    )  # fmt: skip
    if not contiguous:
        raise ValueError("the scatter needs C-contiguous particle arrays")
    with_tags = tags.shape[0] > 0
    # copies specialised for the common cases, free of the other cases' branches
    if pos.shape[1] == 2 and not with_tags:
        _scatter_flat(cell, pos, vel, pos_out, vel_out, fill, lo, hi, tags, tags_out, 2, False)
    else:
        _scatter_flat(
            cell, pos, vel, pos_out, vel_out, fill, lo, hi, tags, tags_out, pos.shape[1],
            with_tags,
        )  # fmt: skip


@nb.njit(inline="always", cache=True)
def _scatter_flat(
    cell: NDArray[np.int64],
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    pos_out: NDArray[np.float64],
    vel_out: NDArray[np.float64],
    fill: NDArray[np.int64],
    lo: int,
    hi: int,
    tags: NDArray[np.int64],
    tags_out: NDArray[np.int64],
    dim: int,
    with_tags: bool,
) -> None:
    """The loop of :func:`_scatter_range`, inlined into it once per specialisation."""
    d = np.uint64(dim)
    one, two = np.uint64(1), np.uint64(2)
    p, v, p_out, v_out = pos.ravel(), vel.ravel(), pos_out.ravel(), vel_out.ravel()
    t, t_out = tags.ravel(), tags_out.ravel()
    for i in range(lo, hi):
        c = np.uint64(cell[i])
        j = np.uint64(fill[c])
        fill[c] = j + one
        src, dst = d * np.uint64(i), d * j
        p_out[dst] = p[src]
        p_out[dst + one] = p[src + one]
        v_out[dst] = v[src]
        v_out[dst + one] = v[src + one]
        if dim == 3:
            p_out[dst + two] = p[src + two]
            v_out[dst + two] = v[src + two]
        if with_tags:
            src, dst = two * np.uint64(i), two * j
            t_out[dst] = t[src]
            t_out[dst + one] = t[src + one]


@nb.njit(inline="always", cache=True)
def sample_direction(
    gx: float, gy: float, gz: float, gabs: float, dim: int, rng: RNGWords
) -> tuple[float, float, float, RNGWords]:
    r"""Unit vector :math:`\hat\sigma` with density :math:`\propto \Theta(\hat g\cdot\hat\sigma)
    (\hat g\cdot\hat\sigma)` (hard disks: :math:`\sin\theta` uniform on [-1, 1];
    hard spheres: :math:`\cos^2\theta` uniform on [0, 1], azimuth uniform).

    ``g = (gx, gy, gz)`` is the relative velocity (``gz`` unused for ``dim`` 2) and
    ``gabs`` its length; ``rng`` the generator's words (:func:`dsmc.rng.draw`).
    Returns the components (the third is zero in 2D) and the advanced generator;
    scalars, not arrays, so that the collision loop keeps them in registers.
    """
    if dim == 2:
        gx, gy = gx / gabs, gy / gabs
        u, rng = draw(rng)
        s = 2.0 * u - 1.0
        c = math.sqrt(1.0 - s * s)
        return c * gx - s * gy, c * gy + s * gx, 0.0, rng
    gx, gy, gz = gx / gabs, gy / gabs, gz / gabs
    u, rng = draw(rng)
    c = math.sqrt(u)
    s = math.sqrt(1.0 - c * c)
    u, rng = draw(rng)
    phi = 2.0 * math.pi * u
    # orthonormal basis (e1, e2) perpendicular to g
    if abs(gx) < 0.9:
        ax, ay, az = 1.0, 0.0, 0.0
    else:
        ax, ay, az = 0.0, 1.0, 0.0
    e1x = ay * gz - az * gy
    e1y = az * gx - ax * gz
    e1z = ax * gy - ay * gx
    norm = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    e1x, e1y, e1z = e1x / norm, e1y / norm, e1z / norm
    e2x = gy * e1z - gz * e1y
    e2y = gz * e1x - gx * e1z
    e2z = gx * e1y - gy * e1x
    cp, sp = math.cos(phi), math.sin(phi)
    return (
        c * gx + s * (cp * e1x + sp * e2x),
        c * gy + s * (cp * e1y + sp * e2y),
        c * gz + s * (cp * e1z + sp * e2z),
        rng,
    )


@nb.njit(inline="always", cache=True)
def collide_pair(
    vel: NDArray[np.float64],
    i: int | np.uint64,
    j: int | np.uint64,
    sx: float,
    sy: float,
    sz: float,
    alpha: float,
) -> None:
    r"""Inelastic collision rule, eqs. (4.1)-(4.2), with :math:`\hat\sigma` from j to i.

    .. math::
        v_i' = v_i - \tfrac{1+\alpha}{2}(\hat\sigma\cdot g)\hat\sigma, \qquad
        v_j' = v_j + \tfrac{1+\alpha}{2}(\hat\sigma\cdot g)\hat\sigma, \qquad g = v_i - v_j .

    ``(sx, sy, sz)`` is :math:`\hat\sigma` (``sz`` unused in 2D).
    """
    d = vel.shape[1]
    gs = (vel[i, 0] - vel[j, 0]) * sx + (vel[i, 1] - vel[j, 1]) * sy
    if d == 3:
        gs += (vel[i, 2] - vel[j, 2]) * sz
    f = 0.5 * (1.0 + alpha) * gs
    vel[i, 0] -= f * sx
    vel[j, 0] += f * sx
    vel[i, 1] -= f * sy
    vel[j, 1] += f * sy
    if d == 3:
        vel[i, 2] -= f * sz
        vel[j, 2] += f * sz


#: Partner selection of :func:`collide_cells`: uniformly random in the cell (Bird's NTC).
PARTNER_CELL = 0
#: Partner selection: the nearest particle in the cell, no immediate repeat (Bird 2007).
PARTNER_NEAREST = 1
#: Partner selection: simplified Bernoulli trials (Stefanov 2011), each particle of the
#: cell against one random later particle, with no majorant and no candidate count.
PARTNER_SBT = 2
#: Rounding of a cell's expected number of candidates: at random every step, up with
#: probability equal to the fractional part (SPARTA's ``collide_modify remain no``).
ROUND_RANDOM = 0
#: Rounding: down, the fractional part carried to the cell's next step (Bird's NTC).
ROUND_CARRY = 1
#: Rounding: a Poisson number with the expected number as its mean, every step (the
#: candidates of a cell then arrive as in continuous time, a Poisson stream).
ROUND_POISSON = 2
#: Largest mean drawn in one piece by the Poisson rounding (larger ones are summed from
#: pieces, as Poisson numbers add), so that exp(-mean) stays far from underflow.
POISSON_PIECE = 200.0


@nb.njit(cache=True)
def collide_cells(
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    start: NDArray[np.int64],
    gmax: NDArray[np.float64],
    remainder: NDArray[np.float64],
    rate: float,
    alpha: float,
    rng: NDArray[np.uint64],
    sums: NDArray[np.float64],
    partner: int,
    tags: NDArray[np.int64],
    separation: NDArray[np.float64],
    measure: bool = True,
    rounding: int = ROUND_CARRY,
) -> int:
    r"""Bird's no-time-counter collisions in every cell; returns the number of collisions.

    A cell with :math:`N_c` particles draws :math:`\tfrac12 N_c(N_c-1)\,g_{max}\,
    \text{rate}` candidate pairs (``rate`` = :math:`S_d\,\Delta t / V_c`), rounded as
    ``rounding`` says: :data:`ROUND_RANDOM` rounds up with probability equal to the
    fractional part (one draw per cell), :data:`ROUND_CARRY` rounds down and carries
    the fractional part to the cell's next step in ``remainder`` (unused otherwise),
    :data:`ROUND_POISSON` draws a Poisson number of that mean.  A
    candidate collides with probability :math:`|g|/g_{max}`.  ``gmax`` only grows when
    a larger relative speed is seen, so the acceptance probability never exceeds one
    for the pair that raised it.

    ``sums`` (length d + 1) receives the velocity sum and the sum of squared speeds
    after the collisions, accumulated cell by cell while the cell is in cache, for
    :func:`rescale`.

    ``partner`` chooses the second particle of a candidate pair: :data:`PARTNER_CELL`
    (uniform in the cell) or :data:`PARTNER_NEAREST` (the nearest other particle of the
    cell, except the first one's last collision partner; ``tags`` holds (id, last
    partner id) per particle and is updated).  ``separation`` accumulates the sum of
    the distances of colliding pairs and their number (the mean collision separation)
    when ``measure`` is true (the caller samples it every few steps: reading the
    positions is a pass out of cache).

    The cells' loop is inlined, and the sums, relative velocity, direction and
    generator words are scalars (d written out) that numba keeps in registers; the
    common case (``cell`` partners, no MCS sample) runs a copy compiled with those
    choices as constants, free of the branches of the others.
    """
    if partner == PARTNER_CELL and not measure:
        return _collide_all(
            pos, vel, start, gmax, remainder, rate, alpha, rng, sums, PARTNER_CELL, tags,
            separation, False, rounding,
        )  # fmt: skip
    return _collide_all(
        pos, vel, start, gmax, remainder, rate, alpha, rng, sums, partner, tags, separation,
        measure, rounding,
    )  # fmt: skip


@nb.njit(parallel=True, cache=True)
def collide_blocks(
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    start: NDArray[np.int64],
    gmax: NDArray[np.float64],
    remainder: NDArray[np.float64],
    rate: float,
    alpha: float,
    rngs: NDArray[np.uint64],
    sums: NDArray[np.float64],
    partner: int,
    tags: NDArray[np.int64],
    separation: NDArray[np.float64],
    measure: bool,
    rounding: int = ROUND_CARRY,
) -> int:
    """:func:`collide_cells` on numba's threads, in ``K = len(rngs)`` blocks of
    consecutive cells, block k with its own generator ``rngs[k]``.

    ``sums`` (K, d + 1) and ``separation`` (K, 2) receive each block's sums; the caller
    adds them in block order.  Cells are independent within a step, so the result
    depends on K but not on the number of threads.
    """
    blocks = rngs.shape[0]
    n_cells = start.shape[0] - 1
    counts = np.zeros(blocks, dtype=np.int64)
    for k in prange(blocks):
        lo, hi = k * n_cells // blocks, (k + 1) * n_cells // blocks
        counts[k] = collide_cells(
            pos, vel, start[lo : hi + 1], gmax[lo:hi], remainder[lo:hi], rate, alpha, rngs[k],
            sums[k], partner, tags, separation[k], measure, rounding,
        )  # fmt: skip
    return int(counts.sum())


@nb.njit(inline="always", cache=True)
def _collide_all(
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    start: NDArray[np.int64],
    gmax: NDArray[np.float64],
    remainder: NDArray[np.float64],
    rate: float,
    alpha: float,
    rng: NDArray[np.uint64],
    sums: NDArray[np.float64],
    partner: int,
    tags: NDArray[np.int64],
    separation: NDArray[np.float64],
    measure: bool,
    rounding: int,
) -> int:
    """The body of :func:`collide_cells`, inlined into it once per specialisation."""
    n_cells = start.shape[0] - 1
    d = vel.shape[1]
    collisions = 0
    sx = sy = sz = s2 = 0.0
    words = load(rng)
    for c in range(n_cells):
        first = start[c]
        nc = start[c + 1] - first
        if nc >= 2:
            k, words = _collide_cell(
                pos, vel, first, nc, c, gmax, remainder, rate, alpha, words, partner, tags,
                separation, measure, rounding,
            )  # fmt: skip
            collisions += k
        for i in range(first, first + nc):
            q = np.uint64(i)  # unsigned: no negative-index check (see _scatter_range)
            x, y = vel[q, 0], vel[q, 1]
            sx += x
            sy += y
            if d == 3:
                z = vel[q, 2]
                sz += z
                s2 += x * x + y * y + z * z
            else:
                s2 += x * x + y * y
    sums[0], sums[1] = sx, sy
    if d == 3:
        sums[2] = sz
    sums[d] = s2
    store(rng, words)
    return collisions


@nb.njit(inline="always", cache=True)
def candidate_count(
    expected: float, c: int, remainder: NDArray[np.float64], rounding: int, rng: RNGWords
) -> tuple[int, RNGWords]:
    """Whole number of NTC candidates of cell ``c`` from its ``expected`` (fractional)
    number, rounded as ``rounding`` says (see :func:`collide_cells`); returns it and the
    advanced generator (one draw for :data:`ROUND_RANDOM` and for each piece of
    :data:`ROUND_POISSON`, none for :data:`ROUND_CARRY`, which updates
    ``remainder[c]``)."""
    if rounding == ROUND_CARRY:
        expected += remainder[c]
        m = int(expected)
        remainder[c] = expected - m
        return m, rng
    if rounding == ROUND_POISSON:
        m = 0
        while expected > 0.0:
            piece = min(expected, POISSON_PIECE)
            k, rng = poisson(piece, rng)
            m += k
            expected -= piece
        return m, rng
    u, rng = draw(rng)
    return int(expected + u), rng


@nb.njit(inline="always", cache=True)
def poisson(mean: float, rng: RNGWords) -> tuple[int, RNGWords]:
    """A Poisson number of the given ``mean`` (at most :data:`POISSON_PIECE`) by
    inversion of its distribution with one draw; returns it and the advanced
    generator."""
    u, rng = draw(rng)
    p = math.exp(-mean)
    cumulative = p
    k = 0
    # p > 0: ends the search where round-off leaves the sum just below a u near one
    while u > cumulative and p > 0.0:
        k += 1
        p *= mean / k
        cumulative += p
    return k, rng


@nb.njit(inline="always", cache=True)
def uniform_partner(i: int, first: int, nc: int, rng: RNGWords) -> tuple[int, RNGWords]:
    """A uniformly random particle of cell [first, first + nc) other than ``i`` (one
    draw); returns it and the advanced generator."""
    u, rng = draw(rng)
    j = first + int(u * (nc - 1))
    if j >= i:
        j += 1
    return j, rng


@nb.njit(cache=True)
def nearest_partner(
    pos: NDArray[np.float64], tags: NDArray[np.int64], i: int, first: int, nc: int
) -> int:
    """Index of the particle of cell [first, first + nc) nearest to ``i``, excluding ``i``
    and its last collision partner (``tags[:, 1]``); -1 if there is none.

    Cells tile the periodic box, so distances inside a cell need no wrapping.  Ties go
    to the lower index.
    """
    d = pos.shape[1]
    best = -1
    best_r2 = math.inf
    last = tags[i, 1]
    for j in range(first, first + nc):
        if j == i or tags[j, 0] == last:
            continue
        r2 = 0.0
        for k in range(d):
            dx = pos[j, k] - pos[i, k]
            r2 += dx * dx
        if r2 < best_r2:
            best_r2 = r2
            best = j
    return best


@nb.njit(inline="always", cache=True)
def _collide_cell(
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    first: int,
    nc: int,
    c: int,
    gmax: NDArray[np.float64],
    remainder: NDArray[np.float64],
    rate: float,
    alpha: float,
    rng: RNGWords,
    partner: int,
    tags: NDArray[np.int64],
    separation: NDArray[np.float64],
    measure: bool,
    rounding: int,
) -> tuple[int, RNGWords]:
    """NTC collisions of one cell (see :func:`collide_cells`); returns their number and
    the advanced generator."""
    if partner == PARTNER_SBT:
        return _bernoulli_cell(pos, vel, first, nc, rate, alpha, rng, separation, measure)
    d = vel.shape[1]
    collisions = 0
    m, rng = candidate_count(0.5 * nc * (nc - 1) * gmax[c] * rate, c, remainder, rounding, rng)
    g_max = gmax[c]
    for _ in range(m):
        u, rng = draw(rng)
        i = first + int(u * nc)
        if partner == PARTNER_NEAREST:
            j = nearest_partner(pos, tags, i, first, nc)
            if j < 0:
                continue
        else:
            j, rng = uniform_partner(i, first, nc, rng)
        ui, uj = np.uint64(i), np.uint64(j)  # unsigned: no negative-index checks
        gx, gy, gz, gabs = _relative_velocity(vel, ui, uj, d)
        if gabs > g_max:
            g_max = gabs
        u, rng = draw(rng)
        if u * g_max < gabs:
            ux, uy, uz, rng = sample_direction(gx, gy, gz, gabs, d, rng)
            collide_pair(vel, ui, uj, ux, uy, uz, alpha)
            collisions += 1
            if measure:
                _record_separation(pos, i, j, separation)
            if partner == PARTNER_NEAREST:
                tags[i, 1] = tags[j, 0]
                tags[j, 1] = tags[i, 0]
    gmax[c] = g_max
    return collisions, rng


@nb.njit(inline="always", cache=True)
def _swap_rows(pos: NDArray[np.float64], vel: NDArray[np.float64], i: int, j: int) -> None:
    """Exchange particles i and j (positions and velocities)."""
    if i != j:
        for k in range(pos.shape[1]):
            pos[i, k], pos[j, k] = pos[j, k], pos[i, k]
            vel[i, k], vel[j, k] = vel[j, k], vel[i, k]


@nb.njit(inline="always", cache=True)
def _relative_velocity(
    vel: NDArray[np.float64], ui: np.uint64, uj: np.uint64, d: int
) -> tuple[float, float, float, float]:
    """The relative velocity of a pair (z zero in 2D) and its magnitude."""
    gx = vel[ui, 0] - vel[uj, 0]
    gy = vel[ui, 1] - vel[uj, 1]
    gz = vel[ui, 2] - vel[uj, 2] if d == 3 else 0.0
    return gx, gy, gz, math.sqrt(gx * gx + gy * gy + gz * gz if d == 3 else gx * gx + gy * gy)


@nb.njit(inline="always", cache=True)
def _record_separation(
    pos: NDArray[np.float64], i: int, j: int, separation: NDArray[np.float64]
) -> None:
    """Add the distance of a colliding pair and one pair to ``separation``."""
    r2 = 0.0
    for k in range(pos.shape[1]):
        dx = pos[j, k] - pos[i, k]
        r2 += dx * dx
    separation[0] += math.sqrt(r2)
    separation[1] += 1.0


@nb.njit(inline="always", cache=True)
def _bernoulli_cell(
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    first: int,
    nc: int,
    rate: float,
    alpha: float,
    rng: RNGWords,
    separation: NDArray[np.float64],
    measure: bool,
) -> tuple[int, RNGWords]:
    r"""Simplified Bernoulli trials in one cell (Stefanov 2011); returns the collisions
    and the advanced generator.

    The cell's particles are taken in a random order (a Fisher-Yates shuffle in place,
    one draw each): particle :math:`a` is paired with one of the :math:`k = N_c - 1 - a`
    particles after it, uniformly, and the pair collides with probability
    :math:`k\,|g|\,\mathrm{rate}`.  Every pair's collision probability is
    :math:`|g|\,\mathrm{rate}`, as in NTC, but each particle is tried once a step, so no
    pair is tried twice in a step.  The random order matters: the sorted list holds a
    cell's particles in the order of the cells they came from, which correlates the
    order with the velocities, and trials in that order cool the HCS 0.5% fast at dt
    0.15 (the validation record).  Since :math:`(N_c - 1)\,\mathrm{rate}\,\langle|g|\rangle` is
    the time step in mean free times, the probability exceeds one (and is then one) only
    for :math:`|g|` above :math:`\langle|g|\rangle/\Delta t`: ten mean relative speeds
    at dt 0.1, about three at the warning threshold 0.3.
    """
    d = vel.shape[1]
    collisions = 0
    for a in range(nc - 1):
        later = nc - 1 - a
        i = first + a
        # a random order: particle i is drawn from those not yet tried (Fisher-Yates)
        u, rng = draw(rng)
        _swap_rows(pos, vel, i, i + int(u * (later + 1)))
        u, rng = draw(rng)
        j = i + 1 + int(u * later)
        ui, uj = np.uint64(i), np.uint64(j)  # unsigned: no negative-index checks
        gx, gy, gz, gabs = _relative_velocity(vel, ui, uj, d)
        u, rng = draw(rng)
        if u < later * rate * gabs:
            ux, uy, uz, rng = sample_direction(gx, gy, gz, gabs, d, rng)
            collide_pair(vel, ui, uj, ux, uy, uz, alpha)
            collisions += 1
            if measure:
                _record_separation(pos, i, j, separation)
    return collisions, rng


@nb.njit(cache=True)
def speed_moments(
    vel: NDArray[np.float64], mean: NDArray[np.float64], factor: float
) -> tuple[float, float]:
    """Mean of |c|^2 and of |c|^4 over the particles, ``c = (v - mean) * factor``, in one
    pass (the HCS sampler).

    ``mean`` and ``factor`` are a rescale not yet applied (zeros and one for none);
    ``c`` is computed with the arithmetic of :func:`apply_rescale`, so the moments are
    those of the rescaled velocities bit for bit, without writing them.
    """
    n, d = vel.shape
    mx, my = mean[0], mean[1]
    mz = mean[2] if d == 3 else 0.0
    m2 = 0.0
    m4 = 0.0
    for i in range(n):
        x = (vel[i, 0] - mx) * factor
        y = (vel[i, 1] - my) * factor
        if d == 3:
            z = (vel[i, 2] - mz) * factor
            c2 = x * x + y * y + z * z
        else:
            c2 = x * x + y * y
        m2 += c2
        m4 += c2 * c2
    return m2 / n, m4 / n


@nb.njit(cache=True)
def slab_moments(
    pos: NDArray[np.float64], vel: NDArray[np.float64], box: float, out: NDArray[np.float64]
) -> None:
    """Velocity moments of the particles summed in slabs across every axis, one pass.

    ``out`` has shape (d, slabs, 1 + 2d).  ``out[a, j]`` holds, for the particles whose
    coordinate ``a`` lies in slab ``j`` of width ``box / slabs``: their number, the sums
    of each velocity component ``v_k`` (entries 1..d) and of ``v_k^2`` (entries
    d+1..2d).  These give the slab profiles of n, u and the diagonal of the kinetic
    temperature tensor across each axis.
    """
    n, d = pos.shape
    slabs = out.shape[1]
    scale = slabs / box
    out[:] = 0.0
    for i in range(n):
        for a in range(d):
            j = int(pos[i, a] * scale)
            if j >= slabs:
                j = slabs - 1
            out[a, j, 0] += 1.0
            for k in range(d):
                v = vel[i, k]
                out[a, j, 1 + k] += v
                out[a, j, 1 + d + k] += v * v


@nb.njit(cache=True)
def plane_moments(
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    box: float,
    a: int,
    b: int,
    out: NDArray[np.float64],
) -> None:
    """Moments of the particles binned on a square grid in the plane of axes ``a``, ``b``.

    ``out`` has shape (bins, bins, 4); ``out[i, j]`` holds, for the particles in bin
    (i along ``a``, j along ``b``; averaged over any third axis): their number and
    the sums of ``v_a``, ``v_b`` and ``|v|^2``.  The state label is taken from these.
    """
    n, d = pos.shape
    bins = out.shape[0]
    scale = bins / box
    out[:] = 0.0
    for p in range(n):
        i = min(int(pos[p, a] * scale), bins - 1)
        j = min(int(pos[p, b] * scale), bins - 1)
        c2 = 0.0
        for k in range(d):
            c2 += vel[p, k] * vel[p, k]
        out[i, j, 0] += 1.0
        out[i, j, 1] += vel[p, a]
        out[i, j, 2] += vel[p, b]
        out[i, j, 3] += c2


@nb.njit(cache=True)
def velocity_sums(vel: NDArray[np.float64], sums: NDArray[np.float64]) -> None:
    """Velocity sum and sum of squared speeds into ``sums`` (length d + 1)."""
    n, d = vel.shape
    sums[:] = 0.0
    for i in range(n):
        for k in range(d):
            sums[k] += vel[i, k]
            sums[d] += vel[i, k] * vel[i, k]


@nb.njit(cache=True)
def rescale_factors(
    sums: NDArray[np.float64], n: int, energy_per_particle: float, mean: NDArray[np.float64]
) -> float:
    """Mean velocity (into ``mean``) and the factor that restores the kinetic energy.

    ``sums`` holds the velocity sums (from :func:`collide_cells` or
    :func:`velocity_sums`).  Rescaling to the *measured* energy each step (not from the
    last step's loss) keeps round-off from accumulating.
    """
    d = mean.shape[0]
    m2 = 0.0
    for k in range(d):
        mean[k] = sums[k] / n
        m2 += mean[k] * mean[k]
    e = 0.5 * (sums[d] / n - m2)
    return math.sqrt(energy_per_particle / e)


@nb.njit(cache=True)
def apply_rescale(vel: NDArray[np.float64], mean: NDArray[np.float64], factor: float) -> None:
    """``vel = (vel - mean) * factor`` in place (the same arithmetic as the fused move)."""
    n, d = vel.shape
    mx, my = mean[0], mean[1]
    mz = mean[2] if d == 3 else 0.0
    for i in range(n):
        vel[i, 0] = (vel[i, 0] - mx) * factor
        vel[i, 1] = (vel[i, 1] - my) * factor
        if d == 3:
            vel[i, 2] = (vel[i, 2] - mz) * factor


@nb.njit(cache=True)
def rescale(
    vel: NDArray[np.float64], energy_per_particle: float, sums: NDArray[np.float64]
) -> float:
    """Remove the mean velocity and scale to the given kinetic energy per particle.

    Single pass given the sums; returns the log of the scale factor.
    """
    mean = np.empty(vel.shape[1])
    f = rescale_factors(sums, vel.shape[0], energy_per_particle, mean)
    apply_rescale(vel, mean, f)
    return math.log(f)
