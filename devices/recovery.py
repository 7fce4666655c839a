"""One way back from a lost device or a failed call: retries whose waits grow, then repeat.

Every part of the product that loses something it needs (the camera, the model, the sound
card, the vibration device) waits with the same `Backoff` before trying again, from the same
table, so a device that is unplugged for good costs a retry every few seconds and one that
comes back is back within a fraction of a second. The caller says what time it is, so the rule
is tested without waiting; what is announced to the walker (lost, back) stays with the caller.
"""

from __future__ import annotations

BACKOFF_S = (0.2, 0.5, 1.0, 2.0, 3.0)  # waits before the 1st, 2nd, ... retry; the last repeats


class Backoff:
    """Retry timing after failures in a row: after the n-th failure the next attempt is due
    `waits[n - 1]` later (the last wait repeating); `reset()` starts again at the first."""

    def __init__(self, waits: tuple[float, ...] = BACKOFF_S) -> None:
        if not waits or any(w < 0 for w in waits):
            raise ValueError(f"backoff waits must be non-negative seconds, found {waits}")
        self.waits = waits
        self.failures = 0  # in a row, since the last reset
        self.retry_at = float("-inf")

    def failed(self, now: float) -> float:
        """One more failure at `now`: the wait before the next attempt (also `retry_at`)."""
        wait = self.waits[min(self.failures, len(self.waits) - 1)]
        self.failures += 1
        self.retry_at = now + wait
        return wait

    def due(self, now: float) -> bool:
        """Whether the next attempt may be made at `now`."""
        return now >= self.retry_at

    def reset(self) -> int:
        """A success (or a fresh loss): the failures before it; the next wait is the first."""
        n, self.failures, self.retry_at = self.failures, 0, float("-inf")
        return n
