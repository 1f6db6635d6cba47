"""The one place where DSMC random streams are seeded.

The kernels draw from xoshiro256+ with an explicit ``uint64[4]`` state array, so the
whole random state is a small numpy array: it is saved in checkpoints and restored bit
for bit, independently of numba's internal generator.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

__all__ = ["RNGWords", "draw", "initial_generator", "load", "make_rng_state", "store", "uniform"]

_U53 = 1.0 / 9007199254740992.0  # 2**-53


def make_rng_state(seed: int, stream: int = 0) -> NDArray[np.uint64]:
    """Kernel RNG state for ``seed`` (and an independent ``stream`` number)."""
    if seed < 0:
        msg = f"seed must be a non-negative integer, got {seed}"
        raise ValueError(msg)
    ss = np.random.SeedSequence([int(seed), int(stream), 0x5EED])
    state = np.asarray(ss.generate_state(4, dtype=np.uint64), dtype=np.uint64)
    if not np.any(state):
        state[0] = np.uint64(1)
    return state


def initial_generator(seed: int) -> np.random.Generator:
    """numpy generator for the initial positions and velocities of ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0x1A17]))


#: The xoshiro256+ state as four unsigned 64-bit words, passed by value.
RNGWords = tuple[np.uint64, np.uint64, np.uint64, np.uint64]


@nb.njit(inline="always", cache=True)
def _rotl(x: np.uint64, k: np.uint64) -> np.uint64:
    return (x << k) | (x >> (np.uint64(64) - k))


@nb.njit(inline="always", cache=True)
def draw(words: RNGWords) -> tuple[float, RNGWords]:
    """Next double in [0, 1) from xoshiro256+ and the advanced state, by value.

    The kernels load the state array once (:func:`load`), thread the four words
    through their loops and store them back at the end (:func:`store`): held in
    registers, the generator costs about half of what it costs read from and written
    to memory on every draw, where numba must assume any store to the particle arrays
    may alias it.  Called from python, the words must be numpy ``uint64`` scalars
    (python ints type as a mix of signed and unsigned words).
    """
    s0, s1, s2, s3 = words
    result = s0 + s3
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, np.uint64(45))
    return float(result >> np.uint64(11)) * _U53, (s0, s1, s2, s3)


@nb.njit(inline="always", cache=True)
def load(s: NDArray[np.uint64]) -> RNGWords:
    """The four words of state array ``s``."""
    return s[0], s[1], s[2], s[3]


@nb.njit(inline="always", cache=True)
def store(s: NDArray[np.uint64], words: RNGWords) -> None:
    """Write the four words back into state array ``s``."""
    s[0], s[1], s[2], s[3] = words


@nb.njit(cache=True)
def uniform(s: NDArray[np.uint64]) -> float:
    """Next double in [0, 1) from xoshiro256+ state array ``s`` (updated in place)."""
    u, words = draw(load(s))
    store(s, words)
    return u
