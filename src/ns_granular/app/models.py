"""The registry of models: every description :func:`ns_granular.app.solve.solve`, the
sweeps and the command line can run, cheapest first.

The entries are the :class:`~ns_granular.core.model.Model` objects themselves, each from
its family's package; their names are :data:`ns_granular.core.names.SOLVE_MODEL_NAMES`.
:func:`registered` adds a model for the duration of a block (a model of one's own, a
test's toy).  In order:

>>> from ns_granular.app.models import MODELS
>>> [m.name for m in MODELS.values()][:3]
['paper', 'wnl', 'newton']
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from dsmc.interface import DSMC
from ns_granular.core.model import Model
from ns_granular.core.names import SOLVE_MODEL_NAMES
from ns_granular.core.registry import lookup, registry
from ns_granular.core.theory_models import PAPER, WNL
from ns_granular.kinetic.interface import BOLTZMANN, KINETIC
from ns_granular.navier_stokes.interface import EVOLVE_1D, EVOLVE_2D, NEWTON

__all__ = ["MODELS", "get_model", "registered"]

#: The models, cheapest first (the order ``solve`` tries them in).
MODELS: dict[str, Model] = registry(
    "model",
    SOLVE_MODEL_NAMES,
    {m.name: m for m in (PAPER, WNL, NEWTON, EVOLVE_1D, EVOLVE_2D, KINETIC, BOLTZMANN, DSMC)},
)


def get_model(name: str) -> Model:
    """The registered model ``name``; a ValueError that lists the registered names."""
    return lookup(MODELS, name, "model")


@contextlib.contextmanager
def registered(model: Model) -> Iterator[Model]:
    """Register ``model`` (after the others: the most expensive) within the block."""
    if model.name in MODELS:
        msg = f"a model {model.name!r} is registered already: {MODELS[model.name]!r}"
        raise ValueError(msg)
    MODELS[model.name] = model
    try:
        yield model
    finally:
        del MODELS[model.name]
