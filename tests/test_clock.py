"""The live loop's clocks (devices/clock.py): the simulated one above all, on which the threaded
fault tests run."""

from __future__ import annotations

import threading
import time

import pytest

from app.live.queues import DropQueue
from devices.clock import Clock, ManualClock, SimClock


def test_time_stands_still_while_a_member_works() -> None:
    clock = SimClock()
    with clock.member():
        t0 = clock.now()
        time.sleep(0.05)  # real work, as long as it likes: no simulated time passes
        assert clock.now() == t0
        clock.sleep(2.5)
        assert clock.now() == pytest.approx(t0 + 2.5)
    assert clock.stalls == 0


def test_waits_end_at_their_deadline_or_when_their_event_is_set() -> None:
    clock = SimClock()
    t0 = clock.now()
    ev = threading.Event()
    woke: dict[str, float] = {}

    def setter() -> None:
        clock.sleep(1.0)
        ev.set()

    def waiter() -> None:
        woke["set"] = clock.now() if clock.wait(ev, 10.0) else float("nan")

    def timeout() -> None:
        never = threading.Event()
        woke["timeout"] = clock.now() if not clock.wait(never, 3.0) else float("nan")

    wall0 = time.monotonic()
    with clock.member():
        threads = [clock.spawn(f, f.__name__) for f in (setter, waiter, timeout)]
        for th in threads:
            clock.join(th, None)
    assert woke["set"] == pytest.approx(t0 + 1.0)  # the event, not the 10 s deadline
    assert woke["timeout"] == pytest.approx(t0 + 3.0)
    assert clock.now() == pytest.approx(t0 + 3.0)  # the last wait's end, no later
    assert time.monotonic() - wall0 < 2.0 and clock.stalls == 0  # 3 s simulated, not waited


def test_a_thread_outside_the_clock_is_seen_and_never_holds_it_back() -> None:
    clock = SimClock()
    t0 = clock.now()
    ev = threading.Event()
    woke: list[float] = []

    def waiter() -> None:
        if clock.wait(ev, 60.0):
            woke.append(clock.now())

    outside = threading.Thread(target=lambda: (time.sleep(0.05), ev.set()), daemon=True)
    with clock.member():
        th = clock.spawn(waiter, "waiter")
        outside.start()
        time.sleep(0.2)  # this member works meanwhile: time stands still
        clock.join(th, None)
        assert woke == [t0]  # set from outside, seen by the member that waited for it
        never = threading.Event()
        seen: list[bool] = []
        waiting = threading.Thread(target=lambda: seen.append(clock.wait(never, 60.0)))
        waiting.start()
        clock.sleep(5.0)  # a thread outside that waits longer does not stop time moving
        assert clock.now() == pytest.approx(t0 + 5.0) and waiting.is_alive()
        never.set()
        waiting.join(5.0)
    assert seen == [True] and clock.stalls == 0


def test_queue_and_join_waits_are_simulated() -> None:
    clock = SimClock()
    t0 = clock.now()
    q: DropQueue[int] = DropQueue(2, clock)
    with clock.member():
        assert q.get(5.0) is None and clock.now() == pytest.approx(t0 + 5.0)

        def producer() -> None:
            clock.sleep(1.0)
            q.put(7)

        th = clock.spawn(producer, "producer")
        assert q.get(10.0) == 7 and clock.now() == pytest.approx(t0 + 6.0)
        clock.join(th, None)
        q.put(1)
        q.put(2)
        stop = threading.Event()

        def consumer() -> None:
            clock.sleep(2.0)
            q.get(0.0)

        taker = clock.spawn(consumer, "consumer")
        assert q.put_wait(3, stop)  # waits for room until the consumer takes one, at +2 s
        assert clock.now() == pytest.approx(t0 + 8.0)
        clock.join(taker, None)
    assert clock.stalls == 0


def test_a_member_blocked_outside_the_clock_is_a_counted_stall() -> None:
    clock = SimClock(stall_wall_s=0.2)
    t0 = clock.now()
    release = threading.Event()
    with clock.member():
        # a bug: a member waits on the wall for something no thread will do in simulated time
        clock.spawn(lambda: release.wait(5.0) or None, "wedged")
        clock.sleep(1.0)  # time goes on without it after 0.2 s of the wall
        assert clock.now() == pytest.approx(t0 + 1.0)
    release.set()
    assert clock.stalls == 1


def test_the_wall_and_the_manual_clock_wait_as_they_say() -> None:
    wall = Clock()
    ev = threading.Event()
    ev.set()
    assert wall.wait(ev, 1.0)
    cv = threading.Condition()
    with cv:
        assert not wall.wait_cond(cv, lambda: False, 0.01)
    manual = ManualClock(t0=10.0)
    assert not manual.wait(threading.Event(), 0.5) and manual.now() == 10.5
    assert manual.wait(ev, 0.5) and manual.now() == 10.5  # set: no wait
    manual.sleep(1.0)
    assert manual.waits == [0.5, 1.0] and manual.now() == 11.5
