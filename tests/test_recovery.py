"""The one backoff every lost device and failed call retries with."""

from __future__ import annotations

import pytest

from devices.recovery import BACKOFF_S, Backoff


def test_waits_grow_then_repeat_and_a_success_starts_again() -> None:
    b = Backoff()
    assert b.due(0.0)
    waits = [b.failed(10.0) for _ in range(7)]
    assert waits == [*BACKOFF_S, BACKOFF_S[-1], BACKOFF_S[-1]]
    assert b.retry_at == 10.0 + BACKOFF_S[-1]
    assert not b.due(10.0 + BACKOFF_S[-1] - 0.01) and b.due(10.0 + BACKOFF_S[-1])
    assert b.reset() == 7 and b.failures == 0 and b.due(-1e9)
    assert b.failed(0.0) == BACKOFF_S[0]


def test_bad_tables_are_refused() -> None:
    for waits in ((), (0.2, -1.0)):
        with pytest.raises(ValueError):
            Backoff(waits)
