"""Initial states of the PDE models in the theta-rescaled frame: HCS, HCS + noise, HCS +
one mode, the paper's theory.

A :class:`~ns_granular.core.scene.Scene` carries its initial condition as a description
(``ns_granular.core.scene.InitialCondition``); :func:`initial_state` turns it into
the py-pde state of a grid.  All states satisfy the constraints of the frame exactly:
mean density one, zero total momentum and :math:`\\langle\\tilde n\\tilde T\\rangle = 1`.
"""

from __future__ import annotations

import math

import numpy as np
from pde import CartesianGrid, FieldCollection, ScalarField

from ns_granular.core.observables import FIELD_NAMES
from ns_granular.core.scene import (
    AnalyticShear,
    GivenState,
    HCSMode,
    HCSNoise,
    InitialCondition,
    Scene,
)
from ns_granular.core.theory import FreeShearTheory
from ns_granular.core.validate import ParameterError, check_positive

__all__ = [
    "analytic_shear_state",
    "fields_from_array",
    "hcs_state",
    "hcs_with_mode",
    "hcs_with_noise",
    "initial_state",
]

#: Default fraction of the resolved wave numbers that seeded noise populates.
NOISE_BANDWIDTH = 0.25


def fields_from_array(grid: CartesianGrid, data: np.ndarray) -> FieldCollection:
    """The labelled fields (n, u_x, u_y, T) from an array of shape ``(4, *grid.shape)``."""
    return FieldCollection(
        [ScalarField(grid, data[k]) for k in range(len(FIELD_NAMES))], labels=list(FIELD_NAMES)
    )


def _enforce_constraints(data: np.ndarray) -> np.ndarray:
    """Project onto <n> = 1, <n u> = 0, <n T> = 1 (in that order)."""
    n = data[0] / data[0].mean()
    data[0] = n
    for k in (1, 2):
        data[k] -= (n * data[k]).mean() / n.mean()
    data[3] /= (n * data[3]).mean()
    return data


def hcs_state(grid: CartesianGrid) -> FieldCollection:
    """The homogeneous cooling state: n = T = 1, u = 0."""
    data = np.zeros((len(FIELD_NAMES), *grid.shape))
    data[0] = data[3] = 1.0
    return fields_from_array(grid, data)


def hcs_with_noise(
    grid: CartesianGrid,
    amplitude: float,
    seed: int,
    *,
    bandwidth: float = NOISE_BANDWIDTH,
) -> FieldCollection:
    """HCS plus band-limited Gaussian noise of rms ``amplitude`` in every field.

    Parameters
    ----------
    grid
        Periodic grid of the model.
    amplitude
        Rms of the perturbation of each field (velocities in thermal units), > 0.
    seed
        Seed of the random stream; the same seed gives the same state.
    bandwidth
        Only wave numbers up to this fraction of the Nyquist one are populated, so the
        noise is resolved by the grid.
    """
    amp = check_positive(amplitude, "amplitude")
    if not 0 < bandwidth <= 1:
        msg = f"bandwidth must lie in (0, 1], got {bandwidth!r}"
        raise ValueError(msg)
    rng = np.random.default_rng(seed)
    data = hcs_state(grid).data.copy()
    shape = grid.shape
    freqs = np.meshgrid(*[np.fft.fftfreq(s) for s in shape], indexing="ij")
    keep = np.sqrt(sum(f**2 for f in freqs)) <= 0.5 * bandwidth
    keep.flat[0] = False  # no mean
    for k in range(len(FIELD_NAMES)):
        spec = np.fft.fftn(rng.standard_normal(shape)) * keep
        noise = np.fft.ifftn(spec).real
        data[k] += amp * noise / noise.std()
    low = min(float(data[0].min()), float(data[3].min()))
    if low <= 0:
        raise ParameterError(
            f"{{amplitude}} {amplitude} makes the initial density or temperature negative "
            f"(min {low:.3g}); use {{amplitude}} below about {amp / (1 - low):.2g}",
            "amplitude",
        )
    return fields_from_array(grid, _enforce_constraints(data))


def hcs_with_mode(
    grid: CartesianGrid,
    field: str,
    amplitude: float,
    *,
    mode: tuple[int, ...] = (1,),
) -> FieldCollection:
    """HCS plus ``amplitude * sin(2 pi m . x / L)`` in one field (``n, ux, uy`` or ``T``)."""
    if field not in FIELD_NAMES:
        msg = f"field must be one of {FIELD_NAMES}, got {field!r}"
        raise ValueError(msg)
    if len(mode) != grid.dim:
        msg = f"mode needs {grid.dim} integers for this grid, got {mode!r}"
        raise ValueError(msg)
    data = hcs_state(grid).data.copy()
    phase = sum(
        2 * math.pi * m * c / (hi - lo)
        for m, c, (lo, hi) in zip(
            mode, np.moveaxis(grid.cell_coords, -1, 0), grid.axes_bounds, strict=True
        )
    )
    data[FIELD_NAMES.index(field)] += amplitude * np.sin(phase)
    return fields_from_array(grid, _enforce_constraints(data))


def analytic_shear_state(grid: CartesianGrid, state: FreeShearTheory) -> FieldCollection:
    """The paper's small-amplitude shear state (flow along y, gradients along x)."""
    lo, hi = grid.axes_bounds[0]
    if not math.isclose(hi - lo, state.l_M, rel_tol=1e-12):
        msg = f"grid length {hi - lo} differs from the theory's box l_M = {state.l_M}"
        raise ValueError(msg)
    x = grid.cell_coords[..., 0]
    prof = state.profiles(x)
    data = np.stack([prof[k] for k in FIELD_NAMES])
    return fields_from_array(grid, _enforce_constraints(data))


def initial_state(initial: InitialCondition, grid: CartesianGrid, scene: Scene) -> FieldCollection:
    """The py-pde state on ``grid`` that the description ``initial`` names."""
    if isinstance(initial, HCSNoise):
        return hcs_with_noise(grid, initial.amplitude, initial.seed)
    if isinstance(initial, HCSMode):
        mode = initial.mode if len(initial.mode) == grid.dim else (*initial.mode, 0)
        return hcs_with_mode(grid, initial.field, initial.amplitude, mode=mode)
    if isinstance(initial, AnalyticShear):
        return analytic_shear_state(grid, scene.theory("paper"))
    if isinstance(initial, GivenState):
        if initial.state is None:
            msg = "GivenState needs a state (a FieldCollection of n, ux, uy, T)"
            raise ValueError(msg)
        return initial.state.copy()
    msg = f"no PDE initial state for the initial condition {initial.kind!r}"
    raise ValueError(msg)
