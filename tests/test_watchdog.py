"""The live loop's watchdog rules, driven by time instead of waiting for it."""

from __future__ import annotations

from app.live.watchdog import Watchdog, WatchdogLimits
from feedback.scheduler import LOST


def test_nothing_usable_for_0_3_s_is_lost_and_names_the_camera() -> None:
    w = Watchdog()
    w.last_frame, w.last_seg = 10.0, 10.0
    since = w.stalled_since(10.5, last_good=10.0, t_start=0.0, any_frame=True, model_busy=False)
    assert since == 10.0 and 10.5 - since >= w.limit_s(10.5, None) == 0.3
    assert w.why(10.5, model_busy=False) == "camera lost, stop and wait"


def test_a_slow_model_gets_its_own_limit_but_a_hung_one_is_named_within_1_5_s() -> None:
    w = Watchdog()
    w.model_s.extend([0.1] * 20 + [0.8])  # busy machine: one call of 0.8 s
    w.last_frame, w.last_seg = 20.9, 20.0  # the camera delivers; the model is in a call
    assert w.limit_s(21.0, "segment()") == 1.0  # at least the floor, not 0.3
    w.model_s.extend([0.5] * 32)
    assert w.limit_s(21.0, "segment()") == 1.3  # 3 x p90 capped: a hung model is still caught
    assert w.why(21.0, model_busy=True) == "vision stopped, stop and wait"
    w.model_down = "RuntimeError: boom"
    assert w.limit_s(21.0, "segment()") == 0.3  # an error is no slow model


def test_a_stale_camera_is_timed_from_its_last_frame_not_from_an_old_scene() -> None:
    w = Watchdog()
    w.last_frame = 5.0
    # the model finished a scene of an old frame at 5.2: the camera stopped at 5.0
    assert w.stalled_since(5.4, last_good=5.2, t_start=0.0, any_frame=True, model_busy=False) == 5.0
    # in --fast replay a busy model holds frames back: not a camera stall
    fast = Watchdog(fast=True)
    fast.last_frame = 5.0
    assert not fast.camera_stale(5.4, model_busy=True) and fast.camera_stale(5.4, model_busy=False)


def test_startup_grace_and_the_frame_s_own_reason() -> None:
    w = Watchdog(WatchdogLimits(startup_grace_s=2.0))
    assert w.stalled_since(1.0, None, t_start=0.0, any_frame=False, model_busy=False) == 2.0
    w.last_frame, w.last_seg, w.frame_why = 9.9, 9.9, "no depth, stop and wait"
    assert w.why(10.0, model_busy=False) == "no depth, stop and wait"
    w.frame_why = None
    assert w.why(10.0, model_busy=False) == LOST
