"""The stop of a run by a signal: light, so that the command line can catch it
without importing the models."""

from __future__ import annotations

from pathlib import Path

__all__ = ["RunInterrupted"]


class RunInterrupted(KeyboardInterrupt):
    """The run was stopped by SIGINT / SIGTERM, after writing its checkpoint if it had
    one.

    A :class:`KeyboardInterrupt`, not an :class:`Exception`: no model's error handling
    catches it (a ``solve`` does not move on to the next model), and the command line
    exits 130.

    Attributes
    ----------
    checkpoint
        The checkpoint written before stopping, or ``None`` when the run had none.
    tau
        How far the run got, in collisions per particle.
    signum
        The signal that stopped it (2: SIGINT, 15: SIGTERM).
    """

    def __init__(
        self, message: str, *, checkpoint: Path | None, tau: float, signum: int = 2
    ) -> None:
        super().__init__(message)
        self.checkpoint = checkpoint
        self.tau = tau
        self.signum = signum
