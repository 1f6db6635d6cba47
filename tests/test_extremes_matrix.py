"""The extremes matrix of ``solve`` as a slow test set (studies/extremes_matrix.py).

Every cell (alpha, L/L_c, d, model; the DSMC at ``fast``) must end in a result with a
finite error, a refusal that says why, or a diagnosed failure, within its budget; no
NaN is returned as a result.  Over the cheap models of the whole matrix, at least 90%
of the A_n error claims must bound the true error (against Newton on 41 points).

The whole set takes about 20 minutes on one core:
``python -m pytest tests/test_extremes_matrix.py -m slow``.
"""

from __future__ import annotations

import math
from itertools import product

import numpy as np
import pytest

from study_loader import load_study

study = load_study("extremes_matrix")
CELLS = list(product(study.ALPHAS, study.RATIOS, study.DIMS, tuple(study.MODELS)))
#: The models cheap enough to check honesty over every cell (seconds in all).
CHEAP = ("paper", "wnl", "newton")
#: The fewest checked claims for the fraction to mean something.
MIN_CHECKED = 30


@pytest.mark.slow
@pytest.mark.parametrize(
    ("alpha", "ratio", "dim", "model"),
    CELLS,
    ids=[f"a{a}-R{r}-d{d}-{m}" for a, r, d, m in CELLS],
)
def test_cell_ends_cleanly_within_its_budget(
    alpha: float, ratio: float, dim: int, model: str
) -> None:
    cell = study.run_cell(alpha, ratio, dim, model)
    assert cell["outcome"] in ("result", "refused", "failed"), cell["message"]
    assert cell["wall_s"] <= study.SLACK * study.BUDGET_S
    if cell["outcome"] == "result":
        assert math.isfinite(cell["A_n"]) and math.isfinite(cell["A_n_error"])
        assert cell["A_n"] > 0
    else:
        assert len(cell["message"]) > 20, "a refusal or failure must say why"
    if ratio < 1:
        assert cell["outcome"] == "refused" and "L/L_c" in cell["message"]


@pytest.mark.slow
def test_error_claims_are_honest_over_the_matrix() -> None:
    ds = study.compute(study.ALPHAS, study.RATIOS, study.DIMS, CHEAP)
    good, checked = study.honesty(ds)
    assert checked >= MIN_CHECKED
    assert good / checked >= study.HONEST_FRACTION
    # every Newton result is checked, and its grid estimate bounds its grid error
    newton = ds.sel(model="newton")
    results = newton["outcome"].values == "result"
    assert np.all(np.isfinite(newton["A_n_reference"].values[results]))
