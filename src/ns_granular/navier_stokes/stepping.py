r"""Fixed-step explicit time integration on the scheme kernels, compiled once per kernel.

Time is the scaled time ``s`` of :mod:`ns_granular.navier_stokes.pde`; the state is the
raw ``(4, Nx, Ny)`` data of the fields ``n, ux, uy, T`` and the right-hand side is the
scheme kernel ``kernel(data, out, lx, ly, params) -> beta`` of
:mod:`ns_granular.navier_stokes.schemes`.

py-pde's fixed-step solvers compile a new stepper for every run, with the time step and
the right-hand side frozen into it as constants, so that each run compiles the scheme
kernel again.  The steppers here take the step, the box and the parameters at run
time, and the kernel (a numba dispatcher) as an argument: numba compiles each of them
once per kernel and process.  :class:`KernelSolver` puts them behind py-pde's solver
interface (its :class:`~pde.solvers.Controller` and trackers run unchanged).  The
reference for both is py-pde's own :class:`~pde.solvers.EulerSolver` and
:class:`~pde.solvers.RungeKuttaSolver` on the model's right-hand side.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import NDArray
from pde import FieldCollection
from pde.solvers import SolverBase

from ns_granular.navier_stokes.pde import GranularNavierStokes

__all__ = ["KernelSolver", "euler_steps", "rk4_steps"]

Array = NDArray[np.float64]


@nb.njit(inline="always")
def _axpy(out: Array, y: Array, a: float, x: Array) -> None:
    """``out = y + a x`` on flat views of C-contiguous arrays."""
    fo, fy, fx = out.reshape(out.size), y.reshape(y.size), x.reshape(x.size)
    for i in range(fo.size):
        fo[i] = fy[i] + a * fx[i]


@nb.njit
def euler_steps(
    kernel: Any, data: Array, lx: float, ly: float, params: Array, dt: float, steps: int
) -> None:
    r"""``steps`` forward-Euler steps of ``data`` in place.

    .. math:: y_{k+1} = y_k + \Delta s\, f(y_k)
    """
    rate = np.empty_like(data)
    for _ in range(steps):
        kernel(data, rate, lx, ly, params)
        _axpy(data, data, dt, rate)


@nb.njit
def rk4_steps(
    kernel: Any, data: Array, lx: float, ly: float, params: Array, dt: float, steps: int
) -> None:
    r"""``steps`` classical Runge-Kutta steps of ``data`` in place.

    .. math::
        y_{k+1} = y_k + \frac{\Delta s}{6}(k_1 + 2k_2 + 2k_3 + k_4),\quad
        k_1 = f(y_k),\ k_2 = f(y_k + \tfrac{\Delta s}{2}k_1),\
        k_3 = f(y_k + \tfrac{\Delta s}{2}k_2),\ k_4 = f(y_k + \Delta s\,k_3)
    """
    k1, k2, k3, k4 = (
        np.empty_like(data),
        np.empty_like(data),
        np.empty_like(data),
        np.empty_like(data),
    )
    stage = np.empty_like(data)
    for _ in range(steps):
        kernel(data, k1, lx, ly, params)
        _axpy(stage, data, 0.5 * dt, k1)
        kernel(stage, k2, lx, ly, params)
        _axpy(stage, data, 0.5 * dt, k2)
        kernel(stage, k3, lx, ly, params)
        _axpy(stage, data, dt, k3)
        kernel(stage, k4, lx, ly, params)
        _axpy(k1, k1, 2.0, k2)
        _axpy(k1, k1, 2.0, k3)
        _axpy(k1, k1, 1.0, k4)
        _axpy(data, data, dt / 6.0, k1)


class KernelSolver(SolverBase):
    """py-pde solver taking fixed steps of ``method`` on the model's scheme kernel.

    Parameters
    ----------
    pde
        The Navier-Stokes model whose ``scheme.kernel`` is the right-hand side.
    method
        The stepping function, :func:`euler_steps` or :func:`rk4_steps`.
    """

    name = "ns_granular_kernel"

    def __init__(self, pde: GranularNavierStokes, method: Callable[..., None]) -> None:
        if not isinstance(pde, GranularNavierStokes):
            msg = f"KernelSolver steps a GranularNavierStokes model, got {type(pde).__name__}"
            raise TypeError(msg)
        super().__init__(pde, backend="numba")
        self.model = pde
        self.method = method
        self.info["method"] = getattr(method, "__name__", repr(method))

    def compile(self, state: FieldCollection) -> None:
        """Compile the stepper for ``state``'s kernel now (zero steps on a copy), so that
        a run's wall time is the stepping's."""
        shape, lx, ly, params = self.model.kernel_args(state)
        data = state.data.reshape(shape).copy()
        self.method(self.model.scheme.kernel, data, lx, ly, params, 1.0, 0)

    def make_stepper(  # type: ignore[override]
        self, state: FieldCollection, dt: float | None = None
    ) -> Callable[[FieldCollection, float, float], float]:
        """The function ``stepper(state, s_start, s_end) -> s`` that advances a state
        in place by whole steps ``dt`` (py-pde's convention: the number of steps closest
        to the interval, at least one)."""
        if dt is None or not (np.isfinite(dt) and dt > 0):
            msg = f"KernelSolver needs a positive time step, got dt = {dt!r}"
            raise ValueError(msg)
        self.model.check_state(state)
        shape, lx, ly, params = self.model.kernel_args(state)
        kernel, method, step = self.model.scheme.kernel, self.method, float(dt)
        self.info.update(dt=step, steps=0, dt_adaptive=False, stochastic=False)

        def stepper(field: FieldCollection, t_start: float, t_end: float) -> float:
            steps = max(1, round((t_end - t_start) / step))
            # py-pde's data are a view that skips the ghost cells: step a contiguous copy
            data = np.ascontiguousarray(field.data).reshape(shape)
            method(kernel, data, lx, ly, params, step, steps)
            field.data[...] = data.reshape(field.data.shape)
            self.info["steps"] += steps
            return t_start + steps * step

        return stepper
