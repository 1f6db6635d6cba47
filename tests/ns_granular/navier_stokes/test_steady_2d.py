"""Steady 2D states by Newton: the 1D shear state embedded in 2D, the two-vortex saddle,
their spectra and their error claims."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ns_granular.app.cli import main
from ns_granular.core.scene import Scene
from ns_granular.core.validate import ParameterError
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady
from ns_granular.navier_stokes.steady_2d import Steady2DConfig, solve_steady_2d

FIG1 = Scene(0.95, 2, L_over_Lc=1.205)
#: The 1D state embedded in 2D against the 1D solve on the same points: the two
#: discretisations agree to round-off of the 2D rate (1e-14) over the Jacobian's
#: conditioning.
EMBEDDED_MATCH = 1e-10
#: A mode of relative size 1e-6 against its linear rate: the nonlinear correction is of
#: that order, the time step's (rk4, dt 0.05) far below; the finite-difference
#: Jacobian's eigenvalue carries about 1e-6 of its own.
RATE_MATCH = 1e-3


def test_the_shear_state_in_2d_is_the_1d_state_and_stable_at_the_fig1_box() -> None:
    res = solve_steady_2d(Steady2DConfig(FIG1, grid=11, error_estimate=False))
    one_d = solve_steady(SteadyConfig(FIG1, grid=11, error_estimate=False))
    assert res.success and res.extra["residual"] < 1e-11
    for k in ("A_n", "omega_tilde", "cooling_ratio"):
        assert res.values[k] == pytest.approx(one_d.values[k], abs=EMBEDDED_MATCH), k
    assert res.values["energy_x"] < 1e-20 < res.values["energy_y"]
    assert res.values["leading_eigenvalue"] < 0 and res.extra["neutral_modes"] == 2


@pytest.mark.claims
def test_the_2d_shear_state_claims_bound_a_finer_grid() -> None:
    """The claimed errors on 11 points bound the distance from the 17-point values."""
    coarse = solve_steady_2d(Steady2DConfig(FIG1, grid=11, spectrum=False))
    fine = solve_steady_2d(Steady2DConfig(FIG1, grid=17, error_estimate=False, spectrum=False))
    for k in ("A_n", "omega_tilde", "cooling_ratio", "energy_y"):
        assert abs(coarse.values[k] - fine.values[k]) <= coarse.errors[k], k


def test_the_vortex_state_is_a_saddle_with_one_antisymmetric_unstable_mode() -> None:
    """The two-vortex state: both shear modes alike, one unstable mode, antisymmetric
    under the exchange, at the rate the escape times measure (0.064 per s)."""
    res = solve_steady_2d(Steady2DConfig(FIG1, state="vortex", grid=11, error_estimate=False))
    assert res.success and res.extra["residual"] < 1e-11
    assert res.values["energy_x"] == pytest.approx(res.values["energy_y"], rel=1e-10)
    assert 0.05 < res.values["leading_eigenvalue"] < 0.08
    assert res.values["leading_symmetry"] == "antisymmetric under the exchange"
    assert res.extra["neutral_modes"] == 3


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scene": Scene(0.95, 3, L_over_Lc=1.2)}, "must be 2"),
        ({"state": "spiral"}, "is not one of"),
        ({"grid": 12}, "must be odd"),
        ({"scene": Scene(0.95, 2, L_over_Lc=0.9)}, "only the HCS exists"),
    ],
)
def test_bad_2d_configurations_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Steady2DConfig(**{"scene": FIG1, **kwargs})


def test_cli_steady_2d(capsys) -> None:
    argv = ["steady", "--geometry", "2d", "--L-over-Lc", "1.205", "--grid", "11", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("A_n", "omega_tilde", "cooling_ratio", "energy_x", "energy_y"):
        assert key in out and f"{key}_numerical_error" in out
    assert out["leading_eigenvalue"] < 0 and out["leading_symmetry"].startswith("m = ")
    assert main([*argv[:-1], "--rheology", "maxwell"]) == 2
    assert "leave --rheology" in capsys.readouterr().err
    with pytest.raises(ParameterError):
        Steady2DConfig(FIG1, state="magic")


def test_the_vortex_state_does_not_depend_on_its_approach() -> None:
    """The steady states form a family in the mean density, which a time integration's
    start drifts: Newton holds it at one, so the state and its rate are the same from an
    approach stopped at s = 100 or at a rate of 1e-5."""
    short, default = (
        solve_steady_2d(
            Steady2DConfig(FIG1, state="vortex", grid=11, error_estimate=False, approach_s=s)
        )
        for s in (100.0, 200.0)
    )
    for res in (short, default):
        assert res.fields is not None and res.fields[0].mean() == pytest.approx(1, abs=1e-13)
    assert short.values["leading_eigenvalue"] == pytest.approx(
        default.values["leading_eigenvalue"], abs=1e-8
    )


@pytest.mark.parametrize(("state", "ratio"), [("shear", 1.2), ("vortex", 1.205)])
def test_a_small_leading_mode_grows_or_decays_at_its_eigenvalue(state: str, ratio: float) -> None:
    """2D time integration from the state plus 1e-6 of its leading mode: the
    perturbation's size changes at the computed rate (the shear state's leading mode at
    L/L_c 1.2 is real and decays; the vortex's grows), within :data:`RATE_MATCH` over
    s = 30 (they agree to a few 1e-6 here)."""
    from ns_granular.core.scene import GivenState
    from ns_granular.navier_stokes.evolve import EvolveConfig, evolve
    from ns_granular.navier_stokes.initial import fields_from_array
    from ns_granular.navier_stokes.pde import make_grid

    scene = Scene(0.95, 2, L_over_Lc=ratio)
    res = solve_steady_2d(Steady2DConfig(scene, state=state, grid=11, error_estimate=False))
    assert res.fields is not None and res.leading_mode is not None
    lam, eps, s_end = res.values["leading_eigenvalue"], 1e-6, 30.0
    grid = make_grid(scene.l_M, 11, 2)
    start = fields_from_array(grid, res.fields + eps * res.leading_mode)
    run = evolve(
        EvolveConfig(
            scene.with_initial(GivenState(state=start)),
            geometry="2d",
            grid=11,
            s_max=s_end,
            steady_tol=1e-30,
            dt=0.05,
            solver="rk4",
        )
    )
    grown = float(np.max(np.abs(run.state.data - res.fields)))
    measured = np.log(grown / eps) / run.s_final
    assert measured == pytest.approx(lam, rel=RATE_MATCH)


#: The blocks' spectrum against the whole Jacobian's: both are centred differences
#: with step 1e-6, about 1e-9 per entry; their eigenvalues agree to 6e-9 here.
BLOCK_MATCH = 1e-7


def _whole_spectrum(scene: Scene, fields: np.ndarray, aspect: float) -> np.ndarray:
    """The eigenvalues of the whole 2D Jacobian at ``fields``, by centred differences of
    the model's public rate on the rectangular grid."""
    from pde import CartesianGrid

    from ns_granular.navier_stokes.initial import fields_from_array
    from ns_granular.navier_stokes.pde import GranularNS2D

    sides = (scene.l_M, aspect * scene.l_M)
    grid = CartesianGrid([(0.0, side) for side in sides], list(fields.shape[1:]), periodic=True)
    rhs, _ = GranularNS2D(scene.alpha, scheme="spectral").make_rate_functions(
        fields_from_array(grid, fields)
    )
    v, h = fields.reshape(-1), 1e-6
    jac = np.empty((v.size, v.size))
    for j in range(v.size):
        step = np.zeros(v.size)
        step[j] = h
        plus, minus = (rhs((v + sign * step).reshape(fields.shape)) for sign in (1, -1))
        jac[:, j] = (plus - minus).reshape(-1) / (2 * h)
    return np.linalg.eigvals(jac)


@pytest.mark.parametrize("aspect", [1.0, 1.6])
def test_the_band_blocks_hold_the_whole_spectrum(aspect: float) -> None:
    """Square and longer boxes at (0.95, 1.5): every eigenvalue of the whole Jacobian is
    one of the blocks' (with their conjugates), and the other way round, so the
    per-block report is the spectrum."""
    scene = Scene(0.95, 2, L_over_Lc=1.5)
    res = solve_steady_2d(Steady2DConfig(scene, grid=11, aspect=aspect, error_estimate=False))
    assert res.fields is not None and res.fields.shape == (4, 11, 11 if aspect == 1 else 17)
    whole = _whole_spectrum(scene, res.fields, aspect)
    blocks = res.eigenvalues
    assert whole.size == blocks.size
    assert max(np.min(np.abs(blocks - w)) for w in whole) < BLOCK_MATCH
    assert max(np.min(np.abs(whole - b)) for b in blocks) < BLOCK_MATCH
    report = res.extra
    assert report["block_m"] == list(range(len(report["block_m"])))
    assert max(report["block_leading_real"]) == res.values["leading_eigenvalue"]


def test_a_long_box_destabilises_the_shear_state_along_its_bands() -> None:
    """At (0.95, 1.5) the square box is stable (its m = 1 block, q = k_m, decays), but a
    box twice as long holds q = k_m / 2, whose real mode grows.  Integrated with RK4
    from the state plus 1e-6 of that mode, the perturbation grows at the block's
    eigenvalue within :data:`RATE_MATCH`."""
    from ns_granular.navier_stokes.pde import GranularNS2D
    from ns_granular.navier_stokes.stepping import rk4_steps

    scene = Scene(0.95, 2, L_over_Lc=1.5)
    square, long = (
        solve_steady_2d(Steady2DConfig(scene, grid=11, aspect=a, error_estimate=False))
        for a in (1.0, 2.0)
    )
    assert square.values["leading_eigenvalue"] < 0 < long.values["leading_eigenvalue"]
    assert long.extra["leading_m"] == 1 and long.extra["leading_frequency"] < 1e-6
    assert long.fields is not None and long.leading_mode is not None
    lam, eps, dt, steps = long.values["leading_eigenvalue"], 1e-6, 0.05, 600
    data = np.ascontiguousarray(long.fields + eps * long.leading_mode)
    eq = GranularNS2D(scene.alpha, scheme="spectral")
    rk4_steps(eq.scheme.kernel, data, scene.l_M, 2 * scene.l_M, eq.kernel_params(), dt, steps)
    grown = float(np.max(np.abs(data - long.fields)))
    assert np.log(grown / eps) / (dt * steps) == pytest.approx(lam, rel=RATE_MATCH)


def test_band_spectrum_takes_any_wave_number() -> None:
    """The block at q = k_m is the square box's m = 1 block; q must be >= 0."""
    from ns_granular.navier_stokes.steady_2d import band_block, band_spectrum

    scene = Scene(0.95, 2, L_over_Lc=1.5)
    res = solve_steady_2d(Steady2DConfig(scene, grid=11, error_estimate=False))
    values = band_spectrum(scene, scene.k_m, grid=11)
    assert np.max(values.real) == pytest.approx(res.extra["block_leading_real"][1], abs=1e-9)
    with pytest.raises(ParameterError, match="must be finite and >= 0"):
        band_spectrum(scene, -1.0, grid=11)
    assert res.fields is not None
    with pytest.raises(ParameterError, match="must be finite and >= 0"):
        band_block(scene, res.fields[:, :, 0], float("nan"))
