"""The timing of the DSMC's shear-state protocol (:mod:`dsmc.shear`), in collisions per
particle: light, so that a run can be planned (:mod:`dsmc.interface`) without compiling
the simulation."""

from __future__ import annotations

from ns_granular.core.scene import Scene

__all__ = [
    "BATCH_RELAXATIONS",
    "MIN_WINDOW_TAU",
    "SETTLE_RELAXATIONS",
    "WINDOW_RELAXATIONS",
    "relaxation_tau",
]

#: Relaxation times 1/(2 sigma) of the shear amplitude waited, once the state is
#: labelled shear, before averaging (the default ``settle``), by starting state.
SETTLE_RELAXATIONS = {"homogeneous": 6.0, "theory": 4.0}
#: Default window in relaxation times, and its floor in collisions per particle.
WINDOW_RELAXATIONS = 8.0
MIN_WINDOW_TAU = 200.0
#: Batch length of the batch-means errors, in relaxation times of the amplitude
#: (shorter batches under-estimate the error; see dsmc.statistics).
BATCH_RELAXATIONS = 2.0


def relaxation_tau(scene: Scene) -> float:
    r"""Relaxation time of the shear amplitude, :math:`1/(2\sigma)` in collisions per
    particle (:math:`\tau \approx (2+d)s/2`), :math:`\sigma` the linear growth rate in s
    (:attr:`ns_granular.core.scene.Scene.shear_rate`)."""
    return (2 + scene.dim) / 2 / (2 * scene.shear_rate)
