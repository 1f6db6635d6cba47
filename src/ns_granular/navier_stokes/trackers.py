"""py-pde trackers for the theta-rescaled runs: steady state, guard, conservation, budget.

Each tracker is called at its own interrupts (in scaled time s).  Trackers that end a
run raise :class:`pde.trackers.base.FinishedSimulation` and record why in
:attr:`stop_reason`; the guard raises :class:`SimulationBlowUp` instead, with the field,
the cell and the time.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pde.fields.base import FieldBase
from pde.trackers.base import FinishedSimulation, TrackerBase

from ns_granular.core.observables import FIELD_NAMES

__all__ = [
    "BudgetTracker",
    "ConservationTracker",
    "GuardTracker",
    "ResidualTracker",
    "SimulationBlowUp",
]

logger = logging.getLogger(__name__)

#: Relative drift of <n T> from one that the conservation monitor warns about.
NT_DRIFT_WARN = 1e-6


class SimulationBlowUp(RuntimeError):
    """A run produced NaN, infinite, or non-positive density or temperature."""


class ResidualTracker(TrackerBase):
    r"""Stop when the largest evolution rate falls below ``tol``; optionally show progress.

    In the theta-rescaled frame the free shear state and the HCS are steady, so
    :math:`\max|\partial_s f|` over all fields is a direct residual.  The progress bar
    (tqdm) shows the residual and the fraction of the way to ``tol`` on a log scale, so
    it ends full when the steady state is reached, not at the fraction of ``s_max``.

    Parameters
    ----------
    rhs
        Compiled right-hand side ``rhs(data, t)``.
    tol
        Residual (max norm, per unit s) at which the run stops.
    interrupts
        py-pde interrupt specification (an interval in s).
    progress
        Show a tqdm bar.
    """

    name = "ns_granular_residual"  # py-pde's own "steady_state" tracker keeps its name

    def __init__(
        self,
        rhs: Callable[..., NDArray[np.float64]],
        tol: float,
        interrupts: Any = 1,
        *,
        progress: bool = False,
    ):
        super().__init__(interrupts=interrupts)
        self.rhs = rhs
        self.tol = float(tol)
        self.residual = float("inf")
        self.reached_at: float | None = None
        self._progress = progress
        self._bar: Any = None
        self._start: float | None = None

    def handle(self, field: FieldBase, t: float) -> None:
        self.residual = float(np.max(np.abs(self.rhs(field.data, float(t)))))
        if self._progress:
            self._show(t)
        if self.residual < self.tol:
            self.reached_at = t
            msg = f"steady state at s = {t:.6g} (residual {self.residual:.3g} < {self.tol:.3g})"
            raise FinishedSimulation(msg)

    def _show(self, t: float) -> None:
        from tqdm.auto import tqdm

        res = max(self.residual, self.tol)
        if self._bar is None:
            self._start = max(res, self.tol * 10)
            self._bar = tqdm(
                total=100,
                desc="to steady",
                leave=False,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}{postfix}",
            )
        assert self._start is not None
        # the share of the decades of residual from the start to tol; never falls back
        # (the residual grows while the shear mode grows from noise)
        frac = math.log(self._start / res) / math.log(self._start / self.tol)
        self._bar.n = max(self._bar.n, round(100 * min(max(frac, 0.0), 1.0)))
        self._bar.set_postfix_str(f"s={t:.4g} residual={self.residual:.2e}", refresh=True)

    def finalize(self, info: dict | None = None) -> None:
        super().finalize(info)
        if self._bar is not None:
            self._bar.close()


class GuardTracker(TrackerBase):
    """Stop with :class:`SimulationBlowUp` on NaN/inf or non-positive n or T."""

    name = "ns_granular_guard"

    def __init__(
        self,
        grid_coords: NDArray[np.float64],
        interrupts: Any = 1,
        *,
        field_names: tuple[str, ...] = FIELD_NAMES,
    ):
        super().__init__(interrupts=interrupts)
        self.coords = grid_coords
        self.field_names = field_names

    def handle(self, field: FieldBase, t: float) -> None:
        data = field.data
        for k, name in enumerate(self.field_names):
            f = data[k]
            bad = ~np.isfinite(f)
            if name in ("n", "T"):
                bad |= ~(f > 0)
            if np.any(bad):
                idx = np.unravel_index(int(np.argmax(bad)), f.shape)
                where = self.coords[idx]
                msg = (
                    f"field {name} became {f[idx]!r} at cell {tuple(int(i) for i in idx)} "
                    f"(l = {np.round(where, 4).tolist()}) by s = {t:.6g}: the run blew up. "
                    f"Use a smaller time step or a finer grid; if it blows up at the same s "
                    f"whatever the step and grid, the density itself collapses (clustering), "
                    f"which Navier-Stokes cannot follow: use a smaller L/L_c"
                )
                raise SimulationBlowUp(msg)


class ConservationTracker(TrackerBase):
    """Record mass, momentum and <n T> over time; warn when <n T> drifts from one."""

    name = "ns_granular_conservation"

    def __init__(self, interrupts: Any = 1):
        super().__init__(interrupts=interrupts)
        self.times: list[float] = []
        self.mass: list[float] = []
        self.momentum: list[tuple[float, float]] = []
        self.mean_nT: list[float] = []
        self._warned = False

    def handle(self, field: FieldBase, t: float) -> None:
        n, ux, uy, T = field.data
        self.times.append(t)
        self.mass.append(float(n.mean()))
        self.momentum.append((float((n * ux).mean()), float((n * uy).mean())))
        nT = float((n * T).mean())
        self.mean_nT.append(nT)
        if abs(nT - 1) > NT_DRIFT_WARN and not self._warned:
            logger.warning("<n T> = %.10g drifted from 1 at s = %.6g", nT, t)
            self._warned = True

    def mass_drift(self) -> float:
        """Largest relative change of the total mass over the recorded times."""
        m = np.asarray(self.mass)
        return float(np.max(np.abs(m / m[0] - 1))) if m.size else 0.0


class BudgetTracker(TrackerBase):
    """Stop a run once it has used ``wall_s`` seconds of wall time."""

    name = "ns_granular_budget"

    def __init__(self, wall_s: float, interrupts: Any = 1):
        super().__init__(interrupts=interrupts)
        self.wall_s = float(wall_s)
        self.exhausted = False
        self._t0 = time.perf_counter()

    def initialize(self, field: FieldBase, info: dict | None = None) -> float:
        self._t0 = time.perf_counter()
        return super().initialize(field, info)

    def handle(self, field: FieldBase, t: float) -> None:
        if time.perf_counter() - self._t0 > self.wall_s:
            self.exhausted = True
            msg = f"wall-time budget of {self.wall_s:g} s exhausted at s = {t:.6g}"
            raise FinishedSimulation(msg)
