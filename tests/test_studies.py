"""Smoke test: every study runs its compute and plot steps on tiny parameters."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from dsmc.core import COLLISION_SCHEMES
from ns_granular.core.io import read_dataset
from study_loader import load_study as _load

DATA = Path(__file__).resolve().parents[1] / "docs" / "data"


def test_fig1_study(tmp_path: Path) -> None:
    study = _load("fig1_velocity_field")
    nc, png = tmp_path / "fig1.nc", tmp_path / "fig1.png"
    study.main(["compute", "--grid", "15", "--s-max", "150", "--out", str(nc)])
    study.main(["plot", str(nc), "--png", str(png)])
    assert png.stat().st_size > 1000


@pytest.mark.filterwarnings(
    "ignore:the expected mean collision"
)  # coarse cells on purpose: a smoke test
def test_dsmc_viscosity_study(tmp_path: Path) -> None:
    study = _load("dsmc_viscosity")
    nc, png = tmp_path / "v.nc", tmp_path / "v.png"
    study.main(
        [
            "compute",
            "--cells",
            "1.0",
            "0.7",
            "--dts",
            "0.15",
            "0.3",
            "--seeds",
            "2",
            "--tau",
            "12",
            "--out",
            str(nc),
        ]
    )
    study.main(["plot", str(nc), "--png", str(png)])
    assert png.stat().st_size > 1000


#: Fitted coefficients recovered from exact synthetic points: round-off of a
#: well-conditioned 4-parameter least-squares problem.
FIT_RTOL = 1e-9


def test_viscosity_precise_fit_and_cheapest_setting() -> None:
    """The precise fit recovers a known eta(dx, dt, per cell), and the cheapest setting
    at the budget is the minimum of a brute-force scan along the budget's curve."""
    study = _load("dsmc_viscosity")
    eta0, a, b, c = 1.02, 0.13, 0.2, 0.003
    settings = [(0.25, 0.15, 30), (0.15, 0.075, 30), (0.25, 0.15, 10), (0.15, 0.075, 10),
                (0.15, 0.15, 10), (0.25, 0.075, 10)]  # fmt: skip
    points = [
        study.Precise(x, t, n, eta0 + a * x**2 + b * t**2 + c * (n == 30), 1e-3, 1, 1.0)
        for x, t, n in settings
    ]
    fit = study.fit_precise(points)
    np.testing.assert_allclose(fit.coef, [eta0, a, b, c], rtol=FIT_RTOL)
    assert fit.chi2 < 1e-12
    bias, _ = fit.bias(0.15, 0.075)
    assert bias == pytest.approx((a * 0.15**2 + b * 0.075**2) / eta0, rel=FIT_RTOL)
    cell, dt = study.cheapest(fit, 0.005)
    assert a * cell**2 + b * dt**2 == pytest.approx(0.005 * eta0, rel=FIT_RTOL)
    # along the curve a dx^2 + b dt^2 = budget eta_0, the work dx^-2 / dt is least there
    x = np.linspace(0.01, 0.999, 20001) * math.sqrt(0.005 * eta0 / a)
    t = np.sqrt((0.005 * eta0 - a * x**2) / b)
    best = int(np.argmin(study.work(x, t, 1)))
    assert cell == pytest.approx(x[best], rel=1e-3)
    with pytest.raises(ValueError, match="more than 4 settings"):
        study.fit_precise(points[:4])


def test_viscosity_add_and_precise(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Filing a run adds it to its setting's pool (stored data, no DSMC run)."""
    study = _load("dsmc_viscosity")
    data = tmp_path / "v.json"
    data.write_text(DATA.joinpath("viscosity_per_cell.json").read_text())
    first = json.loads(data.read_text())["runs"][0]["result"]
    result = tmp_path / "r.json"
    result.write_text(json.dumps({**first, "eta_eff": first["eta_eff"] + 0.01}))
    before = {(p.cell, p.dt, p.per_cell, p.rounding): p
              for p in study.pooled(json.loads(data.read_text()))}  # fmt: skip
    study.main(["add", str(data), str(result), "--command", "a test"])
    study.main(["precise", str(data), "--write"])
    stored = json.loads(data.read_text())
    after = {(p.cell, p.dt, p.per_cell, p.rounding): p for p in study.pooled(stored)}
    key = (first["cell_size"], first["dt"], 30.0, "carry")  # filed before it was recorded
    assert after[key].seeds == before[key].seeds + first["seeds"]
    assert after[key].eta > before[key].eta
    assert stored["runs"][-1]["command"] == "a test"
    assert stored["fit"]["dof"] == sum(k[3] == study.FIT_ROUNDING for k in after) - 4
    assert "cheapest at 0.5%" in capsys.readouterr().out
    with pytest.raises(ValueError, match="already filed"):
        study.main(["add", str(data), str(result), "--command", "a test"])
    # a run of the other rounding is its own point, beside the carrying one
    result.write_text(json.dumps({**first, "rounding": "random"}))
    study.main(["add", str(data), str(result), "--command", "random rounding"])
    both = {
        (p.cell, p.dt, p.per_cell, p.rounding): p
        for p in study.pooled(json.loads(data.read_text()))
    }
    assert both[key] == after[key]
    assert both[(*key[:3], "random")].seeds == first["seeds"]


def test_branch_study(tmp_path: Path) -> None:
    study = _load("fig_branch")
    nc, png = tmp_path / "b.nc", tmp_path / "b.png"
    study.main(
        ["compute", "--grid", "15", "--to", "1.3", "--alphas", "0.95", "0.9", "--out", str(nc)]
    )
    study.main(["plot", str(nc), "--png", str(png)])
    assert png.stat().st_size > 1000


def test_dsmc_shear_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    study = _load("dsmc_shear_state")
    nc, png = tmp_path / "s.nc", tmp_path / "s.png"
    study.main(["compute", "--coarse", "--tau", "15", "--L", "8", "--bins", "8", "--out", str(nc)])
    study.main(["plot", str(nc), "--png", str(png)])
    assert png.stat().st_size > 1000
    assert "omega_tilde" in capsys.readouterr().out


@pytest.mark.filterwarnings("ignore:the expected mean collision")  # coarse on purpose
def test_dsmc_collision_schemes_study_resumes(tmp_path: Path, capsys) -> None:
    """The quick study writes one row per scheme; a second call skips finished rows."""
    study = _load("dsmc_collision_schemes")
    nc = tmp_path / "cs.nc"
    study.main(["compute", "--quick", "--out", str(nc)])
    first = read_dataset(nc)
    assert sorted(first["scheme"].values) == sorted(COLLISION_SCHEMES)
    study.main(["compute", "--quick", "--out", str(nc)])
    assert read_dataset(nc).sizes["run"] == first.sizes["run"]
    assert "nearest" in capsys.readouterr().out


def test_model_error_study(tmp_path: Path) -> None:
    study = _load("model_error")
    nc = tmp_path / "me.nc"
    study.main(["compute", "--quick", "--out", str(nc)])
    from ns_granular.core.io import read_dataset

    ds = read_dataset(nc)
    assert ds["relative_error"].sel(theory="paper", observable="A_n").notnull().all()


def test_fig4_7_dsmc_study(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Compute (a quick DSMC sweep), merge with the NS and theory models, plot, table,
    calibrate (its speeds timed in the quick sweep's cheap box)."""
    study = _load("fig4_7_dsmc")
    monkeypatch.setattr(study, "SPEED_SCENE", {"alpha": 0.7, "dim": 2, "L_over_Lc": 1.3})
    # one timed discretisation: the accurate fidelity's is 4.5 times the particles
    accurate = {**study.FIDELITIES["default"], "seeds": 4}
    monkeypatch.setitem(study.FIDELITIES, "accurate", accurate)
    d, merged, figs = tmp_path / "sweep", tmp_path / "merged.nc", tmp_path / "figs"
    study.main(["compute", "--quick", "--seeds", "2", "--scheduler", "serial", "--dir", str(d)])
    study.main(["merge", "--dir", str(d), "--out", str(merged)])
    corrected = tmp_path / "corrected.nc"
    # no Boltzmann limit at alpha 0.7: the points keep the production value and its bound
    study.main(["correct", "--data", str(merged), "--out", str(corrected)])
    assert not read_dataset(corrected)["dsmc_A_n_to_limit"].any()
    study.main(["plot", "--data", str(corrected), "--out", str(figs)])
    assert len(list(figs.glob("fig*.png"))) == 5  # Figs. 4-7 and their panel set
    study.main(["table", "--data", str(corrected)])
    study.main(["lc", "--data", str(corrected), "--fit-max", "1.5"])
    me = tmp_path / "me.json"
    study.main(["model-error", "--data", str(corrected), "--out", str(me)])
    points = json.loads(me.read_text())["points"]
    cal = tmp_path / "cal.json"
    timing = ["--speed-tau", "10", "--repeats", "1"]
    members = ["--members", str(d / "members"), "--data", str(corrected)]
    study.main(["calibrate", *members, "--out", str(cal), *timing])
    fidelities = json.loads(cal.read_text())["fidelities"]
    assert all(f["particle_steps_per_s"] > 1e5 for f in fidelities.values())
    study.main(["speed", "--out", str(cal), *timing])
    assert json.loads(cal.read_text())["fidelities"].keys() == fidelities.keys()
    assert {p["L_over_Lc"] for p in points if p["alpha"] == 0.7} == {1.3, 1.4}
    out = capsys.readouterr().out
    assert "| 0.7 | 1.3 | 2 |" in out
    assert "none (bias bound)" in out
    assert "(at L/L_c,eff)" in out
    assert re.search(r"\| 0\.7 \| [0-9.]+ \+- [0-9.]+ \| [0-9.]+ \| 1\.3 \|", out)


def test_boltzmann_correction_recovers_a_known_bias() -> None:
    """Limit points made from b = m(alpha) + sigma w with known numbers (five points,
    one of them a check of the model): the fit returns sigma and every m, the corrected
    bias anywhere, and bounds that are two standard errors where measured."""
    study = _load("fig4_7_dsmc")
    m = {0.9: {"A_n": 0.02, "omega_tilde": 0.01}, 0.95: {"A_n": 0.015, "omega_tilde": 0.004}}
    sigma, error = 0.003, 0.002
    points = [(0.9, 1.2), (0.95, 1.1), (0.95, 1.2), (0.95, 1.5)]
    slope = {"A_n": lambda r: r / (r - 1), "omega_tilde": lambda r: r / (2 * (r - 1))}
    slopes = {(a, r): {k: f(r) for k, f in slope.items()} for a in m for r in (1.1, 1.2, 1.5)}
    limits = [
        {
            "alpha": a,
            "L_over_Lc": r,
            **{
                k: {
                    "limit": 2.0,
                    "limit_error": 0.01,
                    "production_bias": 2.0 * (m[a][k] + sigma * slopes[(a, r)][k]),
                    "production_bias_error": 2.0 * error,
                }
                for k in slope
            },
        }
        for a, r in points
    ]
    shift = study.lc_shift(limits, slopes)
    assert shift[0] == pytest.approx(sigma, rel=1e-12)
    # the shift rests on alpha 0.95's three L/L_c: var = e^2 / sum (w - mean w)^2
    w = np.array([slopes[(0.95, r)]["A_n"] for r in (1.1, 1.2, 1.5)])
    assert shift[1] == pytest.approx(error**2 / np.sum((w - w.mean()) ** 2), rel=1e-12)
    for key in slope:
        model = study.fit_correction(limits, slopes, key, shift)
        assert model["chi2"] == pytest.approx(0.0, abs=1e-20)
        for a in m:
            b, bound = study.correction_at(model, a, 1.5, slopes)
            assert b == pytest.approx(m[a][key] + sigma * slopes[(a, 1.5)][key], rel=1e-12)
        b, bound = study.correction_at(model, 0.9, 1.2, slopes)  # measured, no shape term
        assert bound == pytest.approx(2 * error, rel=1e-12)


@pytest.mark.slow
def test_normal_stress_closure_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The closure study on a quick branch and a quick DSMC sweep's members."""
    sweep = _load("fig4_7_dsmc")
    d, merged = tmp_path / "sweep", tmp_path / "merged.nc"
    sweep.main(["compute", "--quick", "--seeds", "1", "--scheduler", "serial", "--dir", str(d)])
    sweep.main(["merge", "--dir", str(d), "--out", str(merged)])
    study = _load("normal_stress_closure")
    b, ds = tmp_path / "branch.nc", tmp_path / "dsmc.nc"
    study.main(["branch", "--quick", "--out", str(b)])
    study.main(["dsmc", "--members", str(d / "members"), "--out", str(ds)])
    study.main(["plot", "--branch", str(b), "--sweep", str(merged), "--out", str(tmp_path)])
    assert (tmp_path / "normal_stress_A_T.png").stat().st_size > 1000
    study.main(["table", "--branch", str(b), "--dsmc", str(ds)])
    assert "| 0.7 | 1.3 |" in capsys.readouterr().out


@pytest.mark.slow
def test_dsmc_shear_convergence_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    study = _load("dsmc_shear_convergence")
    study.main(["compute", "--quick", "--root", str(tmp_path)])
    study.main(["table", "--alpha", "0.7", "--ratios", "1.3", "--root", str(tmp_path)])
    out = capsys.readouterr().out
    assert "dt_0.05" in out and "sigma" in out


def test_extremes_matrix_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The quick matrix: every cell a result with a finite error, a refusal or a
    diagnosed failure; no defect."""
    study = _load("extremes_matrix")
    nc = tmp_path / "x.nc"
    study.main(["compute", "--quick", "--out", str(nc)])
    from ns_granular.core.io import read_dataset

    ds = read_dataset(nc)
    assert set(ds["outcome"].values.ravel()) <= {"result", "refused", "failed"}
    assert (ds["outcome"].sel(L_over_Lc=0.95) == "refused").all()
    assert (ds["outcome"].sel(alpha=0.95, L_over_Lc=1.3) == "result").all()
    study.main(["table", str(nc)])
    assert "| newton |" in capsys.readouterr().out


def test_speed_accuracy_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    study = _load("speed_accuracy")
    nc, png = tmp_path / "sa.nc", tmp_path / "sa.png"
    study.main(["compute", "--quick", "--out", str(nc)])
    assert "honest claims" in capsys.readouterr().out
    study.main(["plot", str(nc), "--png", str(png)])
    assert png.stat().st_size > 1000


@pytest.mark.filterwarnings("ignore:the expected mean collision")  # coarse on purpose
def test_dsmc_pair_correlation_study_resumes(tmp_path: Path, capsys) -> None:
    """The quick study writes a row per scheme and seed, skips them when called again,
    and reports the candidates' correlation next to the cooling bias."""
    study = _load("dsmc_pair_correlation")
    nc = tmp_path / "pc.nc"
    study.main(["compute", "--quick", "--out", str(nc)])
    first = read_dataset(nc)
    assert sorted(set(first["scheme"].values)) == ["cell", "nearest"]
    assert first["rho_by_distance"].dims == ("run", "distance_bin")
    study.main(["compute", "--quick", "--out", str(nc)])
    assert read_dataset(nc).sizes["run"] == first.sizes["run"]
    assert "| nearest | carry | 0.80 | 0.15 | 1.00 | 10 | 30 | 2 |" in capsys.readouterr().out


def test_kinetic_vs_dsmc_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """One short branch of one model against the committed DSMC sweep: plot, table and
    solve's model-error file."""
    study = _load("kinetic_vs_dsmc")
    d = tmp_path / "kinetic"
    study.main(["compute", "--out-dir", str(d), "--alpha", "0.9", "--models", "shakhov",
                "--ratios", "1.1"])  # fmt: skip
    study.main(["plot", "--data", str(d), "--out", str(tmp_path)])
    assert (tmp_path / "fig4_7_kinetic.png").stat().st_size > 10_000
    study.main(["table", "--data", str(d)])
    assert "| 0.9 | 1.1 |" in capsys.readouterr().out
    me = tmp_path / "me.json"
    study.main(["model-error", "--data", str(d), "--out", str(me)])
    assert {p["L_over_Lc"] for p in json.loads(me.read_text())["points"]} == {1.1}


def test_boltzmann_limit_fit_predicts_a_known_trend() -> None:
    """Members made from known coefficients (no noise): the fit returns the limit, and
    its predicted change between two settings outside the design is the coefficients'
    exact one, with an error that scales with the members' errors."""
    study = _load("dsmc_boltzmann_limit")
    coef = np.array([0.07, -0.02, -0.05, 0.04, -0.009])
    settings = [study.settings(n) for n in ("production", *study.DESIGN)]
    x = study.design_matrix(settings) @ coef

    def rows(stderr: float) -> list[dict]:
        return [{**s, "A_n": v, "A_n_stderr": stderr} for s, v in zip(settings, x, strict=True)]

    assert study.fit(rows(1e-4), "A_n")["limit"] == pytest.approx(coef[0], rel=1e-12)
    start = {"cell_size": 0.5, "dt": 0.15, "per_cell": 10.0}
    end = {**start, "per_cell": 50.0}
    x0, x1 = study.design_matrix([start, end])
    rel, err = study.predicted_change(rows(1e-4), "A_n", start, end)
    assert rel == pytest.approx((x1 - x0) @ coef / (x0 @ coef), rel=1e-10)
    _, err2 = study.predicted_change(rows(2e-4), "A_n", start, end)
    assert 0 < err and err2 == pytest.approx(2 * err, rel=1e-10)


@pytest.mark.slow  # reads every committed member twice (about 40 s)
def test_dsmc_boltzmann_limit_study_reads_its_members(capsys: pytest.CaptureFixture[str]) -> None:
    """The fit and its summary on the committed members (the compute step is the sweep's,
    tested there)."""
    study = _load("dsmc_boltzmann_limit")
    study.main(["table"])
    study.main(["summary"])
    study.main(["independent"])
    out = capsys.readouterr().out
    assert "| 0.95 | 1.2 | A_n |" in out
    assert "alpha 0.95, L/L_c 1.2:" in out and "NS - limit" in out
    assert re.search(r"\| 50 \| \d+ \| [+-]\d", out)  # against the 10-per-cell member


def test_dsmc_sbt_study(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Compute one SBT setting in a cheap box and set it against a limits file."""
    study = _load("dsmc_sbt")
    point = (0.7, 1.3)
    monkeypatch.setattr(study, "POINT", point)
    monkeypatch.setattr(study, "SBT", {"sbt_per_cell_5": (5.0, 0.1)})
    monkeypatch.setattr(study, "NTC", ())
    study.main(["compute", "--seeds", "1", "--root", str(tmp_path)])
    values = study.setting_values(tmp_path / "sbt_per_cell_5")
    assert values is not None and values["A_n"][2] == 1
    # a limits file of the same shape as the Boltzmann-limit study's
    limit = {k: {"limit": 1.01 * v[0], "limit_error": 0.01 * abs(v[0])} for k, v in values.items()}
    limits = tmp_path / "limits.json"
    limits.write_text(json.dumps({"points": [{"alpha": 0.7, "L_over_Lc": 1.3, **limit}]}))
    monkeypatch.setattr(study, "LIMITS", limits)
    study.main(["table", "--root", str(tmp_path)])
    assert re.search(r"\| sbt_per_cell_5 \| 5 \| 0\.1 \| 1 \| -1\.0% \(", capsys.readouterr().out)


@pytest.mark.filterwarnings("ignore:the expected mean collision")  # coarse cells: a smoke test
def test_vortex_residence_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A coarse seed from the symmetric vortex: both shear modes start equal (the
    exchange symmetry), and a rerun skips the finished seed."""
    study = _load("vortex_residence")
    argv = ["compute", "--seeds", "1", "--tau-max", "30", "--cell-size", "1.0"]
    study.main([*argv, "--dir", str(tmp_path)])
    seed = json.loads((tmp_path / "seed_0.json").read_text())
    assert seed["a_x"][0] == pytest.approx(seed["a_y"][0], rel=0.05)
    assert seed["settings"]["L_over_Lc"] == pytest.approx(1.205, rel=1e-3)
    study.main([*argv, "--dir", str(tmp_path)])  # finished: skipped
    study.main(["summary", "--dir", str(tmp_path)])
    assert json.loads(capsys.readouterr().out)["seeds"] == 1


@pytest.mark.filterwarnings("ignore:small-amplitude theory")
def test_shear_boundary_dsmc_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A short seed from the shear state starts at the noise floor of the band
    modulation; the committed seeds lie on the two sides of the Navier-Stokes boundary
    (L/L_c 1.568 at alpha 0.95): below it within a few times the noise (up to 6 at
    1.55, where the weakly damped mode amplifies it), above it 10 to 50 times."""
    study = _load("shear_boundary_dsmc")
    study.main(
        ["compute", "--ratio", "1.2", "--seeds", "1", "--tau-max", "10", "--dir", str(tmp_path)]
    )
    seed = json.loads((tmp_path / "R1.2_seed_0.json").read_text())
    assert seed["modulation"][0] < 3 * seed["noise_floor"]
    assert seed["settings"]["L_over_Lc"] == pytest.approx(1.2, rel=0.02)
    capsys.readouterr()
    study.main(["summary"])
    rows = json.loads(capsys.readouterr().out)
    below = [r["modulation_over_noise"] for r in rows if r["L_over_Lc"] < 1.568]
    above = [r["modulation_over_noise"] for r in rows if r["L_over_Lc"] > 1.568]
    assert len(below) >= 3 and len(above) >= 3
    assert max(below) < 7 < 9 < min(above)


@pytest.mark.filterwarnings("ignore:the expected mean collision")  # HCS: blind to cells
def test_boltzmann_hcs_study(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """One short DSMC seed at one alpha: its file has the table's shape; the committed
    table cools at alpha 0.9 as the first Sonine theory within 0.5%."""
    study = _load("boltzmann_hcs")
    monkeypatch.setattr(study, "ALPHAS", (0.9,))
    monkeypatch.setattr(study, "SEEDS", (1, 2))
    out = tmp_path / "hcs.json"
    study.main(["compute", "--out", str(out), "--tau", "25"])
    assert set(study.means(out)) == {"0.9"}
    study.main(["table"])
    table = json.loads(capsys.readouterr().out)
    assert table["0.9"]["dlnT_dtau"] == pytest.approx(-0.0944, rel=5e-3)


@pytest.mark.slow  # 20 s alone, 45 s beside another worker: the HCS needs 28 points
def test_boltzmann_linear_study(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A coarse velocity grid at alpha 0.95: the shear mode's rate at k -> 0 is the
    HCS's -beta/2 (the momentum is anti-damped at the cooling rate; the sponge at 4.5
    thermal speeds leaks 2e-3 of it on this grid, 5e-4 on 36 points, 6e-5 on 40), and its
    root lies within 2% of Navier-Stokes'."""
    study = _load("boltzmann_linear")
    monkeypatch.setattr(study, "ALPHAS", (0.95,))
    monkeypatch.setattr(study, "GRIDS", ((28, 8.0),))
    out = tmp_path / "linear.json"
    study.main(["compute", "--out", str(out)])
    (row,) = json.loads(out.read_text())["rows"]
    assert row["zeta"] == pytest.approx(row["minus_beta_over_2"], rel=5e-3)
    assert row["Lc_over_NS"] == pytest.approx(1.0, abs=0.02)


def test_boltzmann_linear_study_table(capsys: pytest.CaptureFixture[str]) -> None:
    """The committed linearisations (36 and 40 points) print and keep what the record
    says of them: the k -> 0 rate is -beta/2 to within the sponge's leak (5e-4 of the
    rate on 36 points: 5e-5 absolute), and L_c lies within 1% of Navier-Stokes'."""
    study = _load("boltzmann_linear")
    study.main(["table"])
    rows = json.loads(capsys.readouterr().out)
    assert {r["alpha"] for r in rows} == {1.0, 0.95, 0.9}
    for r in rows:
        assert abs(r["zeta"] - r["minus_beta_over_2"]) < 5e-5
        if "Lc_over_NS" in r:
            assert r["Lc_over_NS"] == pytest.approx(1.0, abs=0.01)


def test_vortex_escape_ns_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two epsilons a decade apart on the coarse grid: the escape time grows by
    ln(10)/lambda with a rate a few times the HCS shear mode's (a saddle), and the
    comparison with the committed DSMC seeds runs."""
    study = _load("vortex_escape_ns")
    out = tmp_path / "escape.json"
    study.main(["compute", "--out", str(out), "--grids", "15", "--epsilons", "1e-2", "1e-3"])
    data = json.loads(out.read_text())
    assert 2 < data["rate"] / data["hcs_shear_rate"] < 8
    s1, s2 = data["grids"]["15"]["escape_s"]
    assert s2 - s1 == pytest.approx(math.log(10) / data["rate"], rel=1e-9)
    capsys.readouterr()
    study.main(["compare", "--data", str(out)])
    assert json.loads(capsys.readouterr().out)["dsmc_seeds"] == 16
    study.main(["plot", "--data", str(out), "--png", str(tmp_path / "escape.png")])
    assert (tmp_path / "escape.png").stat().st_size > 0


def test_shear_stability_2d_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """On a coarse grid: the 1D shear state is a steady state of the 2D equations to
    round-off, with two neutral modes; the square box is stable at L/L_c 1.2, unstable
    by 1.8 through an oscillatory mode along the bands, the boundary between; a box
    twice as long is unstable from the first box on, through a real mode with a large
    share of the other shear mode (u_x uniform across the bands).
    The map and the figure are drawn from tiny inputs."""
    study = _load("shear_stability_2d")
    out, growth, png = tmp_path / "stability.json", tmp_path / "map.nc", tmp_path / "fig.png"
    argv = ["compute", "--out", str(out), "--alphas", "0.95", "--grids", "11"]
    aspects = ["--aspects", "2.0", "--aspect-ratios", "1.1", "1.5"]
    study.main([*argv, "--ratios", "1.2", "1.8", "--ratio-tol", "0.2", *aspects])
    data = json.loads(out.read_text())
    (row,), (long,) = data["rows"], data["aspect_rows"]
    low, high = row["scan"]
    assert low["residual_2d"] < 1e-10 and low["neutral"] == 2
    assert low["leading_real"] < 0 < high["leading_real"]
    assert 1.2 < row["boundary"] < 1.8 and row["mode"]["m"] == 1 and row["mode"]["frequency"] > 0
    assert long["unstable_from_first"] and long["boundary"] is None
    assert long["mode"]["other_shear_share"] > 0.25 and long["mode"]["frequency"] < 1e-6
    study.main(["table", "--data", str(out)])
    assert "0.95" in capsys.readouterr().out
    study.main(
        ["map", "--out", str(growth), "--ratios", "1.2", "1.8", "--qs", "0.5", "1", "--grid", "11"]
    )
    ds = study.read_dataset(growth)
    assert (
        ds["growth"].sel(L_over_Lc=1.2, q_over_k=0.5)
        > 0
        > ds["growth"].sel(L_over_Lc=1.2, q_over_k=1.0)
    )
    study.main(["plot", "--data", str(out), "--map", str(growth), "--png", str(png)])
    assert png.stat().st_size > 0


def test_vortex_state_2d_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """On a coarse grid Newton converges quadratically to the symmetric two-vortex
    state, a saddle with one unstable mode, antisymmetric under the exchange, whose rate
    is the escape rate of the vortex (0.064 per s on the fine grids)."""
    study = _load("vortex_state_2d")
    out, fields, png = tmp_path / "vortex.json", tmp_path / "fields.nc", tmp_path / "states.png"
    study.main(["compute", "--out", str(out), "--grids", "11", "--fields", str(fields)])
    study.main(["plot", "--fields", str(fields), "--png", str(png)])
    assert png.stat().st_size > 0
    (row,) = json.loads(out.read_text())["rows"]
    assert row["residual_history"][-1] < 1e-11 and len(row["residual_history"]) <= 5
    assert row["unstable"] == 1 and row["leading_exchange_eigenvalue"] == pytest.approx(
        -1, abs=1e-6
    )
    assert row["energy_x"] == pytest.approx(row["energy_y"], rel=1e-9)
    assert 0.05 < row["leading_eigenvalue"] < 0.08


def test_shear_beyond_2d_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Past the boundary on a coarse grid, to saturation, from the leading mode: the
    m = 1 mode's linear rate is positive and the run's modulation grows at it (within
    2%: the fit's window ends at 0.3 of the saturated value, where the growth has
    slowed by about 1%), and the table sets it beside the committed DSMC seeds."""
    study = _load("shear_beyond_2d")
    out = tmp_path / "beyond.json"
    argv = ["compute", "--out", str(out), "--ratios", "1.75", "--grid", "11", "--s-max", "800"]
    study.main([*argv, "--start", "mode"])
    (row,) = json.loads(out.read_text())["rows"]
    assert row["linear_rate_per_tau"] > 0 and row["linear_period_tau"] > 0
    assert row["growth_per_tau"] == pytest.approx(row["linear_rate_per_tau"], rel=0.02)
    study.main(["table", "--data", str(out)])
    assert "DSMC" in capsys.readouterr().out
