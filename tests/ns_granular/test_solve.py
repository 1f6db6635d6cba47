"""`solve`: the cheapest model whose measured error meets rtol, and honest refusals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ns_granular.app.cli import main
from ns_granular.app.solve import (
    SolveRefused,
    bound_from_relative,
    dsmc_calibration,
    dsmc_correction,
    ns_model_error,
    solve,
    theory_model_error,
)
from ns_granular.core.scene import Scene
from ns_granular.core.theory import free_shear_state
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

FIG1 = Scene(0.95, 2, L=39.0)


def test_cheapest_model_meeting_rtol_is_chosen() -> None:
    """A_n at the Fig. 1 box: 1e-1 -> the paper's theory (error 1.4% vs full NS);
    1e-2 -> Newton (the DSMC puts NS within 0.44%); 1e-4 and 1e-7 -> refused, since no
    model's measured error is that small (NS vs DSMC is 0.44%)."""
    r = solve(FIG1, rtol=1e-1, observables=("A_n",))
    assert r.model == "paper"
    newton = solve_steady(SteadyConfig(FIG1, grid=25)).values["A_n"]
    true_error = abs(r.values["A_n"] - newton)  # against full NS, the next description
    assert true_error <= r.error("A_n") <= 1e-1 * r.values["A_n"]
    r = solve(FIG1, rtol=1e-2, observables=("A_n",))
    assert r.model == "newton"
    assert r.errors["A_n"] < 1e-5 * r.values["A_n"]  # a pessimistic estimate
    # the DSMC's |NS/DSMC - 1| = 0.44% as a bound on |NS - DSMC|, given only NS
    assert r.model_errors["A_n"] == pytest.approx(0.0044 / 0.9956 * r.values["A_n"], rel=1e-9)
    assert any("paper: A_n error" in w and "> rtol" in w for w in r.why)
    for rtol in (1e-4, 1e-7):
        with pytest.raises(SolveRefused, match=r"newton: A_n error 0\.0044 > rtol"):
            solve(FIG1, rtol=rtol, observables=("A_n",))


def test_A_T_needs_beyond_navier_stokes() -> None:
    """A_T at 1e-2: Navier-Stokes is 34% below the DSMC there (51% of its own value), so
    nothing qualifies."""
    with pytest.raises(SolveRefused, match=r"newton: A_T error 0.51 > rtol 0.01"):
        solve(FIG1, rtol=1e-2, observables=("A_T",))


def test_unknown_model_error_is_never_chosen_for_rtol() -> None:
    scene = Scene(0.8, 2, L_over_Lc=1.3)  # no DSMC point at alpha 0.8
    assert math.isnan(ns_model_error(scene, "A_n"))
    with pytest.raises(SolveRefused, match="unknown here"):
        solve(scene, rtol=1e-3)
    # without rtol the default model answers, and says its model error is unknown
    r = solve(scene, model="newton")
    assert math.isnan(r.model_errors["A_n"]) and r.errors["A_n"] < 1e-4 * r.values["A_n"]


def test_theory_model_error_bounds_the_true_difference() -> None:
    """Off the table's grid points the cell maximum bounds |paper / NS - 1|."""
    for alpha, R in ((0.93, 1.07), (0.85, 1.25), (0.6, 1.03)):
        scene = Scene(alpha, 2, L_over_Lc=R)
        ns = solve_steady(SteadyConfig(scene, grid=21)).values["A_n"]
        paper = free_shear_state(alpha, 2, L_over_Lc=R).A
        assert abs(paper / ns - 1) <= theory_model_error("paper", scene, "A_n")
    assert math.isnan(theory_model_error("paper", Scene(0.2, 2, L_over_Lc=1.1), "A_n"))


def test_refusals_and_reasons() -> None:
    with pytest.raises(ValueError, match="only the HCS exists"):
        solve(Scene(0.95, 2, L_over_Lc=0.9))
    long = Scene(0.5, 2, L_over_Lc=1.3)  # the clustering threshold is 1.13
    with pytest.raises(SolveRefused, match="exceeds the longitudinal threshold"):
        solve(long, rtol=0.5, budget_s=5)
    r = solve(FIG1, ask="transient", budget_s=60)
    assert r.model == "evolve-1d" and "cannot answer 'transient'" in r.why[0]
    with pytest.raises(SolveRefused, match="over the 1 s budget"):
        solve(FIG1, ask="field", budget_s=1)
    with pytest.raises(ValueError, match="unknown model"):
        solve(FIG1, model="magic")


def test_cli_solve(capsys) -> None:
    assert main(["solve", "--rtol", "1e-2", "--observables", "A_n", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"] == "newton" and out["why"][-1].endswith("chosen")
    for key in ("A_n_error", "A_n_numerical_error", "A_n_model_error", "wall_s"):
        assert key in out
    assert main(["solve", "--rtol", "1e-5"]) == 2
    assert "no model answers" in capsys.readouterr().err


def test_newton_presets_are_calibrated() -> None:
    """The stored error of each Newton preset is what the solver gives (within 2x, or
    below 1e-12) at the calibration scene, and a finer preset is never worse."""
    from ns_granular.app.solve import presets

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


def test_dsmc_plan_seeds_bias_and_budget() -> None:
    """Seeds (per-seed error / (rtol - bias))^2, at least 2, with the correction's bound
    as the bias where the correction covers the scene (the Fig. 1 box) and the bias
    bound elsewhere; a bias above rtol is a refusal; a plan over the budget is refused
    with its cost."""
    from ns_granular.app.solve import DSMC_MIN_SEEDS, dsmc_plan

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


@pytest.mark.filterwarnings("ignore:the expected mean collision")
def test_dsmc_answers_with_its_numerical_error() -> None:
    """A cheap box (alpha 0.7) at the fast fidelity: the DSMC answers, its model error
    is zero (the most complete description), its numerical error holds the standard
    error plus the calibrated bias, and it shows A_T > A_n, which no NS model does."""
    res = solve(
        Scene(0.7, 2, L_over_Lc=1.3), model="dsmc", fidelity="fast", observables=("A_n", "A_T")
    )
    assert res.model == "dsmc"
    bias = res.inner.config.dsmc.cell_size  # the run used the fidelity's cells
    assert bias == pytest.approx(0.25, rel=0.05)
    for k in ("A_n", "A_T"):
        assert res.model_errors[k] == 0.0
        assert res.errors[k] > 0.03 * abs(res.values[k])
    assert res.values["A_T"] - res.values["A_n"] > 3 * res.errors["A_T"]


def test_model_options_reach_the_model_and_are_recorded() -> None:
    """``options`` set the named model's configuration (here Newton's grid: the grid
    error estimate must change with the grid), are stored in the request, and keep the
    model's own configuration in the dataset."""
    coarse = solve(FIG1, model="newton", options={"grid": 11}, observables=("A_n",))
    fine = solve(FIG1, model="newton", options={"grid": 21}, observables=("A_n",))
    assert coarse.inner.config.grid == 11 and fine.inner.config.grid == 21
    # the spectral estimate falls by orders of magnitude from 11 to 21 points
    assert fine.errors["A_n"] < 1e-2 * coarse.errors["A_n"]
    # and bounds the true grid error of the coarse solve
    assert abs(coarse.values["A_n"] - fine.values["A_n"]) <= coarse.errors["A_n"]
    assert coarse.config.options == (("grid", 11),)
    assert json.loads(coarse.dataset.attrs["model_config_json"])["grid"] == 11


@pytest.mark.parametrize(
    ("model", "options", "match"),
    [
        ("auto", {"grid": 9}, "need an explicit model"),
        ("paper", {"grid": 9}, "model 'paper' takes none"),
        ("newton", {"s_max": 10.0}, r"no option \['s_max'\]; its options are scheme, grid"),
    ],
)
def test_bad_model_options_are_refused(model: str, options: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        solve(FIG1, model=model, options=options)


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


@pytest.mark.parametrize("model", ["paper", "wnl", "newton", "evolve-1d"])
def test_no_clustering_length_refuses_the_1d_models(model: str) -> None:
    """At alpha 0.3 (disks) kappa* < mu*: the HCS's longitudinal mode grows at every
    wave number (checked here on the linear spectrum), so no box holds a 1D shear state
    and the 1D models refuse, saying why."""
    from ns_granular.core.theory import longitudinal_growth_rates

    scene = Scene(0.3, 2, L_over_Lc=1.3)
    assert scene.clusters_at_every_length
    for k in (0.05, 0.5, 5.0, 50.0):
        assert longitudinal_growth_rates(k, 0.3, 2)[0].real > 0
    with pytest.raises(
        SolveRefused, match=r"kappa\* = 2.823 <= mu\* = 2.98 .*no clustering length"
    ):
        solve(scene, model=model)
    assert not Scene(0.5, 2, L_over_Lc=1.05).clusters_at_every_length


#: The issue's three scenes, and the DSMC's A_n at the Fig. 1 box (one seed, accurate
#: defaults: the most complete description there).
THREE_SCENES = {
    "fig1": FIG1,
    "alpha0.9_R1.3": Scene(0.9, 2, L_over_Lc=1.3),
    "alpha0.99_R1.05": Scene(0.99, 2, L_over_Lc=1.05),
}
FIG1_DSMC_A_N = (0.0677, 0.0010)


@pytest.mark.parametrize("name", sorted(THREE_SCENES))
def test_auto_never_exceeds_rtol_on_the_three_scenes(name: str) -> None:
    """``auto`` at rtol 0.3 down to 1e-3 (DSMC excluded by a 20 s budget): whatever it
    picks is within rtol of Newton on 41 points, and at the Fig. 1 box also of the DSMC
    (within two DSMC errors); a refusal is never a wrong answer.  Each scene gets at
    least one answer."""
    scene = THREE_SCENES[name]
    exact_ns = solve_steady(SteadyConfig(scene, grid=41)).values["A_n"]
    answered = 0
    for rtol in (0.3, 0.1, 1e-2, 1e-3):
        try:
            r = solve(scene, rtol=rtol, observables=("A_n",), budget_s=20)
        except SolveRefused:
            continue
        answered += 1
        value = r.values["A_n"]
        assert abs(value - exact_ns) <= rtol * abs(value), (rtol, r.model)
        if name == "fig1":
            dsmc, sem = FIG1_DSMC_A_N
            assert abs(value - dsmc) <= rtol * abs(value) + 2 * sem, (rtol, r.model)
    assert answered >= 1


@pytest.mark.parametrize("coefficients", ["granular", "elastic"])
def test_time_integration_is_given_time_near_threshold(coefficients: str) -> None:
    """Near threshold the shear mode grows at sigma = zeta* (1 - (L_c/L)^2), since
    eta* k_c^2 / 2 = zeta* defines L_c, with the scene's own coefficients (the elastic
    set's eta* = 1 moves L_c): solve gives the integration 20 growth times (a floor of
    the default s_max far above threshold)."""
    from ns_granular.app.solve import EVOLVE_GROWTH_TIMES, evolve_s_max
    from ns_granular.navier_stokes.evolve import S_MAX

    R = 1.001
    near = Scene(0.7, 2, L_over_Lc=R, coefficients=coefficients)
    sigma = near.transport.zeta_star * (1 - 1 / R**2)
    assert evolve_s_max(near) == pytest.approx(EVOLVE_GROWTH_TIMES / sigma, rel=1e-9)
    assert evolve_s_max(near) > 5 * S_MAX
    assert evolve_s_max(FIG1) == S_MAX


@pytest.mark.slow
def test_evolve_reaches_the_state_next_to_threshold() -> None:
    """alpha 0.7 at L/L_c 1.001 (sigma 5e-4): time integration reaches Newton's state
    within its own error estimate (it used to stop at s_max 5000)."""
    scene = Scene(0.7, 2, L_over_Lc=1.001)
    r = solve(scene, model="evolve-1d", fidelity="fast", observables=("A_n",))
    newton = solve_steady(SteadyConfig(scene, grid=41)).values["A_n"]
    assert abs(r.values["A_n"] - newton) <= r.errors["A_n"]


def test_dsmc_answer_is_corrected_to_the_boltzmann_limit() -> None:
    """Inside the correction table the DSMC's answer is the production value over
    1 + b, its error the standard error over 1 + b plus the correction's bound;
    outside it the value stays and the bias bound is added."""
    from ns_granular.app.solve import dsmc_answer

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


def test_an_interrupt_is_never_a_refusal(monkeypatch, capsys) -> None:
    """Ctrl-C inside a model stops solve (and the ladder) and the CLI exits 130; it is
    not a failed model that a costlier one replaces."""
    import ns_granular.app.solve as solve_module
    from ns_granular.app.cli import main
    from ns_granular.core.interrupts import RunInterrupted

    tried = []

    def interrupted(name, *args, **kwargs):
        tried.append(name)
        raise RunInterrupted("stopped by signal 2", checkpoint=None, tau=math.nan)

    monkeypatch.setattr(solve_module, "_run", interrupted)
    scene = Scene(0.95, 2, L_over_Lc=1.2)
    with pytest.raises(RunInterrupted):
        solve_module.solve(scene, model="kinetic")
    tried.clear()
    with pytest.raises(RunInterrupted):
        solve_module.solve(scene, rtol=1e-3, observables=("A_n",))
    assert len(tried) == 1, tried  # the first model that ran; the ladder stopped there
    assert main(["solve", "--model", "kinetic", "--L-over-Lc", "1.2"]) == 130
    assert "interrupted" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["paper", "wnl"])
def test_the_theories_honour_the_scene_coefficients(name: str) -> None:
    """With the BGK set the theories give the BGK values (A_n about 0.150 at alpha 0.8,
    not the hard-particle 0.093), and their model error, measured with the hard-particle
    set, is unknown there."""
    from ns_granular.core.theory import free_shear_state, weakly_nonlinear_shear_state

    fn = free_shear_state if name == "paper" else weakly_nonlinear_shear_state
    bgk = solve(Scene(0.8, 2, L_over_Lc=1.2, coefficients="bgk"), model=name)
    granular = solve(Scene(0.8, 2, L_over_Lc=1.2), model=name)
    assert bgk.values["A_n"] == pytest.approx(fn(0.8, 2, L_over_Lc=1.2, model="bgk").A, rel=1e-12)
    assert bgk.values["A_n"] > 1.3 * granular.values["A_n"]
    assert math.isnan(bgk.model_error("A_n")) and math.isfinite(granular.model_error("A_n"))
