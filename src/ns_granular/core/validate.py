"""Input validation shared by the package: every error names the value and its range.

A bad parameter raises :class:`ParameterError`, whose message names the parameter by
its field name (``tau_max``); a caller that spells parameters otherwise (the command
line: ``--tau-max``) renders the same message with its own names.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

ALLOWED_DIMS = (2, 3)


class ParameterError(ValueError):
    """A bad value of one or more named parameters.

    Parameters
    ----------
    template
        The message, with each parameter as a ``{field}`` placeholder (literal braces
        doubled).
    *fields
        The field names the placeholders stand for.

    Examples
    --------
    >>> err = ParameterError("{tau_max} must be positive, got -1", "tau_max")
    >>> str(err)
    'tau_max must be positive, got -1'
    >>> err.render(lambda field: "--" + field.replace("_", "-"))
    '--tau-max must be positive, got -1'
    """

    def __init__(self, template: str, *fields: str) -> None:
        self.template = template
        self.fields = fields
        super().__init__(self.render(str))

    def render(self, spell: Callable[[str], str]) -> str:
        """The message with every parameter spelt by ``spell(field)``."""
        return self.template.format(**{f: spell(f) for f in self.fields})


def _literal(value: object) -> str:
    """``repr(value)`` safe inside a :class:`ParameterError` template."""
    return repr(value).replace("{", "{{").replace("}", "}}")


#: What the vectorised formulas return: a float for scalar input, an array otherwise.
FloatOrArray = float | NDArray[np.float64]


@overload
def float_or_array(x: NDArray[np.float64], scalar: bool) -> FloatOrArray: ...
@overload
def float_or_array(x: float, scalar: bool) -> FloatOrArray: ...
def float_or_array(x: FloatOrArray, scalar: bool) -> FloatOrArray:
    """Return a python float for scalar input, an array otherwise."""
    return float(np.asarray(x)) if scalar else np.asarray(x, dtype=float)


def check_alpha(alpha: ArrayLike, *, inelastic: bool = False) -> tuple[NDArray[np.float64], bool]:
    """Validate the coefficient of restitution element-wise.

    Parameters
    ----------
    alpha
        Scalar or array of restitution coefficients.
    inelastic
        If true, ``alpha = 1`` is rejected too, for quantities (like the critical length
        of the shear instability) that only exist for inelastic collisions.

    Returns
    -------
    tuple
        The values as a float array, and whether the input was a scalar.
    """
    arr = np.asarray(alpha, dtype=float)
    upper_ok = arr < 1 if inelastic else arr <= 1
    bad = ~(np.isfinite(arr) & (arr > 0) & upper_ok)
    if np.any(bad):
        values = arr[bad].ravel()[:5].tolist()
        if inelastic and np.all(arr[bad] == 1):
            msg = (
                f"alpha = 1 (elastic) has zero cooling rate: the homogeneous cooling state "
                f"has no shear instability and no finite critical length; "
                f"use 0 < alpha < 1, got {values}"
            )
        else:
            interval = "(0, 1)" if inelastic else "(0, 1]"
            msg = f"alpha must lie in {interval}, got {values}"
        raise ValueError(msg)
    return arr, arr.ndim == 0


def check_dim(dim: int) -> int:
    """Validate the dimension: 2 (hard disks) or 3 (hard spheres)."""
    if isinstance(dim, bool) or not isinstance(dim, int | np.integer) or dim not in ALLOWED_DIMS:
        msg = f"dim must be 2 (disks) or 3 (spheres), got {dim!r}"
        raise ValueError(msg)
    return int(dim)


def check_positive(value: float, name: str) -> float:
    """Validate a positive finite scalar."""
    v = float(value)
    if not (np.isfinite(v) and v > 0):
        raise ParameterError(f"{{{name}}} must be positive and finite, got {_literal(value)}", name)
    return v


def check_positive_array(value: ArrayLike, name: str) -> tuple[NDArray[np.float64], bool]:
    """Validate that every element of ``value`` is finite and positive."""
    arr = np.asarray(value, dtype=float)
    bad = ~(np.isfinite(arr) & (arr > 0))
    if np.any(bad):
        got = _literal(arr[bad].ravel()[:5].tolist())
        raise ParameterError(f"{{{name}}} must be positive and finite, got {got}", name)
    return arr, arr.ndim == 0


#: Largest seed (or other integer) that netCDF attributes can store (int64).
INT64_MAX = 2**63 - 1


def check_integer(
    value: object, name: str, *, minimum: int | None = None, maximum: int = INT64_MAX
) -> int:
    """Validate an integer option (no bools, no fractional floats) within a range."""
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool)
    if not ok and isinstance(value, float | np.floating) and float(value).is_integer():
        ok = True
    if not ok:
        raise ParameterError(f"{{{name}}} must be an integer, got {_literal(value)}", name)
    v = int(value)  # type: ignore[call-overload]
    if (minimum is not None and v < minimum) or v > maximum:
        lo = "-inf" if minimum is None else str(minimum)
        raise ParameterError(f"{{{name}}} must lie in [{lo}, {maximum}], got {v}", name)
    return v


#: Fraction of the machine's physical memory a single run may plan to use.
MEMORY_FRACTION = 0.5


def physical_memory() -> int:
    """Physical memory of the machine in bytes (a large number where unknown)."""
    import os

    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 2**62


def check_memory(nbytes: float, what: str, remedy: str, *fields: str) -> None:
    """Refuse up front a run whose estimated memory exceeds half the machine's.

    ``remedy`` is a :class:`ParameterError` template over ``fields``
    (``"reduce {grid}"``).
    """
    limit = MEMORY_FRACTION * physical_memory()
    if nbytes > limit:
        raise ParameterError(
            f"{what} needs about {nbytes / 2**30:.3g} GiB, more than {MEMORY_FRACTION:.0%} of "
            f"this machine's {physical_memory() / 2**30:.3g} GiB; {remedy}",
            *fields,
        )
