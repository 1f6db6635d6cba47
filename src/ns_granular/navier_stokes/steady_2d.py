r"""Steady states of the 2D equations in the periodic box, by Newton, with their spectra.

The unknowns are the four fields on the 2D spectral grid of ``evolve --geometry 2d``
(the :math:`\theta`-rescaled equations, lengths in the scaled unit ``l``, time in ``s``),
and the equations their 2D rate, which vanishes at a steady state.  Newton's Jacobian
is formed whole, by centred differences; the translations and the conserved total make
it singular, so each step is the least-squares one (``scipy.linalg.lstsq``), which does
not move along the neutral directions.  Two states are found:

* ``shear``: the 1D free shear state (:func:`~ns_granular.navier_stokes.newton.solve_steady`
  on the same number of points), constant along the bands, a steady state of the 2D
  discretisation to round-off;
* ``vortex``: the two-vortex state, steady in the subspace symmetric under the exchange
  of x and y (with :math:`u_x` and :math:`u_y`), reached by integrating the symmetric
  flow :math:`\mathbf u = a(\sin k_m y, \sin k_m x)` for ``approach_s`` and polishing
  with Newton.

The spectrum of the Jacobian at the state gives ``leading_eigenvalue``: the largest real
part among the modes that are not neutral (:data:`NEUTRAL`), with its eigenvector's
symmetry (the mode number along the bands of the shear state, the exchange's eigenvalue
at the vortex state).  At the vortex state the Jacobian is formed whole.  The shear
state is uniform along the bands (y), so its Jacobian commutes with translations along
them and is block-diagonal in the wave number ``q`` along y: a perturbation
:math:`\delta(x)\,e^{iqy}` stays one, with :math:`\partial_y \to iq`.  Each block
(:func:`band_block`, a complex :math:`4N\times4N` matrix) is formed from the same 2D
rate on a box one wavelength :math:`2\pi/q` long with three points along y, which hold
the modes 0 and :math:`\pm1` exactly, so the blocks are the whole Jacobian's to its
finite-difference error; the blocks of :math:`-q` are the complex conjugates.  A box
of sides :math:`L` (across the bands) and :math:`aL` (along them, ``aspect`` a) holds
the blocks :math:`q_m = 2\pi m/(aL)`.

Each value's error is the larger of its differences from the same state on 2 and 4
points fewer, times the spectral safety factor of the 1D bound
(:func:`~ns_granular.navier_stokes.shear_state.error_from_pair`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import xarray as xr
from numpy.typing import NDArray
from pde import CartesianGrid, FieldCollection

from ns_granular.core.io import metadata
from ns_granular.core.names import STATE_2D_NAMES
from ns_granular.core.observables import shear_observables
from ns_granular.core.results import RunResult
from ns_granular.core.scene import GivenState, Scene
from ns_granular.core.status import STATUS_SUCCESS
from ns_granular.core.validate import ParameterError, check_integer, check_positive
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve, make_model
from ns_granular.navier_stokes.initial import fields_from_array
from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady
from ns_granular.navier_stokes.pde import make_grid
from ns_granular.navier_stokes.shear_state import coarse_grids, error_from_pair

__all__ = [
    "NEUTRAL",
    "Steady2DConfig",
    "Steady2DResult",
    "band_block",
    "band_spectrum",
    "shear_profile",
    "solve_steady_2d",
    "vortex_flow",
]

Array = NDArray[Any]

#: Centred-difference step of the Jacobian.
FD_STEP = 1e-6
#: Least-squares cut-off of Newton's steps (relative singular value).
LSTSQ_COND = 1e-10
#: Eigenvalues below this in size (per unit s) are the neutral modes.
NEUTRAL = 1e-4
#: The 2D rate at which the vortex state's symmetric approach hands over to Newton.
APPROACH_TOL = 1e-5
#: Where Newton from the theory's start fails, the 1D state is continued from this
#: L/L_c in steps of at most this (:func:`shear_profile`).
MARCH_FROM, MARCH_STEP = 1.1, 0.05
#: Points along y of a band block's box: the modes 0 and +-1 (module docstring).
BLOCK_POINTS = 3
#: The values with an error estimate.
ERROR_VALUES = ("A_n", "omega_tilde", "cooling_ratio", "energy_x", "energy_y")


@dataclass(frozen=True)
class Steady2DConfig:
    """A steady 2D state of a periodic box of hard disks.

    Attributes
    ----------
    scene
        Gas and box (d = 2, L/L_c > 1, L the side across the bands); its initial
        condition is not used.
    state
        ``shear`` or ``vortex`` (module docstring).
    grid
        Points across the bands (odd, spectral); along them the odd number nearest
        ``aspect * grid``, at least 9.
    aspect
        The box's side along the bands over the side across them (the shear state
        only: the two-vortex state lives in the square box).
    tol
        Max-norm of the 2D rate at convergence.
    max_iter
        Newton iteration budget.
    approach_s
        Scaled time of the symmetric integration that starts the vortex state's Newton.
    error_estimate
        Also solve on the coarser grids and report the discretisation error.
    spectrum
        Also compute the spectrum (``leading_eigenvalue``; NaN without it).
    """

    scene: Scene
    _: dataclasses.KW_ONLY
    state: str = "shear"
    grid: int = 15
    aspect: float = 1.0
    tol: float = 1e-11
    max_iter: int = 12
    approach_s: float = 200.0
    error_estimate: bool = True
    spectrum: bool = True

    def __post_init__(self) -> None:
        if self.scene.dim != 2:
            msg = f"the 2D states are of hard disks: {{dim}} must be 2, got {self.scene.dim}"
            raise ParameterError(msg, "dim")
        if self.state not in STATE_2D_NAMES:
            msg = f"{{state}} {self.state!r} is not one of {STATE_2D_NAMES}"
            raise ParameterError(msg, "state")
        self.scene.require_shear_box()
        check_integer(self.grid, "grid", minimum=9)
        if self.grid % 2 == 0:
            raise ParameterError(f"{{grid}} = {self.grid} must be odd (spectral)", "grid")
        check_positive(self.aspect, "aspect")
        if self.state == "vortex" and self.aspect != 1:
            msg = (
                f"the two-vortex state lives in the square box: {{aspect}} must be 1 for "
                f"{{state}} vortex, got {self.aspect}"
            )
            raise ParameterError(msg, "aspect", "state")
        check_positive(self.tol, "tol")
        check_integer(self.max_iter, "max_iter", minimum=1)
        check_positive(self.approach_s, "approach_s")

    @property
    def points_y(self) -> int:
        """Points along the bands: the odd number nearest ``aspect * grid``, at least 9."""
        return max(9, 2 * round((self.aspect * self.grid - 1) / 2) + 1)


@dataclass(kw_only=True)
class Steady2DResult(RunResult):
    """A steady 2D state (the common :class:`~ns_granular.core.results.RunResult`): its
    ``values`` hold the observables, ``energy_x`` and ``energy_y`` (the mean kinetic
    energies :math:`\\langle n u_x^2\\rangle/2` and :math:`\\langle n u_y^2\\rangle/2`),
    ``leading_eigenvalue`` and ``leading_symmetry``.

    Attributes
    ----------
    fields
        (4, N, N_y) array of n, u_x, u_y, T; ``None`` for a failed solve.
    eigenvalues
        The whole spectrum (per unit s); empty for a failed solve.
    leading_mode
        (4, N, N_y) real part of the leading non-neutral mode's eigenvector (unit
        max-norm); ``None`` without a spectrum.

    ``extra`` holds the leading mode's frequency, the unstable and neutral modes'
    counts, and its symmetry in numbers (``leading_m`` along the bands of the shear
    state, ``leading_exchange`` at the vortex state).  For the shear state it also
    holds the spectrum per block: ``block_m``, ``block_q`` (wave number along the
    bands, per unit l), ``block_leading_real`` and ``block_frequency`` (each block's
    leading non-neutral eigenvalue).
    """

    fields: Array | None
    eigenvalues: Array
    leading_mode: Array | None = None


def _exchange(v: Array) -> Array:
    """The exchange of x and y (with u_x and u_y) of fields (4, N, N)."""
    n, ux, uy, T = v
    return np.stack([n.T, uy.T, ux.T, T.T])


def vortex_flow(scene: Scene, grid: int, epsilon: float = 0.0) -> FieldCollection:
    """The two-vortex flow :math:`(u_x, u_y) = a(\\sin k_m y\\,(1 + \\epsilon),
    \\sin k_m x\\,(1 - \\epsilon))` at uniform density and temperature on the 2D grid,
    ``a`` the paper's :math:`\\tilde\\omega` (thermal units): symmetric under the
    exchange for ``epsilon`` 0, an antisymmetric perturbation of relative size
    ``epsilon`` otherwise."""
    config = EvolveConfig(scene, geometry="2d", grid=grid)
    mesh = make_grid(scene.l_M, config.points, make_model(config).grid_dim)
    x, y = mesh.cell_coords[..., 0], mesh.cell_coords[..., 1]
    k, a = scene.k_m, scene.theory("paper").omega_tilde
    ones = np.ones_like(x)
    ux = a * np.sin(k * y) * (1 + epsilon)
    uy = a * np.sin(k * x) * (1 - epsilon)
    return fields_from_array(mesh, np.stack([ones, ux, uy, ones]))


class _Problem:
    """The 2D rate of a scene on a grid of ``grid`` by ``points_y`` points in a box of
    sides l_M and ``aspect`` l_M, as a function of the flattened fields."""

    def __init__(self, scene: Scene, grid: int, points_y: int | None = None, aspect: float = 1.0):
        self.scene, self.grid = scene, grid
        self.config = EvolveConfig(scene, geometry="2d", grid=grid)
        self.eq = make_model(self.config)
        ny = grid if points_y is None else points_y
        self.lengths = (scene.l_M, aspect * scene.l_M)
        self.mesh = CartesianGrid([(0.0, side) for side in self.lengths], [grid, ny], periodic=True)
        self.shape = (4, grid, ny)
        self.rate, self.beta = self.eq.make_rate_functions(
            fields_from_array(self.mesh, np.ones(self.shape))
        )

    def f(self, v: Array) -> Array:
        return np.asarray(self.rate(v.reshape(self.shape), 0.0)).reshape(-1)

    def jacobian(self, v: Array) -> Array:
        jac = np.empty((v.size, v.size))
        for j in range(v.size):
            step = np.zeros_like(v)
            step[j] = FD_STEP
            jac[:, j] = (self.f(v + step) - self.f(v - step)) / (2 * FD_STEP)
        return jac

    def block(self, profile: Array, q: float) -> Array:
        r"""The Jacobian's block of wave number ``q`` along y about the y-uniform state
        ``profile`` (4, N): column j is the response to :math:`e_j e^{iqy}`, read from
        the rate of :math:`e_j\cos qy` on a box :math:`2\pi/q` long with
        :data:`BLOCK_POINTS` points along y (module docstring)."""
        lx = self.lengths[0]
        ly = 2 * math.pi / q if q > 0 else lx
        phase = q * ly * (np.arange(BLOCK_POINTS) + 0.5) / BLOCK_POINTS
        cos, sin = np.cos(phase), np.sin(phase)
        shape = (4, self.grid, BLOCK_POINTS)
        base = np.repeat(profile[:, :, None], BLOCK_POINTS, axis=2)
        kernel, params = self.eq.scheme.kernel, self.eq.kernel_params()

        def rate(data: Array) -> Array:
            out = np.empty(shape)
            kernel(np.ascontiguousarray(data), out, lx, ly, params)
            return out

        # the projections of Re[a e^{iqy}] = a_r cos - a_i sin onto cos and -sin
        weight = (1.0 if q == 0 else 2.0) / BLOCK_POINTS
        block = np.empty((profile.size, profile.size), complex)
        for j in range(profile.size):
            step = np.zeros(profile.size)
            step[j] = FD_STEP
            w = step.reshape(profile.shape)[:, :, None] * cos
            r = (rate(base + w) - rate(base - w)) / (2 * FD_STEP)
            block[:, j] = (weight * (r @ cos - 1j * (r @ sin))).reshape(-1)
        return block

    def start(self, state: str, approach_s: float) -> Array | str:
        """The state Newton starts from, or why there is none."""
        if state == "shear":
            profile = shear_profile(self.scene, self.grid)
            if isinstance(profile, str):
                return profile
            return np.repeat(profile[:, :, None], self.shape[2], axis=2).reshape(-1)
        run = EvolveConfig(
            self.scene.with_initial(GivenState(state=vortex_flow(self.scene, self.grid))),
            geometry="2d",
            grid=self.grid,
            s_max=approach_s,
            # near enough for Newton: it stops there, or at approach_s (with a warning)
            steady_tol=APPROACH_TOL,
        )
        return np.asarray(evolve(run).state.data).reshape(-1)

    def mass_error(self, v: Array) -> float:
        """The mean density's distance from one (the steady states form a family in it)."""
        return float(np.mean(v.reshape(self.shape)[0]) - 1.0)

    def newton(self, v: Array, tol: float, max_iter: int) -> tuple[Array, list[float]]:
        """Least-squares Newton on the rate with the mean density held at one (a row
        of the bordered system): a time integration's start may carry a drift of it,
        and the state depends on it."""
        row = np.zeros(v.size)
        cells = self.grid * self.shape[2]
        row[:cells] = 1.0 / cells  # d <n> / d v

        def size(v: Array) -> float:
            return max(float(np.max(np.abs(self.f(v)))), abs(self.mass_error(v)))

        history = [size(v)]
        while history[-1] > tol and len(history) <= max_iter:
            jac = np.vstack([self.jacobian(v), row])
            rhs = np.concatenate([-self.f(v), [-self.mass_error(v)]])
            v = v + scipy.linalg.lstsq(jac, rhs, cond=LSTSQ_COND)[0]
            history.append(size(v))
        return v, history

    def values(self, v: Array) -> dict[str, float]:
        fields = v.reshape(self.shape)
        beta = float(self.beta(fields))
        n, ux, uy, T = fields
        zeta_star = self.eq.coefficients.zeta_star
        obs = shear_observables(n, ux, uy, T, self.scene.l_M, 2, beta=beta, zeta_star=zeta_star)
        return {
            "A_n": obs.A_n,
            "A_T": obs.A_T,
            "omega_tilde": obs.omega_tilde,
            "cooling_ratio": obs.cooling_ratio,
            "energy_x": float(np.mean(n * ux**2) / 2),
            "energy_y": float(np.mean(n * uy**2) / 2),
        }


def _leading(values: Array) -> tuple[int, Array]:
    """The index of the largest real part among the non-neutral ``values``, and the
    neutral mask."""
    neutral = np.abs(values) < NEUTRAL
    return int(np.argmax(np.where(neutral, -np.inf, values.real))), neutral


def _spectrum(problem: _Problem, v: Array, state: str) -> tuple[Array, dict[str, Any]]:
    """The spectrum, and its leading non-neutral mode: real part, frequency, symmetry
    (the mode number along the bands of the shear state, the exchange's eigenvalue at
    the vortex state) in numbers and in words."""
    if state == "vortex":
        values, vectors = np.linalg.eig(problem.jacobian(v))
        lead, neutral = _leading(values)
        mode = vectors[:, lead].reshape(problem.shape)
        real = mode.real
        exchange = float(np.sum(real * _exchange(real)) / np.sum(real * real))
        out: dict[str, Any] = {"leading_exchange": exchange}
        symmetry = "antisymmetric under the exchange" if exchange < 0 else "symmetric"
    else:
        values, mode, out = _band_spectrum(problem, v)
        lead, neutral = _leading(values)
        symmetry = f"m = {out['leading_m']} along the bands"
    out |= {
        "leading_eigenvalue": float(values[lead].real),
        "leading_frequency": float(abs(values[lead].imag)),
        "unstable_modes": int(np.sum((values.real > 0) & ~neutral)),
        "neutral_modes": int(neutral.sum()),
    }
    if out["leading_frequency"] > NEUTRAL:
        symmetry += f", oscillatory ({out['leading_frequency']:.4g} per s)"
    out["leading_symmetry"] = symmetry
    real = mode.real if np.abs(mode.real).max() > 0 else mode.imag
    out["leading_mode"] = real / np.abs(real).max()
    return values, out


def _band_spectrum(problem: _Problem, v: Array) -> tuple[Array, Array, dict[str, Any]]:
    """The shear state's spectrum from its blocks m = 0 ... (N_y - 1)/2 along the bands
    (with the conjugate blocks of -m), the leading mode on the grid, and the per-block
    report."""
    fields = v.reshape(problem.shape)
    profile = fields[:, :, 0]
    ly = problem.lengths[1]
    y = problem.mesh.cell_coords[0, :, 1]
    report: dict[str, list[Any]] = {
        "block_m": [],
        "block_q": [],
        "block_leading_real": [],
        "block_frequency": [],
    }
    spectra, best = [], (-math.inf, 0, 0.0, np.zeros(profile.size, complex))
    for m in range((problem.shape[2] - 1) // 2 + 1):
        q = 2 * math.pi * m / ly
        values, vectors = np.linalg.eig(problem.block(profile, q))
        lead, _ = _leading(values)
        report["block_m"].append(m)
        report["block_q"].append(q)
        report["block_leading_real"].append(float(values[lead].real))
        report["block_frequency"].append(float(abs(values[lead].imag)))
        spectra.append(values if m == 0 else np.concatenate([values, values.conj()]))
        if values[lead].real > best[0]:
            best = (float(values[lead].real), m, q, vectors[:, lead])
    _, m, q, vector = best
    mode = vector.reshape(profile.shape)[:, :, None] * np.exp(1j * q * y)
    return np.concatenate(spectra), mode, {"leading_m": m, **report}


def shear_profile(scene: Scene, grid: int) -> Array | str:
    """The 1D free shear state's fields (4, ``grid``), or why there is none: Newton
    from the theory's start, or, where that fails (the theory's amplitude grows past
    its range), continued from L/L_c ``MARCH_FROM`` in steps of at most
    ``MARCH_STEP`` (halved where a step fails, to a sixteenth), each Newton
    starting from the last state."""
    try:
        res = solve_steady(SteadyConfig(scene, grid=grid, error_estimate=False))
        if res.fields is not None:
            return res.fields
        reason = res.message
    except ValueError as err:
        reason = str(err)
    ratio = scene.ratio()
    if ratio <= MARCH_FROM:
        return f"no 1D shear state: {reason}"
    r, step, fields = MARCH_FROM, MARCH_STEP, None
    while True:
        cfg = SteadyConfig(scene.with_box(L_over_Lc=r), grid=grid, error_estimate=False)
        res = solve_steady(cfg, initial=fields)
        if res.fields is not None:
            if r == ratio:
                return res.fields
            fields = res.fields
        elif fields is None or step < MARCH_STEP / 16:
            return (
                f"no 1D shear state: {reason}; continued from L/L_c {MARCH_FROM}, "
                f"lost at {r:.4g}: {res.message}"
            )
        else:  # back to the last state, with half the step
            r, step = r - step, step / 2
        r = min(r + step, ratio)


def band_spectrum(scene: Scene, q: float, *, grid: int = 15) -> Array:
    r"""The eigenvalues (per unit s) of the 2D equations about the 1D shear state of
    ``scene`` (spectral, ``grid`` points) for perturbations :math:`\propto e^{iqy}`
    along the bands, ``q`` in units of 1/l (any real wave number: the box along the
    bands need not hold it).  Raises if the 1D state does not converge."""
    _check_wave_number(q)
    profile = shear_profile(scene, grid)
    if isinstance(profile, str):
        raise ParameterError(f"{profile} ({scene.describe()})", "L_over_Lc")
    return np.linalg.eigvals(band_block(scene, profile, q))


def band_block(scene: Scene, profile: Array, q: float) -> Array:
    r"""The block of wave number ``q`` (per unit l) along y of the 2D equations'
    Jacobian about the y-uniform state ``profile`` (4, N) of n, u_x, u_y, T on the
    spectral grid of side ``scene.l_M``: the complex matrix acting on
    :math:`\delta(x)` of perturbations :math:`\delta(x)\,e^{iqy}`, flattened as
    ``profile`` is (module docstring)."""
    _check_wave_number(q)
    return _Problem(scene, profile.shape[1]).block(profile, q)


def _check_wave_number(q: float) -> None:
    """Refuse a wave number that is negative (the block of -q is the conjugate of q's)
    or not finite."""
    if not (math.isfinite(q) and q >= 0):
        msg = f"{{q}} must be finite and >= 0 (per unit l; -q's block is q's conjugate), got {q!r}"
        raise ParameterError(msg, "q")


def solve_steady_2d(config: Steady2DConfig) -> Steady2DResult:
    """The steady 2D state of ``config`` with its spectrum and error estimates.

    A solve that does not converge, or a 1D state that does not exist, returns a
    result with status :data:`~ns_granular.core.status.STATUS_FAILED`.
    """
    t0 = time.perf_counter()
    problem = _Problem(config.scene, config.grid, config.points_y, config.aspect)
    start = problem.start(config.state, config.approach_s)
    if isinstance(start, str):
        return Steady2DResult.failed(
            config, start, time.perf_counter() - t0, fields=None, eigenvalues=np.empty(0)
        )
    v, history = problem.newton(start, config.tol, config.max_iter)
    if history[-1] > config.tol:
        msg = f"Newton did not converge in {config.max_iter} iterations: residuals {history}"
        return Steady2DResult.failed(
            config, msg, time.perf_counter() - t0, fields=None, eigenvalues=np.empty(0)
        )
    values: dict[str, Any] = problem.values(v)
    eigenvalues = np.empty(0)
    spectrum: dict[str, Any] = {"leading_eigenvalue": math.nan, "leading_symmetry": "none"}
    if config.spectrum:
        eigenvalues, spectrum = _spectrum(problem, v, config.state)
    errors = {k: math.nan for k in ERROR_VALUES}
    if config.error_estimate:
        errors = _errors(config, values)
    values.update(
        leading_eigenvalue=spectrum.pop("leading_eigenvalue"),
        leading_symmetry=spectrum.pop("leading_symmetry"),
        state=config.state,
    )
    leading_mode = spectrum.pop("leading_mode", None)
    wall = time.perf_counter() - t0
    ds = xr.Dataset(
        {"fields": (("field", "x", "y"), v.reshape(problem.shape))},
        coords={"field": list(problem.eq.field_names)},
        attrs=metadata(config, wall_s=wall, **{k: v for k, v in values.items()}),
    )
    return Steady2DResult(
        scene=config.scene,
        config=config,
        status=STATUS_SUCCESS,
        message=f"converged in {len(history) - 1} Newton iterations (residual {history[-1]:.1e})",
        values=values,
        errors=errors,
        wall_s=wall,
        cost={"iterations": len(history) - 1, "unknowns": v.size},
        dataset=ds,
        extra={"residual": history[-1], "residual_history": history, **spectrum},
        fields=v.reshape(problem.shape),
        eigenvalues=eigenvalues,
        leading_mode=leading_mode,
    )


def _errors(config: Steady2DConfig, values: dict[str, float]) -> dict[str, float]:
    """The larger of the differences from the same state on the coarser grids, times
    the spectral safety factor (NaN where a coarse solve fails)."""
    out = dict.fromkeys(ERROR_VALUES, 0.0)
    for points in coarse_grids("spectral", config.grid):
        coarse = dataclasses.replace(config, grid=points, error_estimate=False, spectrum=False)
        res = solve_steady_2d(coarse)
        if not res.success:
            return dict.fromkeys(ERROR_VALUES, math.nan)
        for k in ERROR_VALUES:
            pair = error_from_pair("spectral", values[k], res.values[k], config.grid / points)
            out[k] = max(out[k], pair)
    return out
