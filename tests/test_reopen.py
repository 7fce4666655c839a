"""A lost sound card: said once, reopened with the backoff, back said once (driven by time)."""

from __future__ import annotations

from app.live.health import Reopener
from devices.recovery import BACKOFF_S


class Card:
    def __init__(self) -> None:
        self.error: str | None = None
        self.plugged = True
        self.opens = 0

    def healthy(self) -> bool:
        return self.error is None

    def open(self) -> None:
        self.opens += 1
        if not self.plugged:
            raise OSError("no such device")
        self.error = None


def test_lost_is_said_once_then_reopened_with_backoff_and_back_is_said_once() -> None:
    events: list[tuple[str, str, str]] = []
    r, card = Reopener("audio", lambda *e: events.append(e)), Card()
    assert r.check(card, 0.0) is None
    card.error, card.plugged = "the audio stream stopped", False
    assert r.check(card, 1.0) == ("lost", "audio lost")
    assert r.check(card, 1.0 + BACKOFF_S[0] / 2) is None and card.opens == 0  # waits first
    assert r.check(card, 1.0 + BACKOFF_S[0]) is None and card.opens == 1  # still unplugged
    t = 1.0 + BACKOFF_S[0]
    assert r.check(card, t + BACKOFF_S[1] - 0.01) is None and card.opens == 1  # the next wait
    card.plugged = True
    assert r.check(card, t + BACKOFF_S[1]) == ("info", "audio back")
    assert r.check(card, t + 5.0) is None and r.lost == 1
    assert [e[0] for e in events] == ["error", "error", "info"]
    assert "reopen failed (no such device)" in events[1][2]


def test_failed_reopens_are_logged_a_few_times_only() -> None:
    events: list[tuple[str, str, str]] = []
    r, card = Reopener("audio", lambda *e: events.append(e)), Card()
    card.error, card.plugged = "gone", False
    r.check(card, 0.0)
    for k in range(1, 40):
        r.check(card, 10.0 * k)
    assert card.opens == 39 and len([e for e in events if "reopen failed" in e[2]]) == 3


class SelfHealing:
    """A device that retries on its own thread (as TimedSink does): never opened from here."""

    def __init__(self) -> None:
        self.error: str | None = None

    def healthy(self) -> bool:
        return self.error is None


def test_a_device_that_reopens_itself_is_watched_not_reopened() -> None:
    events: list[tuple[str, str, str]] = []
    r = Reopener("vibration", lambda *e: events.append(e), source="haptics", reopens_itself=True)
    dev = SelfHealing()
    dev.error = "OSError: [Errno 5] Input/output error"
    assert r.check(dev, 0.0) == ("lost", "vibration lost")
    assert r.check(dev, 10.0) is None  # still down; nothing said twice
    dev.error = None
    assert r.check(dev, 10.1) == ("info", "vibration back") and (r.lost, r.back) == (1, 1)
    assert events[0] == (
        "error",
        "haptics",
        "vibration device lost (OSError: [Errno 5] Input/output error); reopening",
    )


def test_a_device_with_no_way_back_is_lost_once_for_the_walk() -> None:
    events: list[tuple[str, str, str]] = []
    r = Reopener("vibration", lambda *e: events.append(e), can_return=False)
    card = Card()
    card.error = "gone"
    assert r.check(card, 0.0) == ("lost", "vibration lost")
    assert all(r.check(card, float(k)) is None for k in range(1, 30)) and card.opens == 0
    assert events == [("error", "vibration", "vibration device lost (gone)")]
