"""Bad input, table-driven over the CLI and the Python API, plus property tests.

Every case must end in a clean error: exit status 2 and one line on stderr that names
the offending option (warnings from the logging system aside), never a traceback, a
hang or a silently changed run.  Validators are checked with hypothesis.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ns_granular.app.cli import main
from ns_granular.core.scene import HCSNoise, Scene
from ns_granular.core.validate import check_alpha, check_dim, check_integer, check_positive

E = ["evolve", "--L-over-Lc", "1.2"]
S = ["steady", "--L-over-Lc", "1.2"]
B = ["branch"]
D = ["dsmc", "hcs", "--particles", "30000", "--tau", "30"]

SH = ["dsmc", "shear", "--alpha", "0.7", "--L-over-Lc", "1.3", "--cell-size", "0.5"]
SW = ["sweep", "--alpha", "0.9", "--L-over-Lc", "1.2", "--dir"]

#: (argv, a word the one-line error must contain)
CLI_CASES: list[tuple[list[str], str]] = [
    # dsmc shear
    (["dsmc", "shear", "--L-over-Lc", "0.9"], "L/L_c"),
    (["dsmc", "shear", "--L-over-Lc", "nan"], "--L-over-Lc"),
    (["dsmc", "shear", "--L", "20"], "L/L_c"),
    (["dsmc", "shear", "--alpha", "1.0"], "alpha"),
    (["dsmc", "shear", "--dim", "4"], "dim"),
    ([*SH, "--cell-size", "0"], "--cell-size"),
    ([*SH, "--cell-size", "-1"], "--cell-size"),
    ([*SH, "--per-cell", "0"], "--per-cell"),
    ([*SH, "--per-cell", "nan"], "--per-cell"),
    ([*SH, "--particles", "100"], "particles per cell"),
    ([*SH, "--particles", "1e12"], "--particles"),
    ([*SH, "--particles", "20000", "--per-cell", "10"], "--per-cell"),
    ([*SH, "--dt", "2"], "--dt"),
    ([*SH, "--dt", "0"], "--dt"),
    ([*SH, "--tau-max", "nan"], "--tau-max"),
    ([*SH, "--tau-max", "-5"], "--tau-max"),
    ([*SH, "--window", "-1"], "--window"),
    ([*SH, "--settle", "inf"], "--settle"),
    ([*SH, "--window", "3"], "--window"),
    ([*SH, "--slabs", "4"], "--slabs"),
    ([*SH, "--slabs", "100000"], "--slabs"),
    ([*SH, "--seeds", "0"], "--seeds"),
    ([*SH, "--seed", "-1"], "--seed"),
    ([*SH, "--initial", "vortex"], "--initial"),
    ([*SH, "--resume"], "--resume"),
    ([*SH, "--checkpoint", "/nonexistent/dir/ck.npz"], "--checkpoint"),
    ([*SH, "--out", "/nonexistent/dir/x.nc"], "--out"),
    # sweep
    (["sweep", "--alpha", "1.5", "--L-over-Lc", "1.2", "--dir", "d"], "alpha"),
    (["sweep", "--alpha", "1.0", "--L-over-Lc", "1.2", "--dir", "d"], "alpha"),
    (["sweep", "--alpha", "0.9", "--L-over-Lc", "0.9", "--dir", "d"], "--L-over-Lc"),
    (["sweep", "--alpha", "0.9", "--L-over-Lc", "nan", "--dir", "d"], "--L-over-Lc"),
    (["sweep", "--alpha", "0.9", "--L-over-Lc", "1.2"], "--dir"),
    ([*SW, "/nonexistent/a/b"], "--dir"),
    ([*SW, "d", "--seeds", "0"], "--seeds"),
    ([*SW, "d", "--workers", "0"], "--workers"),
    ([*SW, "d", "--per-cell", "-1"], "--per-cell"),
    ([*SW, "d", "--model", "dft"], "--model"),
    ([*SW, "d", "--scheduler", "cluster"], "--scheduler"),
    ([*SW, "d", "--scheduler", "tcp://127.0.0.1:8786x"], "--scheduler"),
    # the sweep has no --particles: the fix it names is its own option
    ([*SW, "d", "--model", "dsmc", "--per-cell", "1", "--scheduler", "serial"], "--per-cell"),
    ([*SW, "d", "--dim", "5"], "dim"),
    # theory
    (["theory", "--alpha", "nan"], "alpha"),
    (["theory", "--alpha", "inf"], "alpha"),
    (["theory", "--alpha", "-1"], "alpha"),
    (["theory", "--alpha", "0"], "alpha"),
    (["theory", "--alpha", "1.5"], "alpha"),
    (["theory", "--alpha", "1.0"], "alpha"),
    (["theory", "--alpha", "x"], "--alpha"),
    (["theory", "--dim", "1"], "dim"),
    (["theory", "--dim", "4"], "dim"),
    (["theory", "--dim", "2.5"], "--dim"),
    (["theory", "--L", "-1"], "L"),
    (["theory", "--L", "0"], "L"),
    (["theory", "--L", "nan"], "L"),
    (["theory", "--L", "20"], "L/L_c"),
    (["theory", "--L-over-Lc", "0.5"], "L/L_c"),
    (["theory", "--L-over-Lc", "3.0"], "A ="),
    (["theory", "--L", "39", "--L-over-Lc", "1.2"], "--L-over-Lc"),
    # evolve
    (["evolve", "--L-over-Lc", "nan"], "--L-over-Lc"),
    (["evolve", "--L-over-Lc", "-1"], "--L-over-Lc"),
    (["evolve"], "--L-over-Lc"),
    ([*E, "--grid", "4"], "grid"),
    ([*E, "--grid", "0"], "grid"),
    ([*E, "--grid", "-5"], "grid"),
    ([*E, "--grid", "32"], "grid"),
    ([*E, "--grid", "3.5"], "--grid"),
    ([*E, "--grid", "1000001"], "grid"),
    ([*E, "--scheme", "fd2", "--grid", "100000000"], "grid"),
    ([*E, "--noise", "-1"], "--noise"),
    ([*E, "--noise", "0"], "--noise"),
    ([*E, "--noise", "nan"], "--noise"),
    ([*E, "--noise", "0.8"], "--noise"),
    ([*E, "--seed", "-1"], "--seed"),
    ([*E, "--seed", str(2**70)], "--seed"),
    ([*E, "--s-max", "0"], "--s-max"),
    ([*E, "--s-max", "inf"], "--s-max"),
    ([*E, "--s-max", "nan"], "--s-max"),
    ([*E, "--wall-budget", "-1"], "--wall-budget"),
    ([*E, "--solver", "magic"], "--solver"),
    ([*E, "--scheme", "magic"], "--scheme"),
    ([*E, "--geometry", "3d"], "--geometry"),
    ([*E, "--geometry", "2d", "--dim", "3"], "dim"),
    ([*E, "--out", "/nonexistent-folder/x.nc"], "--out"),
    ([*E, "--out", "/tmp"], "--out"),
    # steady
    (["steady", "--L-over-Lc", "1.0"], "L/L_c"),
    (["steady", "--L-over-Lc", "0.9"], "L/L_c"),
    (["steady", "--L-over-Lc", "inf"], "--L-over-Lc"),
    (["steady", "--L-over-Lc", "2.9"], "branch"),
    ([*S, "--alpha", "1"], "alpha"),
    ([*S, "--grid", "10"], "grid"),
    ([*S, "--grid", "7"], "grid"),
    ([*S, "--scheme", "fd2", "--grid", "7"], "grid"),
    ([*S, "--out", "/nonexistent-folder/x.nc"], "--out"),
    # branch
    ([*B, "--from", "1.5", "--to", "1.2"], "--to"),
    ([*B, "--from", "0.5", "--to", "0.9"], "--to"),
    ([*B, "--from", "-1"], "--from"),
    ([*B, "--to", "nan"], "--to"),
    ([*B, "--ds-max", "0"], "--ds-max"),
    ([*B, "--ds-max", "-1"], "--ds-max"),
    ([*B, "--ds-max", "nan"], "--ds-max"),
    ([*B, "--grid", "8"], "grid"),
    ([*B, "--alpha", "1.0"], "alpha"),
    # dsmc hcs
    (["dsmc", "hcs", "--particles", "0", "--tau", "30"], "--particles"),
    (["dsmc", "hcs", "--particles", "-5", "--tau", "30"], "--particles"),
    (["dsmc", "hcs", "--particles", "1e11", "--tau", "30"], "--particles"),
    (["dsmc", "hcs", "--particles", "100000000000", "--tau", "30"], "--particles"),
    (["dsmc", "hcs", "--particles", "100", "--tau", "30"], "particles"),
    (["dsmc", "hcs", "--particles", "30000", "--tau", "nan"], "--tau"),
    (["dsmc", "hcs", "--particles", "30000", "--tau", "inf"], "--tau"),
    (["dsmc", "hcs", "--particles", "30000", "--tau", "0"], "--tau"),
    (["dsmc", "hcs", "--particles", "30000", "--tau", "5"], "tau"),
    (["dsmc", "hcs", "--particles", "30000"], "--tau"),
    ([*D, "--dt", "0"], "--dt"),
    ([*D, "--dt", "2"], "--dt"),
    ([*D, "--dt", "nan"], "--dt"),
    ([*D, "--cell-size", "0"], "--cell-size"),
    ([*D, "--cell-size", "-1"], "--cell-size"),
    ([*D, "--cell-size", "100"], "cell_size"),
    ([*D, "--seed", "-3"], "--seed"),
    ([*D, "--seed", str(2**64)], "--seed"),
    ([*D, "--L", "-4"], "L"),
    ([*D, "--dim", "5"], "dim"),
    ([*D, "--checkpoint", "/nonexistent-folder/c.npz"], "--checkpoint"),
    ([*D, "--checkpoint", "/nonexistent-file.npz", "--resume"], "nonexistent-file"),
    (["dsmc", "viscosity", "--tau", "3.5"], "tau_end"),
    # run
    (["run", "--L", "10"], "L/L_c"),
    (["run", "--grid", "10"], "grid"),
    # no command, unknown command
    ([], "COMMAND"),
    (["bogus"], "bogus"),
]


def _one_line(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("WARNING")]


@pytest.mark.parametrize(("argv", "word"), CLI_CASES, ids=[" ".join(c[0]) for c in CLI_CASES])
def test_cli_bad_input_is_one_clean_line(argv, word, capsys: pytest.CaptureFixture[str]) -> None:
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code
    err = capsys.readouterr().err
    lines = _one_line(err)
    assert rc == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert word in lines[0], lines[0]


def test_damaged_checkpoint_is_a_clean_error(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"this is not a checkpoint")
    assert main([*D, "--checkpoint", str(bad), "--resume"]) == 2
    lines = _one_line(capsys.readouterr().err)
    assert len(lines) == 1 and "bad.npz" in lines[0]


def test_out_dir_that_is_a_file(tmp_path, capsys) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["run", "--out-dir", str(f)]) == 2
    assert "--out-dir" in capsys.readouterr().err


def test_files_follow_the_umask(tmp_path) -> None:
    from ns_granular.core.io import atomic_write_bytes

    old = os.umask(0o022)
    try:
        path = atomic_write_bytes(tmp_path / "x.bin", b"1")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644
    assert not list(tmp_path.glob(".*.tmp"))  # no orphan temporary files


def test_every_output_variable_has_cf_attributes(tmp_path) -> None:
    from ns_granular.core.io import SCALED_LENGTH, annotate, read_dataset, write_dataset
    from ns_granular.navier_stokes.continuation import BranchConfig, continue_branch
    from ns_granular.navier_stokes.evolve import EvolveConfig, evolve
    from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

    scene = Scene(0.95, 2, L_over_Lc=1.2)
    datasets = [
        evolve(EvolveConfig(scene, grid=11, s_max=20)).dataset,
        solve_steady(SteadyConfig(scene, grid=11)).dataset,
        continue_branch(BranchConfig(Scene(0.95, 2), R_to=1.02, grid=11)).dataset,
    ]
    for i, ds in enumerate(datasets):
        assert annotate(ds) == []  # every name is in the table
        back = read_dataset(write_dataset(ds, tmp_path / f"{i}.nc"))
        for name in [*back.data_vars, *back.coords]:
            # lengths name theirs; every other quantity is a ratio
            want = SCALED_LENGTH if name in ("x", "y", "phase") else "1"
            assert back[name].attrs.get("units") == want, name
            assert back[name].attrs.get("long_name"), name
        assert back.attrs["created"] and "command_line" in back.attrs


def test_object_string_arrays_are_written_as_unicode(tmp_path) -> None:
    """xarray 2024.1 (the lowest supported) refuses object-dtype variables; the writer
    turns object arrays of strings (data and coordinates) into unicode ones."""
    import numpy as np
    import xarray as xr

    from ns_granular.core.io import read_dataset, write_dataset

    kind = np.array(["viscosity", "hcs"], dtype=object)
    ds = xr.Dataset(
        {"kind": ("run", kind), "x": ("run", [1.0, 2.0])},
        coords={"scheme": ("run", np.array(["cell", "nearest"], dtype=object))},
    )
    back = read_dataset(write_dataset(ds, tmp_path / "s.nc"))
    assert list(back["kind"].values) == ["viscosity", "hcs"]
    assert list(back["scheme"].values) == ["cell", "nearest"]
    assert ds["kind"].dtype == object  # the caller's dataset is left as it was


def test_append_dataset_grows_strings_and_keeps_rows(tmp_path) -> None:
    """Rows appended one by one: a longer string after a shorter one read back
    fixed-width is kept whole, earlier rows stay, and the attrs are updated."""
    import numpy as np
    import xarray as xr

    from ns_granular.core.io import append_dataset, read_dataset

    path = tmp_path / "t.nc"
    for i, scheme in enumerate(["cell", "nearest", "cell"]):
        row = xr.Dataset({"scheme": ("run", np.array([scheme], dtype=object)), "x": ("run", [i])})
        append_dataset(row, path, "run", {"last": i})
    back = read_dataset(path)
    assert list(back["scheme"].values) == ["cell", "nearest", "cell"]
    assert list(back["x"].values) == [0, 1, 2]
    assert back.attrs["last"] == 2


# ------------------------------------------------------------------ property tests
@given(st.floats(allow_nan=True, allow_infinity=True))
def test_check_alpha_accepts_exactly_the_unit_interval(a: float) -> None:
    if math.isfinite(a) and 0 < a <= 1:
        assert float(check_alpha(a)[0]) == a
    else:
        with pytest.raises(ValueError, match="alpha"):
            check_alpha(a)


@given(st.one_of(st.integers(-10, 10), st.floats(), st.booleans(), st.text(max_size=3)))
def test_check_dim(d: object) -> None:
    if type(d) is int and d in (2, 3):
        assert check_dim(d) == d
    else:
        with pytest.raises(ValueError, match="dim must be 2"):
            check_dim(d)  # type: ignore[arg-type]


@given(st.one_of(st.integers(), st.floats(), st.booleans()))
def test_check_integer(v: object) -> None:
    good = (
        (type(v) is int or (isinstance(v, float) and math.isfinite(v) and v.is_integer()))
        and 0 <= int(v) <= 2** 63 - 1  # type: ignore[call-overload]
    )
    if good:
        assert check_integer(v, "--seed", minimum=0) == int(v)  # type: ignore[call-overload]
    else:
        with pytest.raises(ValueError, match="--seed"):
            check_integer(v, "--seed", minimum=0)


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_check_positive(v: float) -> None:
    if math.isfinite(v) and v > 0:
        assert check_positive(v, "--x") == v
    else:
        with pytest.raises(ValueError, match="--x"):
            check_positive(v, "--x")


@settings(max_examples=50, deadline=None)
@given(
    st.floats(0.05, 0.999),
    st.sampled_from([2, 3]),
    st.floats(0.1, 5.0),
    st.integers(0, 2**62),
)
def test_scene_round_trip_and_box_consistency(alpha, dim, ratio, seed) -> None:
    s = Scene(alpha, dim, L_over_Lc=ratio, initial=HCSNoise(1e-3, seed))
    assert s.L == pytest.approx(ratio * s.L_c, rel=1e-12)
    back = Scene.from_dict(s.as_dict())
    assert back == s
    assert Scene(alpha, dim, L=s.L).L_over_Lc == pytest.approx(ratio, rel=1e-12)
    assert np.isfinite(s.l_M) and s.k_m > 0


# ------------------------------------------------------------------ Ctrl-C keeps work
def _interrupt_after(n: int):
    calls = {"n": 0}

    def hook(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] > n:
            raise KeyboardInterrupt

    return hook


def test_ctrl_c_in_branch_keeps_the_points(tmp_path, monkeypatch, capsys) -> None:
    from ns_granular.navier_stokes import problem

    original = problem.SteadyProblem.leading_eigenvalues
    hook = _interrupt_after(2)

    def eig(self, *args, **kwargs):
        hook()
        return original(self, *args, **kwargs)

    monkeypatch.setattr(problem.SteadyProblem, "leading_eigenvalues", eig)
    out = tmp_path / "b.nc"
    assert main(["branch", "--grid", "11", "--to", "1.5", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and str(out) in err
    from ns_granular.core.io import read_dataset

    assert read_dataset(out).sizes["point"] == 2


def test_ctrl_c_in_evolve_keeps_the_state(tmp_path, monkeypatch, capsys) -> None:
    from ns_granular.navier_stokes import evolve as evolve_module

    hook = _interrupt_after(3)
    original = evolve_module.ObservableRecorder.handle

    def handle(self, field, t):
        hook()
        return original(self, field, t)

    monkeypatch.setattr(evolve_module.ObservableRecorder, "handle", handle)
    out = tmp_path / "e.nc"
    assert main([*E, "--grid", "11", "--out", str(out), "--json"]) == 130
    captured = capsys.readouterr()
    assert "interrupted" in captured.err
    assert json.loads(captured.out)["stop_reason"] == "interrupted"
    assert out.exists()
