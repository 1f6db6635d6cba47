"""The fixed-step steppers on the scheme kernels against py-pde's own solvers on the
model's jitted right-hand side: the same steps, so agreement to round-off."""

from __future__ import annotations

import numpy as np
import pytest
from pde.solvers import Controller, EulerSolver, RungeKuttaSolver

from ns_granular.navier_stokes.initial import fields_from_array, hcs_state
from ns_granular.navier_stokes.pde import GranularNS1D, GranularNS2D, make_grid
from ns_granular.navier_stokes.stepping import KernelSolver, euler_steps, rk4_steps

#: Equal sums of equal terms in a different order, over a few hundred steps.
STEPPING_AGREEMENT = 1e-12
PAIRS = {"euler": (euler_steps, EulerSolver), "rk4": (rk4_steps, RungeKuttaSolver)}


def _perturbed(grid, rng):
    data = hcs_state(grid).data.copy()
    data[0] += 0.1 * rng.uniform(-1, 1, grid.shape)
    data[1:3] += 0.2 * rng.standard_normal((2, *grid.shape))
    return fields_from_array(grid, data)


@pytest.mark.parametrize(
    ("method", "model", "grid_dim", "scheme"),
    [("euler", GranularNS2D, 2, "fd2"), ("rk4", GranularNS1D, 1, "spectral")],
)
def test_kernel_steppers_take_py_pdes_steps(method, model, grid_dim, scheme, rng) -> None:
    eq = model(0.9, 2, scheme=scheme)
    state = _perturbed(make_grid(17.0, 17, grid_dim), rng)
    steps_fn, reference = PAIRS[method]
    dt, s_end = 0.01, 1.5  # several tracker intervals of py-pde's controller
    ours = Controller(KernelSolver(eq, steps_fn), t_range=s_end, tracker=None)
    theirs = Controller(reference(eq, backend="numba"), t_range=s_end, tracker=None)
    a, b = ours.run(state, dt=dt), theirs.run(state, dt=dt)
    assert ours.solver.info["steps"] == theirs.solver.info["steps"] == round(s_end / dt)
    assert np.max(np.abs(a.data - state.data)) > 1e-3  # the state has moved
    np.testing.assert_allclose(a.data, b.data, rtol=0, atol=STEPPING_AGREEMENT)


def test_kernel_solver_refuses_what_it_cannot_step(rng) -> None:
    eq = GranularNS1D(0.9, 2, scheme="fd2")
    state = _perturbed(make_grid(17.0, 17, 1), rng)
    with pytest.raises(ValueError, match="positive time step"):
        KernelSolver(eq, euler_steps).make_stepper(state, None)
    with pytest.raises(ValueError, match="CartesianGrid"):
        KernelSolver(eq, euler_steps).make_stepper(_perturbed(make_grid(17.0, 17, 2), rng), 0.1)
    with pytest.raises(TypeError, match="GranularNavierStokes"):
        KernelSolver(object(), euler_steps)  # type: ignore[arg-type]
