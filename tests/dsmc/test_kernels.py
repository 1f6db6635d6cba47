"""DSMC kernels: collision rule, direction sampling, and numba against the references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from dsmc import kernels as K
from dsmc import reference as R
from dsmc.rng import make_rng_state, uniform

#: Stated confidence of the statistical tests: reject at p < 1e-3 with fixed seeds.
P_MIN = 1e-3


def _direction(g: np.ndarray, state: np.ndarray) -> tuple[float, float, float]:
    """The kernel's collision direction for relative velocity ``g`` (2 or 3 components);
    ``state`` (an RNG state array) is advanced."""
    gx, gy, gz = (*g, 0.0)[:3]
    # from python the words must be numpy uint64 scalars (python ints mix int64/uint64)
    words = tuple(np.uint64(w) for w in state)
    *sigma, words = K.sample_direction(gx, gy, gz, float(np.linalg.norm(g)), g.size, words)
    state[:] = [int(w) % 2**64 for w in words]
    return tuple(sigma)


@pytest.mark.parametrize("dim", [2, 3])
def test_direction_matches_reference(dim, rng) -> None:
    for _ in range(50):
        g = rng.standard_normal(dim)
        s1, s2 = make_rng_state(9), make_rng_state(9)
        sigma = _direction(g, s1)
        np.testing.assert_allclose(sigma[:dim], R.sample_direction_reference(g, s2), atol=1e-14)
        assert sigma[dim:] == (0.0,) * (3 - dim)
        np.testing.assert_array_equal(s1, s2)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("alpha", [1.0, 0.9, 0.3])
def test_collision_conserves_momentum_and_loses_exact_energy(dim, alpha, rng) -> None:
    state = make_rng_state(11)
    for _ in range(200):
        vel = rng.standard_normal((2, dim))
        g = vel[0] - vel[1]
        sigma3 = _direction(g, state)
        sigma = np.array(sigma3[:dim])
        gs = float(g @ sigma)
        assert gs >= 0
        assert np.linalg.norm(sigma) == pytest.approx(1.0, abs=1e-14)
        before = vel.copy()
        K.collide_pair(vel, 0, 1, *sigma3, alpha)
        np.testing.assert_allclose(vel.sum(axis=0), before.sum(axis=0), atol=1e-14)
        loss = 0.5 * np.sum(before**2) - 0.5 * np.sum(vel**2)
        assert loss == pytest.approx((1 - alpha**2) / 4 * gs**2, rel=1e-12, abs=1e-14)
        # the normal relative velocity is reversed and multiplied by alpha
        assert float((vel[0] - vel[1]) @ sigma) == pytest.approx(-alpha * gs, abs=1e-13)


@pytest.mark.parametrize("dim", [2, 3])
def test_direction_follows_hard_particle_kernel(dim) -> None:
    """Impact parameter: sin(theta) uniform (disks); cos^2(theta) uniform (spheres)."""
    state = make_rng_state(5)
    g = np.array([0.3, -1.2, 0.7][:dim])
    gh = g / np.linalg.norm(g)
    cos = []
    for _ in range(20000):
        sigma = np.array(_direction(g, state)[:dim])
        cos.append(float(sigma @ gh))
    cos = np.array(cos)
    sample = np.sqrt(1 - cos**2) if dim == 2 else cos**2
    if dim == 2:  # sin(theta) with its sign is uniform on [-1, 1]; compare |sin| on [0, 1]
        sample = np.abs(sample)
    assert stats.kstest(sample, "uniform").pvalue > P_MIN


def _particles(n: int, dim: int, box: float, rng):
    return rng.uniform(0, box, (n, dim)), rng.standard_normal((n, dim))


@pytest.mark.parametrize("dim", [2, 3])
def test_move_and_sort_match_reference(dim, rng) -> None:
    box, m = 7.0, 5
    pos, vel = _particles(500, dim, box, rng)
    vel *= 3.0  # many particles cross the periodic boundary
    cell = np.empty(len(pos), dtype=np.int64)
    p_ref, c_ref = R.move_and_index_reference(pos, vel, 0.9, box, m)
    counts = np.empty(m**dim + 1, np.int64)
    K.move_and_index(pos, vel, 0.9, box, m, cell, np.zeros(dim), 1.0, counts)
    np.testing.assert_allclose(pos, p_ref, atol=1e-12)
    np.testing.assert_array_equal(cell, c_ref)
    tags = np.stack([np.arange(len(pos)), rng.integers(-1, len(pos), len(pos))], axis=1)
    out = (np.empty_like(pos), np.empty_like(vel), np.empty(m**dim + 1, np.int64))
    tags_out = np.empty_like(tags)
    K.counting_sort(cell, m**dim, pos, vel, *out, tags, tags_out)
    ref = R.counting_sort_reference(cell, m**dim, pos, vel, tags)
    for a, b in zip((*out, tags_out), ref, strict=True):
        np.testing.assert_array_equal(a, b)
    # the counts filled by the move feed the scatter directly; no tags: (0, 2) arrays
    np.testing.assert_array_equal(counts[1:], np.bincount(cell, minlength=m**dim))
    out2 = (np.empty_like(pos), np.empty_like(vel))
    none = np.zeros((0, 2), np.int64)
    K.scatter_by_cell(cell, pos, vel, *out2, counts, none, none.copy())
    np.testing.assert_array_equal(out2[0], ref[0])
    np.testing.assert_array_equal(counts, ref[2])


def test_scatter_refuses_arrays_that_are_not_c_contiguous(rng) -> None:
    """The scatter reads flat views; a strided array would give a copy, and its writes
    would be lost, so it is refused."""
    pos, vel = _particles(50, 2, 1.0, rng)
    cell = np.zeros(50, dtype=np.int64)
    counts = np.array([0, 50])
    none = np.zeros((0, 2), np.int64)
    with pytest.raises(ValueError, match="C-contiguous"):
        K.scatter_by_cell(
            cell, pos, np.asfortranarray(vel), np.empty_like(pos), np.empty_like(vel), counts,
            none, none.copy(),
        )  # fmt: skip


@pytest.mark.parametrize("chunks", [1, 3])
@pytest.mark.parametrize("dim", [2, 3])
def test_parallel_move_and_sort_equal_serial(dim, chunks, rng) -> None:
    """Chunked move and sort give the serial kernels' arrays bit for bit."""
    box, m = 7.0, 5
    pos, vel = _particles(501, dim, box, rng)
    vel *= 3.0
    mean, factor = rng.normal(0, 0.1, dim), 1.03
    tags = np.stack([np.arange(len(pos)), rng.integers(-1, len(pos), len(pos))], axis=1)
    out = []
    for parallel in (False, True):
        p, v, cell = pos.copy(), vel.copy(), np.empty(len(pos), np.int64)
        p2, v2, t2 = np.empty_like(p), np.empty_like(v), np.empty_like(tags)
        start = np.zeros(m**dim + 1, np.int64)
        if parallel:
            counts = np.zeros((chunks, m**dim + 1), np.int64)
            K.move_and_index_parallel(p, v, 0.9, box, m, cell, mean, factor, counts)
            K.scatter_by_cell_parallel(cell, p, v, p2, v2, counts, start, tags, t2)
        else:
            K.move_and_index(p, v, 0.9, box, m, cell, mean, factor, start)
            K.scatter_by_cell(cell, p, v, p2, v2, start, tags, t2)
        out.append((p2, v2, t2, start, cell))
    for a, b in zip(*out, strict=True):
        np.testing.assert_array_equal(a, b)


ROUNDINGS = [K.ROUND_RANDOM, K.ROUND_CARRY, K.ROUND_POISSON]


@pytest.mark.parametrize("rounding", ROUNDINGS)
@pytest.mark.parametrize("partner", [K.PARTNER_CELL, K.PARTNER_NEAREST, K.PARTNER_SBT])
def test_collide_blocks_match_reference_per_block(partner, rounding, rng) -> None:
    """Each block of cells collides with its own stream, as the reference does."""
    dim, n_cells, per, blocks = 2, 7, 20, 3
    vel = rng.standard_normal((n_cells * per, dim))
    pos = rng.uniform(0, 1, (n_cells * per, dim))
    start = np.arange(0, n_cells * per + 1, per, dtype=np.int64)
    tags = np.stack([np.arange(n_cells * per), np.full(n_cells * per, -1)], axis=1)
    gmax, rem = np.full(n_cells, 2.0), rng.uniform(0, 1, n_cells)
    rngs = np.stack([make_rng_state(5, stream=k) for k in range(blocks)])
    v1, g1, r1, s1, t1 = vel.copy(), gmax.copy(), rem.copy(), rngs.copy(), tags.copy()
    p1, p2 = pos.copy(), pos.copy()  # SBT reorders the particles of a cell
    sums, sep = np.zeros((blocks, dim + 1)), np.zeros((blocks, 2))
    n1 = K.collide_blocks(
        p1, v1, start, g1, r1, 0.05, 0.8, s1, sums, partner, t1, sep, True, rounding
    )
    v2, g2, r2, s2, t2 = vel.copy(), gmax.copy(), rem.copy(), rngs.copy(), tags.copy()
    n2 = 0
    for k in range(blocks):
        lo, hi = k * n_cells // blocks, (k + 1) * n_cells // blocks
        sep2 = np.zeros(2)
        n2 += R.collide_cells_reference(
            p2, v2, start[lo : hi + 1], g2[lo:hi], r2[lo:hi], 0.05, 0.8, s2[k], partner, t2,
            sep2, rounding,
        )  # fmt: skip
        np.testing.assert_allclose(sep[k], sep2, rtol=1e-13)
        block = slice(start[lo], start[hi])
        np.testing.assert_allclose(sums[k, :dim], v2[block].sum(axis=0), atol=1e-12)
    assert n1 == n2 > 0
    np.testing.assert_allclose(v1, v2, atol=1e-13)
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_allclose(g1, g2, rtol=1e-14)
    np.testing.assert_array_equal(r1, r2)


@pytest.mark.parametrize("rounding", ROUNDINGS)
@pytest.mark.parametrize("partner", [K.PARTNER_CELL, K.PARTNER_NEAREST, K.PARTNER_SBT])
@pytest.mark.parametrize("dim", [2, 3])
def test_collide_cells_matches_reference(dim, partner, rounding, rng) -> None:
    n_cells, per = 6, 25
    vel = rng.standard_normal((n_cells * per, dim))
    pos = rng.uniform(0, 1, (n_cells * per, dim))  # a unit cell each (no wrapping)
    start = np.arange(0, n_cells * per + 1, per, dtype=np.int64)
    tags = np.stack([np.arange(n_cells * per), np.full(n_cells * per, -1)], axis=1)
    gmax = np.full(n_cells, 2.0)
    rem = rng.uniform(0, 1, n_cells)
    args = (0.05, 0.8)
    v1, g1, r1, s1, t1 = vel.copy(), gmax.copy(), rem.copy(), make_rng_state(3), tags.copy()
    v2, g2, r2, s2, t2 = vel.copy(), gmax.copy(), rem.copy(), make_rng_state(3), tags.copy()
    sums, sep1, sep2 = np.empty(dim + 1), np.zeros(2), np.zeros(2)
    p1, p2 = pos.copy(), pos.copy()  # SBT reorders the particles of a cell
    n1 = K.collide_cells(p1, v1, start, g1, r1, *args, s1, sums, partner, t1, sep1, True, rounding)
    n2 = R.collide_cells_reference(p2, v2, start, g2, r2, *args, s2, partner, t2, sep2, rounding)
    assert n1 == n2 > 0
    np.testing.assert_array_equal(p1, p2)
    if partner != K.PARTNER_SBT:
        np.testing.assert_array_equal(p1, pos)
    np.testing.assert_array_equal(r1, r2)
    if rounding != K.ROUND_CARRY:  # the remainders are the carrying rounding's only
        np.testing.assert_array_equal(r1, rem)
    np.testing.assert_allclose(v1, v2, atol=1e-13)
    np.testing.assert_allclose(g1, g2, rtol=1e-14)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_allclose(sep1, sep2, rtol=1e-13)
    assert sep1[1] == n1
    mcs = sep1[0] / sep1[1]
    # random pairs in a unit cell are ~0.52 (2D) apart; nearest neighbours of 25 far less
    if partner == K.PARTNER_NEAREST:
        assert mcs < 0.3
        assert np.all(t1[:, 1][t1[:, 1] >= 0] != t1[:, 0][t1[:, 1] >= 0])
    else:
        assert mcs > 0.4
    np.testing.assert_allclose(sums[:dim], v1.sum(axis=0), atol=1e-12)
    assert sums[dim] == pytest.approx(float(np.sum(v1 * v1)), rel=1e-13)
    # every cell conserves its momentum and keeps its particles
    for c in range(n_cells):
        sl = slice(start[c], start[c + 1])
        np.testing.assert_allclose(v1[sl].sum(0), vel[sl].sum(0), atol=1e-12)
        np.testing.assert_array_equal(np.sort(p1[sl], axis=0), np.sort(pos[sl], axis=0))


#: Calls of the candidate-count test, and the fraction of a candidate each cell expects.
CALLS, EXPECTED_FRACTION = 4000, 0.3
#: Standard errors allowed between the mean number of candidates and its expectation.
COUNT_SIGMAS = 4.0


@pytest.mark.parametrize("rounding", ROUNDINGS)
def test_candidate_counts_have_the_expected_mean(rounding) -> None:
    """Every rounding gives each cell its expected number of candidates on average: the
    random one in every step (a binomial mean), the Poisson one too (a Poisson mean,
    with the Poisson variance), the carrying one exactly over the run (the sum of the
    fractions, rounded down)."""
    n_cells = 50
    # two particles a cell (one pair), g_max far below any relative speed: every
    # candidate collides, so the collisions count the candidates
    start = np.arange(0, 2 * n_cells + 1, 2, dtype=np.int64)
    vel = np.random.default_rng(2).standard_normal((2 * n_cells, 2))
    pos = np.zeros_like(vel)
    gmax0, rate = 1e-9, EXPECTED_FRACTION / 1e-9
    rem, state = np.zeros(n_cells), make_rng_state(4)
    none, sums, sep = np.zeros((0, 2), np.int64), np.zeros(3), np.zeros(2)
    counts = np.array([
        K.collide_cells(
            pos, vel, start, np.full(n_cells, gmax0), rem, rate, 1.0, state, sums,
            K.PARTNER_CELL, none, sep, False, rounding,
        )
        for _ in range(CALLS)
    ])  # fmt: skip
    expected = n_cells * EXPECTED_FRACTION
    if rounding == K.ROUND_CARRY:
        # cell c has had floor(CALLS * 0.3) candidates; the fractions left are carried
        assert counts.sum() == n_cells * math.floor(CALLS * EXPECTED_FRACTION + 1e-9)
        np.testing.assert_allclose(rem, rem[0])
    else:
        # fresh draws every step: the counts vary as a binomial (at most one candidate a
        # cell) or as a Poisson number, not as a fixed pattern
        spread = 1 - EXPECTED_FRACTION if rounding == K.ROUND_RANDOM else 1.0
        se = math.sqrt(expected * spread / CALLS)
        assert abs(counts.mean() - expected) < COUNT_SIGMAS * se
        assert counts.var() == pytest.approx(expected * spread, rel=0.15)
        np.testing.assert_array_equal(rem, 0.0)


def test_poisson_candidates_of_a_large_mean_come_in_pieces() -> None:
    """A mean above POISSON_PIECE is drawn as a sum of pieces: still a Poisson number
    (mean and variance equal), and matching the reference's."""
    mean, calls = 2.3 * K.POISSON_PIECE, 2000
    words = tuple(np.uint64(w) for w in make_rng_state(8))
    state = make_rng_state(8)
    draws = []
    for _ in range(calls):
        m, out = K.candidate_count(mean, 0, np.zeros(1), K.ROUND_POISSON, words)
        words = tuple(np.uint64(w) for w in out)  # python ints from numba, as words again
        assert m == R.poisson_candidates_reference(mean, state)
        draws.append(m)
    counts = np.array(draws)
    assert abs(counts.mean() - mean) < COUNT_SIGMAS * math.sqrt(mean / calls)
    assert counts.var() == pytest.approx(mean, rel=0.15)


@pytest.mark.parametrize("dim", [2, 3])
def test_fused_rescale_in_move_matches_separate_passes(dim, rng) -> None:
    """A pending rescale applied inside the move equals rescale, then move, bit for bit."""
    box, m = 7.0, 5
    pos, vel = _particles(400, dim, box, rng)
    vel += 0.05
    sums = np.empty(dim + 1)
    K.velocity_sums(vel, sums)
    mean = np.empty(dim)
    f = K.rescale_factors(sums, len(vel), 0.5 * dim, mean)
    p1, v1, c1 = pos.copy(), vel.copy(), np.empty(len(pos), np.int64)
    K.move_and_index(p1, v1, 0.3, box, m, c1, mean, f, np.empty(m**dim + 1, np.int64))
    v2, _ = R.rescale_reference(vel, 0.5 * dim)
    p2, c2 = R.move_and_index_reference(pos, v2, 0.3, box, m)
    np.testing.assert_allclose(v1, v2, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(p1, p2, atol=1e-12)
    np.testing.assert_array_equal(c1, c2)


def test_nearest_partner_matches_brute_force(rng) -> None:
    pos = rng.uniform(0, 1, (40, 2))
    tags = np.stack([np.arange(40), rng.integers(-1, 40, 40)], axis=1)
    for i in range(10, 30):
        assert K.nearest_partner(pos, tags, i, 10, 20) == R.nearest_partner_reference(
            pos, tags, i, 10, 20
        )
    # a pair that just collided has no other partner in a two-particle cell
    pair = np.array([[0, 1], [1, 0]])
    assert K.nearest_partner(pos, pair, 0, 0, 2) == -1


@pytest.mark.parametrize("dim", [2, 3])
def test_speed_moments_match_numpy(dim, rng) -> None:
    vel = rng.standard_normal((1000, dim))
    c2 = np.sum(vel * vel, axis=1)
    m2, m4 = K.speed_moments(vel, np.zeros(dim), 1.0)
    assert m2 == pytest.approx(float(c2.mean()), rel=1e-13)
    assert m4 == pytest.approx(float(np.mean(c2 * c2)), rel=1e-13)
    # a pending rescale: the moments of the rescaled velocities, bit for bit
    mean, factor = rng.normal(0, 0.1, dim), 1.07
    rescaled = vel.copy()
    K.apply_rescale(rescaled, mean, factor)
    assert K.speed_moments(vel, mean, factor) == K.speed_moments(rescaled, np.zeros(dim), 1.0)


def test_rescale_matches_reference(rng) -> None:
    vel = rng.standard_normal((300, 2)) + 0.1
    ref, lf_ref = R.rescale_reference(vel, 1.0)
    sums = np.empty(3)
    K.velocity_sums(vel, sums)
    lf = K.rescale(vel, 1.0, sums)
    np.testing.assert_allclose(vel, ref, atol=1e-14)
    assert lf == pytest.approx(lf_ref, rel=1e-14)
    assert np.abs(vel.sum(0)).max() < 1e-12
    assert 0.5 * np.mean(np.sum(vel**2, 1)) == pytest.approx(1.0, rel=1e-14)


def test_rng_reproducible_and_uniform() -> None:
    a, b = make_rng_state(9), make_rng_state(9)
    xa = [uniform(a) for _ in range(5000)]
    xb = [uniform(b) for _ in range(5000)]
    assert xa == xb
    assert xa != [uniform(make_rng_state(10)) for _ in range(5000)]
    assert stats.kstest(xa, "uniform").pvalue > P_MIN
    assert not math.isclose(xa[0], xa[1])
