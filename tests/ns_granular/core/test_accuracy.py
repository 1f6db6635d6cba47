"""The measured model errors and the fidelity presets (:mod:`ns_granular.core.accuracy`):
against the solutions they describe."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ns_granular.core.accuracy import (
    bound_from_relative,
    ns_model_error,
    presets,
    theory_model_error,
)
from ns_granular.core.scene import Scene
from ns_granular.core.theory import free_shear_state
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady


def test_theory_model_error_bounds_the_true_difference() -> None:
    """Off the table's grid points the cell maximum bounds |paper / NS - 1|."""
    for alpha, R in ((0.93, 1.07), (0.85, 1.25), (0.6, 1.03)):
        scene = Scene(alpha, 2, L_over_Lc=R)
        ns = solve_steady(SteadyConfig(scene, grid=21)).values["A_n"]
        paper = free_shear_state(alpha, 2, L_over_Lc=R).A
        assert abs(paper / ns - 1) <= theory_model_error("paper", scene, "A_n")
    assert math.isnan(theory_model_error("paper", Scene(0.2, 2, L_over_Lc=1.1), "A_n"))


def test_newton_presets_are_calibrated() -> None:
    """The stored error of each Newton preset is what the solver gives (within 2x, or
    below 1e-12) at the calibration scene, and a finer preset is never worse."""

    scene = Scene(0.95, 2, L_over_Lc=1.2)
    keys = ("A_n", "omega_tilde", "cooling_ratio")
    ref = solve_steady(SteadyConfig(scene, grid=41, error_estimate=False)).values
    stored = presets()["newton"]
    for fidelity, p in stored.items():
        res = solve_steady(SteadyConfig(scene, grid=int(p["grid"]), error_estimate=False))
        err = max(abs(res.values[k] / ref[k] - 1) for k in keys)
        assert err <= max(2 * p["relative_error"], 1e-12), fidelity
    errs = [stored[f]["relative_error"] for f in ("fast", "default", "accurate")]
    assert errs == sorted(errs, reverse=True)


def test_ns_model_error_between_dsmc_points_is_the_larger_neighbour() -> None:
    """Between two measured points of one alpha the larger error is used; outside the
    measured range it is unknown."""
    lo, hi = (ns_model_error(Scene(0.9, 2, L_over_Lc=r), "A_T") for r in (1.2, 1.35))
    assert math.isfinite(lo) and math.isfinite(hi)
    assert ns_model_error(Scene(0.9, 2, L_over_Lc=1.3), "A_T") == max(lo, hi)
    assert math.isnan(ns_model_error(Scene(0.9, 2, L_over_Lc=1.8), "A_T"))


@given(
    reference=st.floats(1e-6, 1e3),
    relative=st.floats(0.0, 0.99),
    sign=st.sampled_from((-1.0, 1.0)),
)
def test_relative_model_error_bounds_the_absolute_one(
    reference: float, relative: float, sign: float
) -> None:
    """A value ``e`` off its reference (``|value/reference - 1| = e``) is within
    ``bound_from_relative(e, value)`` of it, from either side; the bound is tight from
    below (value under the reference)."""
    value = reference * (1.0 + sign * relative)
    bound = bound_from_relative(relative, value)
    roundoff = 4 * np.finfo(float).eps * reference  # of forming value from reference
    assert abs(value - reference) <= bound + roundoff
    if sign < 0:
        assert bound == pytest.approx(abs(value - reference), abs=2 * roundoff)
    assert bound_from_relative(1.0, value) == math.inf
    assert math.isnan(bound_from_relative(math.nan, value))
