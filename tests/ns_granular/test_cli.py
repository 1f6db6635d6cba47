"""The ``ns-granular`` command line: JSON keys, defaults and exit codes."""

from __future__ import annotations

import json

import pytest

from ns_granular.cli import main

THEORY_KEYS = {
    "alpha",
    "dim",
    "L",
    "Lc",
    "L_over_Lc",
    "k_m",
    "A",
    "omega_tilde",
    "cooling_ratio",
    "energy_ratio",
    "c_star",
    "zeta_star",
    "eta_star",
    "kappa_star",
    "mu_star",
    "Lc_longitudinal",
}


def test_theory_default_scene(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["theory", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out.keys() >= THEORY_KEYS
    assert (out["alpha"], out["dim"], out["L"]) == (0.95, 2, 39.0)
    assert round(out["L_over_Lc"], 3) == 1.205


def test_theory_ratio_and_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["theory", "--alpha", "0.9", "--dim", "3", "--L-over-Lc", "1.1"]) == 0
    text = capsys.readouterr().out
    assert "omega_tilde" in text and "1.1" in text


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["theory", "--alpha", "1.0"], "no finite critical length"),
        (["theory", "--alpha", "0"], "alpha must lie in"),
        (["theory", "--dim", "4"], "dim must be 2"),
        (["theory", "--L", "20"], "stable to shear"),
    ],
)
def test_theory_errors(argv: list[str], match: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    assert match in capsys.readouterr().err


EVOLVE_KEYS = {
    "A_n",
    "A_T",
    "omega_tilde",
    "cooling_ratio",
    "energy_ratio",
    "state",
    "s_final",
    "steps",
    "wall_s",
}


def test_evolve_json_and_output(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "e.nc"
    argv = ["evolve", "--L-over-Lc", "1.2", "--grid", "32", "--json", "--out", str(out)]
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert res.keys() >= EVOLVE_KEYS
    assert res["state"] == "shear"
    assert out.exists()


def test_evolve_rejects_bad_alpha(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evolve", "--L-over-Lc", "1.2", "--alpha", "1.5"]) == 2
    assert "alpha must lie in (0, 1]" in capsys.readouterr().err


def test_run_main_job(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    """The main job on the default scene writes netCDF + PNG and agrees with theory to 5%."""
    assert main(["run", "--grid", "32", "--out-dir", str(tmp_path), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert (tmp_path / "run.nc").exists() and (tmp_path / "profiles.png").exists()
    assert res["converged"] is True
    assert res["A_n"] == pytest.approx(res["theory"]["A"], rel=0.05)
