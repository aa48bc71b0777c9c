"""Run failures that are not bad input: the study was valid, but the run could not produce a
result (a diverging or non-finite state, a solver that gave up). The app layer turns these into
exit code 1 with the message; they never carry YAML keys. No I/O here."""
from __future__ import annotations


class RunFailure(RuntimeError):
    """A valid study whose run failed; `str(exc)` is one line for the user."""


class DivergenceError(RunFailure):
    """The state became non-finite or exploded. `time_s`: the first output time at which it did."""

    def __init__(self, message: str, time_s: float | None = None):
        super().__init__(message)
        self.time_s = time_s


class SolverError(RunFailure):
    """An integrator or optimiser failed (CVODES error test, IPOPT failure …), with its message."""
