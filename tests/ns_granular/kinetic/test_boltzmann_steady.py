"""The Boltzmann free shear state against physics: the DSMC's Boltzmann limit (an
independent method for the same equation), the frame's constraints, and its error bound
against a finer solution."""

from __future__ import annotations

import dataclasses
import json
import math
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ns_granular.core.model import Request
from ns_granular.core.scene import Scene
from ns_granular.core.validate import ParameterError
from ns_granular.kinetic.boltzmann_steady import BoltzmannConfig, solve_boltzmann
from ns_granular.kinetic.interface import BOLTZMANN
from ns_granular.kinetic.model import conserved
from ns_granular.kinetic.steady import KineticResult, thermal_energy

ROOT = Path(__file__).resolve().parents[3]
KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "a_xx")
#: The default velocity grid with fewer points in x (within 2e-6 of 15 points on A_n):
#: ten seconds.
COARSE_NX = 11
#: The frame's constraints hold to the iteration's tolerance; the mean density is the
#: start's to round-off.
CONSTRAINT_TOL = 1e-6
#: Observables compared with the DSMC's Boltzmann limits.  Not a_xx: the deterministic
#: a_xx lies 1.8-3.3% beyond the DSMC's at all five points (1.7-5 of the limits' errors),
#: while it moves by less than 0.1% over every numerical parameter of the solve; the
#: record (docs/validation/boltzmann_shear.md) keeps the disagreement open.
DSMC_KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio")
#: The point where the DSMC's check setting ran (its checked errors).
CHECKED_POINT = (0.95, 1.2)


def limits() -> dict[tuple[float, float], dict[str, dict[str, float]]]:
    data = json.loads((ROOT / "docs/data/boltzmann_limits.json").read_text())
    return {(p["alpha"], p["L_over_Lc"]): p for p in data["points"]}


def dsmc_error(point: tuple[float, float], key: str) -> float:
    """The limit's checked error, or elsewhere its fit error scaled by the checked over
    the fit error where the check ran (the check showed the fit's errors 1.4-4.7 times
    too small)."""
    fits = limits()
    fit = fits[point][key]
    if "checked_error" in fit:
        return float(fit["checked_error"])
    checked = fits[CHECKED_POINT][key]
    return float(fit["limit_error"] * checked["checked_error"] / checked["limit_error"])


#: The numerical error the default run allows the 11-point state without its estimate:
#: the default grid's bound at (0.95, 1.2) on A_n and A_T (2.6e-4; 1.4e-4 on omega~, 8e-5
#: on the cooling ratio), which the slow tests check against a finer grid.
NUMERICAL_ALLOWANCE = 3e-4


@cache
def coarse_state() -> KineticResult:
    scene = Scene(0.95, 2, L_over_Lc=1.2)
    return solve_boltzmann(BoltzmannConfig(scene, nx=COARSE_NX, estimate_error=False))


def test_coarse_state_agrees_with_the_dsmc_limit_and_keeps_the_frames_constraints() -> None:
    """Two methods for one equation: at (0.95, 1.2) the deterministic state lies within
    the DSMC limit's checked error plus NUMERICAL_ALLOWANCE, for A_n, A_T, omega~ and the
    cooling ratio.
    The state has mean density one, no total momentum and <n T> = 1, and A_T > A_n as
    the DSMC's (Navier-Stokes has them equal)."""
    res = coarse_state()
    assert res.success, res.message
    dsmc = limits()[CHECKED_POINT]
    for key in DSMC_KEYS:
        gap = abs(res.values[key] - dsmc[key]["limit"])
        bound = dsmc_error(CHECKED_POINT, key) + NUMERICAL_ALLOWANCE
        assert gap <= bound, (key, res.values[key], dsmc[key])
    assert res.f is not None and res.grid is not None
    q = conserved(res.f, res.grid)
    assert abs(np.mean(q[0]) - 1) < CONSTRAINT_TOL
    assert np.max(np.abs(q[1:3].mean(axis=1))) < CONSTRAINT_TOL
    assert abs(thermal_energy(q, 2) - 1) < CONSTRAINT_TOL
    assert res.values["A_T"] > res.values["A_n"] > 0
    assert BOLTZMANN.model_error(res, "A_n") == 0.0


@pytest.mark.slow
def test_error_bounds_the_error_against_a_finer_solution() -> None:
    """The default grid's reported error bounds its distance from a grid finer in every
    respect (x, velocity spacing, box), for every observable."""
    scene = Scene(0.95, 2, L_over_Lc=1.2)
    res = solve_boltzmann(BoltzmannConfig(scene))
    c = res.config
    finer = dataclasses.replace(c, nx=c.nx + 6, nv=c.nv + 8, c_max=c.c_max + 1.0)
    ref = solve_boltzmann(dataclasses.replace(finer, estimate_error=False))
    assert res.success and ref.success
    for key in KEYS:
        assert abs(res.values[key] - ref.values[key]) <= res.errors[key], key
        assert res.errors[key] < NUMERICAL_ALLOWANCE, key


@pytest.mark.slow
@pytest.mark.parametrize("point", [(0.9, 1.2), (0.97, 1.2), (0.95, 1.1), (0.95, 1.5)])
def test_default_state_agrees_with_the_dsmc_limits(point: tuple[float, float]) -> None:
    """The other four limits, within their errors (scaled as the check scaled them)."""
    res = solve_boltzmann(BoltzmannConfig(Scene(point[0], 2, L_over_Lc=point[1])))
    assert res.success, res.message
    dsmc = limits()[point]
    for key in DSMC_KEYS:
        gap = abs(res.values[key] - dsmc[key]["limit"])
        bound = dsmc_error(point, key) + res.errors[key]
        assert gap <= bound, (key, res.values[key], dsmc[key])


def test_bad_configurations_are_refused() -> None:
    scene = Scene(0.95, 2, L_over_Lc=1.2)
    with pytest.raises(ParameterError, match="d = 2"):
        BoltzmannConfig(Scene(0.95, 3, L_over_Lc=1.2))
    bad: dict[str, Any]
    for bad in ({"dt": 0.0}, {"tol": 2.0}, {"angles": 2}, {"nx": 10}, {"max_iter": 0}):
        with pytest.raises(ParameterError):
            BoltzmannConfig(scene, **bad)
    with pytest.raises(ValueError, match="shape"):
        solve_boltzmann(BoltzmannConfig(scene, nx=COARSE_NX), initial=np.ones((1, 3, 4, 4)))


def test_model_refuses_spheres_and_rtols_out_of_reach() -> None:
    reason = BOLTZMANN.refusal(Scene(0.95, 3, L_over_Lc=1.2), Request())
    assert reason is not None and "d = 2" in reason
    scene = Scene(0.95, 2, L_over_Lc=1.2)
    assert BOLTZMANN.refusal(scene, Request()) is None
    # an rtol below the default grid's least measured error, unless the grid is given
    tight = Request(rtol=1e-4, observables=("A_n",))
    assert "at least" in str(BOLTZMANN.refusal(scene, tight))
    finer = Request(rtol=1e-4, observables=("A_n",), options=(("nv", 49),))
    assert BOLTZMANN.refusal(scene, finer) is None
    assert math.isfinite(BOLTZMANN.cost_s(BOLTZMANN.configure(scene, Request())))
