"""The status codes of every result (:class:`~ns_granular.core.results.RunResult`),
after scipy's ``OdeResult``: light, so that the command line maps them to exit codes
without importing the models."""

from __future__ import annotations

__all__ = [
    "STATUS_FAILED",
    "STATUS_INTERRUPTED",
    "STATUS_STOPPED",
    "STATUS_SUCCESS",
    "STATUS_WORDS",
]

#: The run did what was asked (converged, finished its schedule).
STATUS_SUCCESS = 0
#: The run stopped before converging (time, step, wall-time or tau budget).
STATUS_STOPPED = 1
#: The run was stopped by SIGINT or SIGTERM; the result holds what it reached.
STATUS_INTERRUPTED = 2
#: The computation failed (no convergence to the asked state, a blow-up).
STATUS_FAILED = -1
#: Every status, in words.
STATUS_WORDS = {
    STATUS_SUCCESS: "converged",
    STATUS_STOPPED: "stopped early",
    STATUS_INTERRUPTED: "interrupted",
    STATUS_FAILED: "failed",
}
