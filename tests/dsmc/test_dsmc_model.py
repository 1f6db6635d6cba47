"""The DSMC's planning behind its Model (:mod:`dsmc.interface`): seeds from rtol, the
correction to the Boltzmann limit and its bounds."""

from __future__ import annotations

import pytest

from dsmc.interface import (
    DSMC_MIN_SEEDS,
    dsmc_answer,
    dsmc_calibration,
    dsmc_correction,
    dsmc_plan,
)
from ns_granular.app.solve import SolveRefused, solve
from ns_granular.core.scene import Scene

FIG1 = Scene(0.95, 2, L=39.0)


def test_dsmc_plan_seeds_bias_and_budget() -> None:
    """Seeds (per-seed error / (rtol - bias))^2, at least 2, with the correction's bound
    as the bias where the correction covers the scene (the Fig. 1 box) and the bias
    bound elsewhere; a bias above rtol is a refusal; a plan over the budget is refused
    with its cost."""

    cal = dsmc_calibration()
    per_seed = cal["per_seed_relative_stderr"]["A_T"]
    outside = Scene(0.8, 2, L_over_Lc=1.3)
    for scene, bias in (
        (FIG1, dsmc_correction(FIG1, "default")["A_T"][1]),
        (outside, cal["fidelities"]["default"]["bias"]["A_T"]),
    ):
        rtol = bias + per_seed / 2.9  # (2.9)^2 = 8.41 seeds: 9, away from round-off at 9
        plan = dsmc_plan(scene, "default", rtol, ("A_T",))
        assert plan.seeds == max(DSMC_MIN_SEEDS, 9)
        assert plan.cost_s == pytest.approx(plan.seeds * plan.per_seed_s)
        with pytest.raises(ValueError, match="bias of A_T"):
            dsmc_plan(scene, "default", 0.5 * bias, ("A_T",))
    with pytest.raises(SolveRefused, match=r"dsmc: needs about .* min .* over the 60 s budget"):
        solve(FIG1, rtol=0.1, observables=("A_T",), budget_s=60, model="dsmc")
    with pytest.raises(SolveRefused, match="not calibrated"):
        solve(FIG1, rtol=0.1, observables=("A_T",), model="dsmc", fidelity="accurate")


def test_dsmc_correction_interpolates_the_table_with_its_uncertainty() -> None:
    """At a grid point the table's own bias and bound; between points the bilinear
    value, with a bound no smaller than the corners' and covering every corner's
    bias; None outside the table, in 3D and for a discretisation it was not measured
    for (the accurate fidelity)."""
    table = dsmc_calibration()["correction"]
    i, j = 1, 2  # alpha 0.95, L/L_c 1.2
    at = dsmc_correction(Scene(table["alpha"][i], 2, L_over_Lc=table["L_over_Lc"][j]), "fast")
    for key, (b, bound) in at.items():
        assert b == pytest.approx(table["bias"][key][i][j], rel=1e-9)
        assert bound == pytest.approx(table["bias_error"][key][i][j], rel=1e-9)
    mid = Scene(0.96, 2, L_over_Lc=1.275)
    corners = [(i + di, j + dj) for di in (0, 1) for dj in (0, 1)]
    for key, (b, bound) in dsmc_correction(mid, "default").items():
        bs = [table["bias"][key][c][d] for c, d in corners]
        es = [table["bias_error"][key][c][d] for c, d in corners]
        assert b == pytest.approx(sum(bs) / 4, rel=1e-9)  # the cell's centre
        assert bound >= max(es)
        assert all(abs(x - b) <= bound for x in bs)
    for scene, fidelity in (
        (Scene(0.8, 2, L_over_Lc=1.2), "default"),
        (Scene(0.95, 2, L_over_Lc=1.6), "default"),
        (Scene(0.95, 3, L_over_Lc=1.2), "default"),
        (FIG1, "accurate"),
    ):
        assert dsmc_correction(scene, fidelity) is None


def test_dsmc_answer_is_corrected_to_the_boltzmann_limit() -> None:
    """Inside the correction table the DSMC's answer is the production value over
    1 + b, its error the standard error over 1 + b plus the correction's bound;
    outside it the value stays and the bias bound is added."""

    raw = {"A_n": 0.07, "A_T": 0.09, "omega_tilde": 1.0, "cooling_ratio": 0.66}
    stderr = {k: 0.01 * v for k, v in raw.items()}
    values, errors = dsmc_answer(FIG1, "default", raw, stderr)
    for k, (b, bound) in dsmc_correction(FIG1, "default").items():
        assert values[k] == pytest.approx(raw[k] / (1 + b), rel=1e-12)
        assert errors[k] == pytest.approx(stderr[k] / (1 + b) + bound * values[k], rel=1e-12)
    bias = dsmc_calibration()["fidelities"]["default"]["bias"]
    values, errors = dsmc_answer(Scene(0.8, 2, L_over_Lc=1.2), "default", raw, stderr)
    assert values == raw
    for k in raw:
        assert errors[k] == pytest.approx(stderr[k] + bias[k] * raw[k], rel=1e-12)
