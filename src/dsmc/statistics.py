r"""Error bars of time series from a run: batch means and the autocorrelation time.

A DSMC observable sampled every few collisions per particle is strongly correlated in
time (the shear amplitude relaxes over hundreds of collisions per particle near
threshold), so its standard error is not ``std / sqrt(n)``.  Two estimates are made and
the larger is reported:

* **batch means**: the series is cut into ``B`` consecutive batches, each at least
  ``min_batch`` samples long (the caller passes a few relaxation times), and the error
  is the spread of the batch means over :math:`\sqrt B`;
* **autocorrelation**: Sokal's windowed integrated autocorrelation time
  :math:`\tau_{int} = 1/2 + \sum_{t=1}^{M}\rho(t)`, with the smallest window
  :math:`M \ge c\,\tau_{int}(M)`, gives the error :math:`\sqrt{2\tau_{int}\sigma^2/n}`.

For a series that holds fewer than :data:`MIN_BATCHES` batches of the requested
length (rounded to the nearest whole number) the estimate is flagged ``rough``, and
:data:`MIN_BATCHES` shorter batches are used.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["MIN_BATCHES", "Estimate", "autocorrelation_time", "ensemble_estimate", "estimate"]

#: Sokal's window constant: M >= c tau_int.
SOKAL_C = 5.0
#: Fewest batches for a batch-means error; fewer make the error bar rough.
MIN_BATCHES = 4
#: Most batches (more only shortens them towards the correlation time).
MAX_BATCHES = 16


@dataclass(frozen=True)
class Estimate:
    """A mean with its standard error and how it was obtained.

    Attributes
    ----------
    mean, stderr
        The mean and its standard error (the larger of the two estimates).
    tau_int
        Integrated autocorrelation time in samples.
    batches
        Number of batches used for batch means.
    rough
        Fewer than :data:`MIN_BATCHES` batches of the requested length fitted.
    """

    mean: float
    stderr: float
    tau_int: float
    batches: int
    rough: bool


def autocorrelation_time(x: ArrayLike, *, c: float = SOKAL_C) -> float:
    """Sokal's windowed integrated autocorrelation time of ``x``, in samples (>= 1/2)."""
    a = np.asarray(x, dtype=float)
    n = a.size
    if n < 2:
        msg = f"need at least 2 samples for an autocorrelation time, got {n}"
        raise ValueError(msg)
    d = a - a.mean()
    var = float(d @ d) / n
    if var == 0:
        return 0.5
    f = np.fft.rfft(d, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n] / (n * var)
    tau = 0.5
    for m in range(1, n):
        tau += acf[m]
        if m >= c * tau:
            break
    return max(float(tau), 0.5)


def estimate(x: ArrayLike, *, min_batch: int = 1) -> Estimate:
    """Mean of a correlated series and its standard error (see the module docstring)."""
    a = np.asarray(x, dtype=float)
    n = a.size
    if n < 2 * MIN_BATCHES:
        msg = f"need at least {2 * MIN_BATCHES} samples for an error bar, got {n}"
        raise ValueError(msg)
    if not np.all(np.isfinite(a)):
        msg = "the series holds NaN or infinite values"
        raise ValueError(msg)
    length = max(int(min_batch), n // MAX_BATCHES, 1)
    batches = round(n / length)  # batches within half a batch of the requested length
    rough = batches < MIN_BATCHES
    batches = max(batches, MIN_BATCHES)
    edges = np.linspace(0, n, batches + 1).astype(int)
    means = np.array([a[i:j].mean() for i, j in itertools.pairwise(edges)])
    bm = float(np.std(means, ddof=1)) / math.sqrt(batches)
    tau = autocorrelation_time(a)
    ac = math.sqrt(2 * tau * float(np.var(a)) / n)
    return Estimate(float(a.mean()), max(bm, ac), tau, batches, rough)


def ensemble_estimate(means: ArrayLike, stderrs: ArrayLike) -> tuple[float, float]:
    """Mean of K independent runs and its error.

    The error is the spread over the runs divided by :math:`\\sqrt K`, but never less
    than the runs' own errors combined, :math:`\\sqrt{\\sum\\sigma_i^2}/K` (with two or
    three seeds the spread alone is itself very uncertain).
    """
    m = np.asarray(means, dtype=float)
    e = np.asarray(stderrs, dtype=float)
    k = m.size
    if k == 0:
        msg = "an ensemble needs at least one run"
        raise ValueError(msg)
    combined = float(np.sqrt(np.sum(e**2))) / k
    if k == 1:
        return float(m[0]), combined
    return float(m.mean()), max(float(np.std(m, ddof=1)) / math.sqrt(k), combined)
