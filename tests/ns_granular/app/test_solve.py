"""`solve`: the cheapest model whose measured error meets rtol, and honest refusals."""

from __future__ import annotations

import json
import math
import re

import pytest

from ns_granular.app.cli import main
from ns_granular.app.solve import SolveRefused, solve
from ns_granular.core.accuracy import ns_model_error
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
    nothing qualifies within half a minute (the Boltzmann equation needs more)."""
    with pytest.raises(SolveRefused, match=r"newton: A_T error 0.51 > rtol 0.01") as refused:
        solve(FIG1, rtol=1e-2, observables=("A_T",), budget_s=30)
    assert re.search(r"boltzmann: needs about \d+ s, over the 30 s budget", str(refused.value))


@pytest.mark.slow
@pytest.mark.parametrize("key", ["A_T", "omega_tilde"])
def test_boltzmann_answers_beyond_navier_stokes_and_shakhov(key: str) -> None:
    """omega~ and A_T at 1e-2 at (0.95, 1.2): Navier-Stokes and the Shakhov model miss the
    DSMC by more; the Boltzmann equation answers, before the DSMC."""
    r = solve(Scene(0.95, 2, L_over_Lc=1.2), rtol=1e-2, observables=(key,))
    assert r.model == "boltzmann", r.why
    assert r.model_errors[key] == 0.0 and r.errors[key] < 1e-2 * abs(r.values[key])


def test_unknown_model_error_is_never_chosen_for_rtol() -> None:
    scene = Scene(0.8, 2, L_over_Lc=1.3)  # no DSMC point at alpha 0.8
    assert math.isnan(ns_model_error(scene, "A_n"))
    with pytest.raises(SolveRefused, match="unknown here"):
        solve(scene, rtol=1e-3)
    # without rtol the default model answers, and says its model error is unknown
    r = solve(scene, model="newton")
    assert math.isnan(r.model_errors["A_n"]) and r.errors["A_n"] < 1e-4 * r.values["A_n"]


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


@pytest.mark.filterwarnings("ignore:the expected mean collision")
def test_dsmc_answers_with_its_numerical_error() -> None:
    """A cheap box (alpha 0.7) at the fast fidelity: the DSMC answers, its model error
    is zero (the most complete description), its numerical error holds the standard
    error plus the calibrated bias, and it shows A_T > A_n, which no NS model does."""
    res = solve(
        Scene(0.7, 2, L_over_Lc=1.3), model="dsmc", fidelity="fast", observables=("A_n", "A_T")
    )
    assert res.model == "dsmc"
    bias = res.inner.config.shear.dsmc.cell_size  # the run used the fidelity's cells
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
        ("paper", {"grid": 9}, r"model 'paper' has no option \['grid'\]; its options are none"),
        ("newton", {"s_max": 10.0}, r"no option \['s_max'\]; its options are scheme, grid"),
    ],
)
def test_bad_model_options_are_refused(model: str, options: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        solve(FIG1, model=model, options=options)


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


@pytest.mark.slow
def test_evolve_reaches_the_state_next_to_threshold() -> None:
    """alpha 0.7 at L/L_c 1.001 (sigma 5e-4): time integration reaches Newton's state
    within its own error estimate (it used to stop at s_max 5000)."""
    scene = Scene(0.7, 2, L_over_Lc=1.001)
    r = solve(scene, model="evolve-1d", fidelity="fast", observables=("A_n",))
    newton = solve_steady(SteadyConfig(scene, grid=41)).values["A_n"]
    assert abs(r.values["A_n"] - newton) <= r.errors["A_n"]


def test_an_interrupt_is_never_a_refusal(monkeypatch, capsys) -> None:
    """Ctrl-C inside a model stops solve (and the ladder) and the CLI exits 130; it is
    not a failed model that a costlier one replaces."""
    from ns_granular.app.cli import main
    from ns_granular.app.models import MODELS
    from ns_granular.core.interrupts import RunInterrupted

    tried = []

    def interrupted(name):
        def run(config, control=None):
            tried.append(name)
            raise RunInterrupted("stopped by signal 2", checkpoint=None, tau=math.nan)

        return run

    for name, model in MODELS.items():
        monkeypatch.setattr(model, "run", interrupted(name))
    scene = Scene(0.95, 2, L_over_Lc=1.2)
    with pytest.raises(RunInterrupted):
        solve(scene, model="kinetic")
    tried.clear()
    with pytest.raises(RunInterrupted):
        solve(scene, rtol=1e-3, observables=("A_n",))
    assert tried == ["paper"], tried  # the first model that ran; the ladder stopped there
    assert main(["solve", "--model", "kinetic", "--L-over-Lc", "1.2"]) == 130
    assert "interrupted" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["paper", "wnl"])
def test_the_theories_honour_the_scene_coefficients(name: str) -> None:
    """With the BGK set the theories give the BGK values (A_n about 0.150 at alpha 0.8,
    not the hard-particle 0.093), and their model error, measured with the hard-particle
    set, is unknown there."""
    from ns_granular.core.theory import weakly_nonlinear_shear_state

    fn = free_shear_state if name == "paper" else weakly_nonlinear_shear_state
    bgk = solve(Scene(0.8, 2, L_over_Lc=1.2, coefficients="bgk"), model=name)
    granular = solve(Scene(0.8, 2, L_over_Lc=1.2), model=name)
    assert bgk.values["A_n"] == pytest.approx(fn(0.8, 2, L_over_Lc=1.2, model="bgk").A, rel=1e-12)
    assert bgk.values["A_n"] > 1.3 * granular.values["A_n"]
    assert math.isnan(bgk.model_error("A_n")) and math.isfinite(granular.model_error("A_n"))


def test_the_1d_models_refuse_past_the_2d_stability_boundary() -> None:
    """At alpha 0.95 the 1D shear state is unstable in 2D from L/L_c 1.568: the 1D
    models refuse at 1.6 (they answered up to the HCS threshold 1.91), the 2D models
    may still be asked; below the boundary, and outside the computed alphas, the 1D
    models answer as before."""
    from ns_granular.app.models import get_model
    from ns_granular.core.accuracy import stability_ratio
    from ns_granular.core.model import Request

    past = Scene(0.95, 2, L_over_Lc=1.6)
    assert 1.56 < stability_ratio(past) < 1.568
    with pytest.raises(SolveRefused, match=r"unstable in 2D \(an oscillatory mode"):
        solve(past, model="newton")
    assert get_model("evolve-2d").refusal(past, Request()) is None
    assert solve(Scene(0.95, 2, L_over_Lc=1.5), model="newton").success
    # between tabulated alphas the smaller neighbour's boundary
    assert stability_ratio(Scene(0.96, 2, L_over_Lc=1.5)) < 1.54
    assert stability_ratio(Scene(0.5, 2, L_over_Lc=1.5)) is None
    assert stability_ratio(Scene(0.95, 3, L_over_Lc=1.5)) is None
