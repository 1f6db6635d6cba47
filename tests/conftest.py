"""Test configuration: strict floating point, headless plotting, seeded RNGs."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

matplotlib.use("agg")
np.seterr(all="raise", under="ignore")


@pytest.fixture
def rng() -> np.random.Generator:
    """A freshly seeded generator for each test."""
    return np.random.default_rng(20081021)
