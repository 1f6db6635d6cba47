"""The one place where DSMC random streams are seeded.

The kernels draw from xoshiro256+ with an explicit ``uint64[4]`` state array, so the
whole random state is a small numpy array: it is saved in checkpoints and restored bit
for bit, independently of numba's internal generator.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

__all__ = ["initial_generator", "make_rng_state", "uniform"]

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


@nb.njit(inline="always", cache=True)
def _rotl(x: np.uint64, k: np.uint64) -> np.uint64:
    return (x << k) | (x >> (np.uint64(64) - k))


@nb.njit(cache=True)
def uniform(s: NDArray[np.uint64]) -> float:
    """Next double in [0, 1) from xoshiro256+ state ``s`` (updated in place)."""
    result = s[0] + s[3]
    t = s[1] << np.uint64(17)
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], np.uint64(45))
    return float(result >> np.uint64(11)) * _U53
