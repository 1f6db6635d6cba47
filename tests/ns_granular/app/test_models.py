"""The Model interface and its registry: a model registered by a test is run by
``solve`` and the sweeps like the project's own, and every model honours its scene."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import pytest
import xarray as xr

from ns_granular.app.models import MODELS, get_model, registered
from ns_granular.app.solve import SolveRefused, solve
from ns_granular.app.sweep import SweepConfig, run_sweep
from ns_granular.core.model import QUIET, Model, Request, RunControl
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene
from ns_granular.core.status import STATUS_FAILED, STATUS_SUCCESS

FIG1 = Scene(0.95, 2, L=39.0)


@dataclass(frozen=True)
class ToyConfig:
    scene: Scene
    factor: float = 1.0


class Toy(Model):
    """The weakly nonlinear theory times a factor, with a stated model error: a model
    written from the user guide's example."""

    name = "toy"
    equations = "toy"
    options = ("factor",)
    one_dimensional = False  # no 1D threshold: the failure below is its own

    def configure(self, scene: Scene, request: Request) -> ToyConfig:
        self.check_options(request)
        return ToyConfig(scene, **request.option_dict)

    def cost_s(self, config: ToyConfig) -> float:
        return 1.0

    def run(self, config: ToyConfig, control: RunControl = QUIET) -> RunResult:
        t0 = time.perf_counter()
        try:
            th = config.scene.theory("wnl")
        except ValueError as err:
            values, status, message = {}, STATUS_FAILED, str(err)
        else:
            values = {"A_n": config.factor * th.A, "A_T": config.factor * th.A}
            values.update(omega_tilde=th.omega_tilde, cooling_ratio=th.cooling_ratio)
            values["energy_ratio"] = th.energy_ratio
            status, message = STATUS_SUCCESS, "toy"
        return RunResult(
            scene=config.scene,
            config=config,
            status=status,
            message=message,
            values=values,
            errors=dict.fromkeys(values, 0.0),
            wall_s=time.perf_counter() - t0,
            cost={},
            dataset=xr.Dataset(),
        )

    def model_error(self, result: RunResult, observable: str) -> float:
        return 1e-4 * abs(result.values[observable])


def test_a_registered_model_is_run_by_solve_and_the_sweeps(tmp_path) -> None:
    """Registered last (the costliest), the toy answers an rtol that no cheaper model
    meets within a budget that excludes the DSMC, with its options; a sweep runs it;
    unregistered, it is unknown again."""
    with registered(Toy()):
        assert list(MODELS)[-1] == "toy"
        r = solve(FIG1, rtol=1e-3, observables=("A_n",), budget_s=5)
        assert r.model == "toy"
        assert r.model_errors["A_n"] == pytest.approx(1e-4 * r.values["A_n"])
        doubled = solve(FIG1, model="toy", options={"factor": 2.0})
        assert doubled.values["A_n"] == pytest.approx(2 * r.values["A_n"], rel=1e-12)
        with pytest.raises(ValueError, match=r"model 'toy' has no option \['grid'\]"):
            solve(FIG1, model="toy", options={"grid": 9})
        ds = run_sweep(SweepConfig("toy", (0.9, 0.95), (1.1,)), tmp_path, scheduler="serial")
        assert ds["A_n_mean"].shape == (2, 1) and bool((ds["A_n_error"] == 0).all())
        with pytest.raises(ValueError, match="registered already"), registered(Toy()):
            pass
    assert "toy" not in MODELS
    with pytest.raises(ValueError, match=r"unknown model 'toy'; registered: \["):
        solve(FIG1, model="toy")


def test_a_failing_model_is_passed_over_with_its_reason() -> None:
    """A computational failure is a result with a negative status, never a raise: solve
    records it and moves on; here the theory's own range (B >= 4) ends the toy."""
    with registered(Toy()):
        scene = Scene(0.2, 2, L_over_Lc=1.1)
        res = get_model("toy").run(get_model("toy").configure(scene, Request()))
        assert res.status == STATUS_FAILED and not res.success and res.values == {}
        with pytest.raises(SolveRefused, match=r"toy: failed: "):
            solve(scene, model="toy")


#: Scenes that differ from the default in one physical respect each.
VARIANTS = {
    "coefficients": Scene(0.8, 2, L_over_Lc=1.2, coefficients="bgk"),
    "dim": Scene(0.9, 3, L_over_Lc=1.2),
    "box": Scene(0.9, 2, L_over_Lc=1.05),
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
@pytest.mark.parametrize("name", list(MODELS))
def test_every_model_configures_the_whole_scene(name: str, variant: str) -> None:
    """Each model either refuses the scene, saying why, or configures it whole: its
    coefficient set, its dimension and its box reach the kernels from its configuration."""
    scene = VARIANTS[variant]
    model = get_model(name)
    refusal = model.refusal(scene, Request())
    if refusal is not None:
        assert len(refusal) > 20  # a reason, not a code
        return
    config = model.configure(scene, Request())
    assert config.scene == scene
    assert config.scene.coefficients == scene.coefficients
    assert math.isfinite(model.cost_s(config))


@pytest.mark.parametrize("name", ["paper", "wnl", "newton"])
def test_the_cheap_models_answer_with_the_scene_coefficients(name: str) -> None:
    """The BGK set moves L_c and the amplitude: at alpha 0.8, L/L_c 1.2 the theories and
    Newton give A_n about 0.15 with it, against 0.093 with the hard-particle set, and
    no model error (measured with the hard-particle set only)."""
    bgk = solve(VARIANTS["coefficients"], model=name, observables=("A_n",))
    granular = solve(Scene(0.8, 2, L_over_Lc=1.2), model=name, observables=("A_n",))
    assert bgk.values["A_n"] > 1.3 * granular.values["A_n"]
    assert math.isnan(bgk.model_error("A_n"))


def test_the_user_guide_example_runs(capsys) -> None:
    """The worked example of docs/models.md, run as written: its model answers with its
    option (twice the weakly nonlinear amplitude) and is gone after the block."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[3] / "docs" / "models.md").read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(code, "docs/models.md", "exec"), {})
    printed = capsys.readouterr().out
    wnl = FIG1.theory("wnl").A
    assert f"'A_n': {2 * wnl!r}" in printed.replace("np.float64(", "").replace(")", "")
    assert "scaled" not in MODELS
