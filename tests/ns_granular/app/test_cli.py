"""The ``ns-granular`` command line: JSON keys, defaults and exit codes."""

from __future__ import annotations

import argparse
import json

import pytest

from ns_granular.app.cli import main

THEORY_KEYS = {
    "alpha",
    "dim",
    "L",
    "L_c",
    "L_over_Lc",
    "k_m",
    "A_n",
    "A_T",
    "omega_tilde",
    "cooling_ratio",
    "energy_ratio",
    "c_star",
    "zeta_star",
    "eta_star",
    "kappa_star",
    "mu_star",
    "L_c_longitudinal",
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
    argv = ["evolve", "--L-over-Lc", "1.2", "--grid", "15", "--json", "--out", str(out)]
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert res.keys() >= EVOLVE_KEYS | {f"{k}_error" for k in ("A_n", "omega_tilde")}
    # the total: the numerical bound plus Navier-Stokes' model error against the DSMC
    assert res["A_n_error"] == pytest.approx(res["A_n_numerical_error"] + res["A_n_model_error"])
    assert res["state"] == "shear"
    assert res["L_over_Lc"] == pytest.approx(1.2)
    assert 0 < res["A_n_numerical_error"] < 1e-4
    assert out.exists()


def test_evolve_not_converged_exits_3(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["evolve", "--L-over-Lc", "1.2", "--grid", "15", "--s-max", "20", "--json"]
    assert main(argv) == 3
    captured = capsys.readouterr()
    assert json.loads(captured.out)["success"] is False
    assert "stopped early: s_max" in captured.err


def test_help_does_not_import_numba() -> None:
    """``ns-granular --help`` and ``theory`` stay fast: no numba, no py-pde at start-up."""
    import subprocess
    import sys

    code = (
        "import sys; from ns_granular.app.cli import build_parser; build_parser(); "
        "import ns_granular.core.theory; print('numba' in sys.modules, 'pde' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_every_module_imports_in_a_fresh_interpreter() -> None:
    import pkgutil
    import subprocess
    import sys

    import dsmc
    import ns_granular

    names = [
        m.name
        for pkg in (ns_granular, dsmc)
        for m in pkgutil.walk_packages(pkg.__path__, prefix=pkg.__name__ + ".")
    ]
    code = "import importlib, sys; [importlib.import_module(n) for n in sys.argv[1:]]"
    subprocess.run([sys.executable, "-c", code, *names], check=True)


def test_cli_names_match_registries() -> None:
    from ns_granular.core import names as _names
    from ns_granular.core.transport import COEFFICIENT_MODELS
    from ns_granular.navier_stokes.evolve import SOLVERS
    from ns_granular.navier_stokes.pde import GEOMETRIES
    from ns_granular.navier_stokes.schemes import SCHEMES

    assert set(_names.SCHEME_NAMES) == set(SCHEMES)
    assert set(_names.SOLVER_NAMES) == set(SOLVERS)
    assert set(_names.GEOMETRY_NAMES) == set(GEOMETRIES)
    assert set(_names.COEFFICIENT_NAMES) == set(COEFFICIENT_MODELS)
    from dsmc.core import CANDIDATE_ROUNDINGS, COLLISION_SCHEMES

    assert set(_names.COLLISION_NAMES) == set(COLLISION_SCHEMES)
    assert set(_names.ROUNDING_NAMES) == set(CANDIDATE_ROUNDINGS)


def test_evolve_rejects_bad_alpha(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evolve", "--L-over-Lc", "1.2", "--alpha", "1.5"]) == 2
    assert "alpha must lie in (0, 1]" in capsys.readouterr().err


def test_run_main_job(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    """The main job on the default scene writes netCDF + PNG and agrees with theory to
    5%; what its text says of itself comes from the run (the grid it ran on)."""
    from ns_granular.core.io import read_dataset
    from ns_granular.core.theory import free_shear_state

    assert main(["run", "--grid", "15", "--out-dir", str(tmp_path), "--no-dsmc"]) == 0
    out = capsys.readouterr().out
    assert "spectral scheme on 15 points" in out and "DSMC (" not in out
    assert (tmp_path / "profiles.png").exists()
    ds = read_dataset(tmp_path / "run.nc")
    assert ds.attrs["converged"] == 1 and ds.attrs["grid"] == 15
    theory = free_shear_state(0.95, 2, L=float(ds.attrs["L"]))
    assert float(ds["A_n"].values[-1]) == pytest.approx(theory.A, rel=0.05)


def test_run_json(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    """``run --json`` prints the run's values beside the theory's (one JSON object)."""
    argv = ["run", "--grid", "15", "--out-dir", str(tmp_path), "--json", "--no-dsmc"]
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["status"] == 0 and res["success"] is True
    assert res["A_n"] == pytest.approx(res["theory"]["A_n"], rel=0.05)
    assert "dsmc" not in res


@pytest.mark.slow
def test_run_main_job_dsmc_column(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    """The main job's DSMC column (about a minute): a shear state with error bars whose
    A_n lies within 10% of Navier-Stokes (the DSMC at the Fig. 1 box: +0.5-2%, plus the
    column's discretisation bias, bounded by 10% on A_n) and A_T above A_n by many
    sigma, as in the paper's DSMC."""
    assert main(["run", "--out-dir", str(tmp_path), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    d = res["dsmc"]
    assert d["state"] == "shear" and d["success"] is True
    assert d["A_n"] == pytest.approx(res["A_n"], rel=0.1)
    assert d["A_T"] - d["A_n"] > 5 * d["A_T_minus_A_n_stderr"]
    assert (tmp_path / "dsmc.nc").exists()


def _options(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """Every (subcommand path, parser, option) of the command line."""
    for action in parser._actions:  # argparse offers no public walk
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, (*path, name))
        elif not isinstance(action, argparse._HelpAction):
            yield path, parser, action


def test_every_option_has_help_with_its_default() -> None:
    from ns_granular.app.cli import build_parser

    missing, no_default = [], []
    for path, parser, action in _options(build_parser()):
        name = " ".join((*path, *action.option_strings)) or action.dest
        if not action.help:
            missing.append(name)
            continue
        shown = parser._get_formatter()._get_help_string(action) or ""
        if action.default not in (None, False, argparse.SUPPRESS) and "default" not in shown:
            no_default.append(name)
    assert not missing, f"options without help: {missing}"
    assert not no_default, f"options whose help hides the default: {no_default}"


def test_library_fields_map_to_real_options() -> None:
    """The options the error messages name exist (the CLI renders library fields)."""
    from ns_granular.app.cli import build_parser
    from ns_granular.app.cli.common import FIELD_OPTIONS

    flags = {f for _, _, a in _options(build_parser()) for f in a.option_strings}
    assert set(FIELD_OPTIONS.values()) <= flags


def test_branch_plot(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "branch.png"
    assert main(["branch", "--to", "1.3", "--grid", "15", "--plot", str(png), "--json"]) == 0
    assert png.stat().st_size > 10_000
    assert json.loads(capsys.readouterr().out)["success"] is True


def test_run_places_the_dsmc_profiles_at_the_pde_phase() -> None:
    """The DSMC's aligned profiles (u ~ sin k x, x in mean free paths) land on the
    PDE's convention u ~ sin k_m (l - l0) in the scaled length, across the wrap."""
    from types import SimpleNamespace

    import numpy as np
    import xarray as xr

    from ns_granular.app.cli.run import dsmc_profiles
    from ns_granular.core.scene import Scene

    scene = Scene(0.95, 2, L=39.0)
    slabs = 64
    x_lambda = (np.arange(slabs) + 0.5) * scene.L / slabs
    u = np.sin(2 * np.pi * x_lambda / scene.L)
    ds = xr.Dataset(
        {"profile_u": ("x_slab", u), "profile_n": ("x_slab", 1 - 0.1 * u**2)}
        | {"profile_T": ("x_slab", 1 + 0.1 * u**2)},
        coords={"x_slab": x_lambda},
    )
    phase = 0.37 * scene.l_M
    ns = SimpleNamespace(observables=SimpleNamespace(phase=phase))
    x, fields = dsmc_profiles(SimpleNamespace(dataset=ds), scene, ns)
    assert np.all(np.diff(x) > 0) and 0 <= x[0] and x[-1] < scene.l_M
    np.testing.assert_allclose(fields["uy"], np.sin(scene.k_m * (x - phase)), atol=1e-12)


def test_kinetic_point_and_branch(capsys: pytest.CaptureFixture[str]) -> None:
    """One kinetic state with its errors, a branch, and a cut-off too small for the flow:
    a failed computation (exit 2) that says to raise --c-max."""
    assert main(["kinetic", "--alpha", "0.95", "--L-over-Lc", "1.2", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["A_T"] > res["A_n"] > 0 and 0 < res["A_n_numerical_error"] < 1e-4
    argv = ["kinetic", "--alpha", "0.95", "--L-over-Lc", "1.1", "--to", "1.2", "--points", "2"]
    assert main([*argv, "--no-errors", "--json"]) == 0
    branch = json.loads(capsys.readouterr().out)
    assert branch["L_over_Lc"] == [1.1, 1.2] and branch["success"] is True
    small = ["kinetic", "--alpha", "0.95", "--L-over-Lc", "1.2", "--c-max", "6", "--nv", "27"]
    assert main([*small, "--no-errors", "--json"]) == 2
    assert "raise c_max" in capsys.readouterr().err


def test_every_option_states_its_default_or_that_it_is_required() -> None:
    """Walks the whole parser: every option that takes a value says its default (or
    what happens without it) or is required, and names no internal constant."""
    from ns_granular.app.cli import build_parser
    from ns_granular.app.cli.common import HelpFormatter

    missing, internal = [], []
    for path, _, action in _options(build_parser()):
        if not action.option_strings or isinstance(action, argparse._HelpAction):
            continue
        name = " ".join((*path, action.option_strings[-1]))
        text = HelpFormatter(name)._get_help_string(action) or ""
        if action.nargs != 0 and not action.required and "default" not in text:
            missing.append(name)
        if "DEFAULT_" in text or "dsmc.core" in text:
            internal.append(name)
    assert not missing, missing
    assert not internal, internal


def test_dsmc_help_defaults_are_the_dsmc_defaults() -> None:
    from dsmc.core import DEFAULT_CELL, DEFAULT_DT
    from ns_granular.app.cli.dsmc import DSMC_DEFAULT_CELL, DSMC_DEFAULT_DT

    assert (DSMC_DEFAULT_CELL, DSMC_DEFAULT_DT) == (DEFAULT_CELL, DEFAULT_DT)


def test_error_keys_mean_the_same_in_every_command(tmp_path, capsys) -> None:
    """<key>_error is the total everywhere (numerical plus model), beside its parts, in
    JSON and in the netCDF file alike; -q works after the command too."""
    from ns_granular.core.io import read_dataset

    out = tmp_path / "s.nc"
    assert main(["steady", "--L-over-Lc", "1.2", "--json", "--out", str(out), "-q"]) == 0
    steady = json.loads(capsys.readouterr().out)
    assert main(["solve", "--model", "newton", "--L-over-Lc", "1.2", "--json"]) == 0
    solved = json.loads(capsys.readouterr().out)
    attrs = read_dataset(out).attrs
    for res in (steady, solved):
        for k in ("A_n", "omega_tilde", "cooling_ratio"):
            parts = res[f"{k}_numerical_error"] + res[f"{k}_model_error"]
            assert res[f"{k}_error"] == pytest.approx(parts, rel=1e-12), k
            assert res[f"{k}_numerical_error"] < 1e-6 < res[f"{k}_model_error"], k
    for k in ("A_n", "omega_tilde", "cooling_ratio"):
        # the same model error (the same table), numerical errors of their own grids
        assert steady[f"{k}_model_error"] == pytest.approx(solved[f"{k}_model_error"], rel=1e-6)
        for part in ("error", "numerical_error", "model_error"):
            assert float(attrs[f"{k}_{part}"]) == steady[f"{k}_{part}"], (k, part)
