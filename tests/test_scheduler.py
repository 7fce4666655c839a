import itertools
import json

import numpy as np
import pytest

from devices.schema import ConfigError
from feedback.planner import Hazard, Scene
from feedback.profile import PRESETS, load_feedback_profile
from feedback.scheduler import Scheduler, State, direction_words

B = np.arange(-42.5, 45, 5.0)


def sc(
    best: float | None = 0.0,
    hazards: list[Hazard] | None = None,
    free: float = 6.0,
    no_path: bool = False,
) -> Scene:
    return Scene(True, None, B, np.full(len(B), free), best, hazards or [], 0.9, no_path)


def run(s: Scheduler, scenes: list[Scene | None], dt: float = 1 / 15) -> list:  # type: ignore[type-arg]
    cues = []
    for k, scene in enumerate(scenes):
        cues += s.update(k * dt, k, scene)
    return cues


def test_presets_load_and_validate(tmp_path) -> None:  # type: ignore[no-untyped-def]
    for name in PRESETS:
        assert load_feedback_profile(name).name == name
    bad = tmp_path / "p.yaml"
    bad.write_text(
        (load_feedback_profile.__globals__["CONFIG_DIR"] / "profiles" / "default.yaml")
        .read_text()
        .replace("warn_m: 3.0", "warn_m: 40")
    )
    with pytest.raises(
        ConfigError, match=r"'warn_m' = 40.0 m is out of range; allowed 0.5 to 15.0 m"
    ):
        load_feedback_profile(str(bad))
    bad.write_text(
        (load_feedback_profile.__globals__["CONFIG_DIR"] / "profiles" / "default.yaml")
        .read_text()
        .replace("stop_m: 1.0", "stop_m: 4.0")
    )
    with pytest.raises(ConfigError, match=r"stop_m .* must be below warn_m"):
        load_feedback_profile(str(bad))


def test_a_curb_is_announced_once_despite_flicker_and_rearms_after() -> None:
    s = Scheduler(load_feedback_profile("default"))
    flicker = [
        sc(hazards=[Hazard("curb", 2.9 + 0.2 * (k % 2), 0.0)]) for k in range(60)
    ]  # 4 s at 2.9-3.1 m
    cues = [c for c in run(s, flicker) if c.kind == "curb"]
    assert len(cues) == 1 and "curb" in cues[0].text and cues[0].distance_m == pytest.approx(2.9)
    # gone for a while, then back: announced again
    later = [sc() for _ in range(40)] + [sc(hazards=[Hazard("curb", 2.5, 0.0)])]
    s2_cues = [c for c in run(s, flicker[:1] + later) if c.kind == "curb"]
    assert s2_cues and s2_cues[-1].distance_m == pytest.approx(2.5)


def test_stop_outranks_and_interrupts_a_direction() -> None:
    s = Scheduler(load_feedback_profile("beginner"))
    cues = s.update(0.0, 0, sc(best=30.0))  # a direction starts speaking
    assert cues[0].kind == "direction"
    cues = s.update(0.2, 1, sc(hazards=[Hazard("obstacle", 0.6, 0.0)]))
    assert [c.kind for c in cues] == ["stop"] and cues[0].interrupt
    assert s.state is State.STOPPED
    assert s.update(0.4, 2, sc(hazards=[Hazard("obstacle", 0.6, 0.0)])) == []  # said once


def test_a_curb_held_back_by_a_stop_still_being_spoken_comes_after_it() -> None:
    """A warning that cannot be said while another cue plays is not used up: it comes as soon
    as the speech ends (it used to be disarmed and never said)."""
    s = Scheduler(load_feedback_profile("default"))
    curb = Hazard("curb", 2.6, 0.0)
    scenes = [sc(hazards=[Hazard("obstacle", 0.8, 0.0), curb])]  # a stop, then the curb
    scenes += [sc(hazards=[Hazard("curb", 2.6 - 0.05 * k, 0.0)]) for k in range(20)]
    cues = run(s, scenes)
    assert [c.kind for c in cues][:2] == ["stop", "curb"], [c.kind for c in cues]
    stop, warn = cues[0], cues[1]
    assert warn.t_s >= stop.t_s + s._speech_s(stop.text) - 1e-9  # after it, not over it
    assert warn.t_s < 1.0  # within a second of the curb being confirmed


def test_no_overlapping_speech_and_direction_rate_limit() -> None:
    s = Scheduler(load_feedback_profile("default"))
    scenes = [
        sc(best=30.0 if (k // 3) % 2 else -30.0) for k in range(90)
    ]  # a jittery best bearing, 6 s
    cues = run(s, scenes)
    d = [c for c in cues if c.kind == "direction"]
    gaps = np.diff([c.t_s for c in d])
    assert len(d) >= 2 and (gaps >= 3.0 - 1e-9).all()  # default: at least 3 s between directions
    for a, b in itertools.pairwise(
        cues
    ):  # a cue never starts while speech plays, unless it interrupts
        assert b.t_s >= a.t_s + 0.3 or b.interrupt


def test_losing_and_regaining_perception() -> None:
    s = Scheduler(load_feedback_profile("default"), lost_after_s=0.3)
    cues = run(s, [sc()] * 3 + [None] * 10 + [sc()])
    kinds = [c.kind for c in cues]
    assert kinds.count("lost") == 1 and kinds[-1] == "info" and "back" in cues[-1].text
    lost = next(c for c in cues if c.kind == "lost")
    assert (
        lost.t_s - 3 / 15 <= 0.3 + 1 / 15 + 1e-9
    )  # within 300 ms (plus one frame) of the last scene
    assert s.state is State.GUIDING


def test_warnings_only_at_verbosity_zero_and_repeat_last() -> None:
    s = Scheduler(load_feedback_profile("expert"))
    drop = sc(hazards=[Hazard("dropoff", 2.0, -20.0, -0.2)])
    cues = run(s, [sc(best=30.0)] * 30 + [drop] * 3)
    assert [c.kind for c in cues] == ["dropoff"] and cues[0].text == "drop-off"
    again = s.repeat_last(5.0, 99)
    assert again is not None and again.text == "drop-off" and again.interrupt
    line = json.loads(cues[0].to_json())
    assert set(line) >= {"t_s", "frame", "kind", "bearing_deg", "distance_m", "text"}


def test_direction_styles() -> None:
    assert direction_words(0.0, "clock") == "straight ahead"
    assert (
        direction_words(-30.0, "clock") == "at 11 o'clock"
        and direction_words(60.0, "clock") == "at 2 o'clock"
    )
    assert direction_words(20.0, "degrees") == "20 degrees right"
    assert (
        direction_words(-12.0, "leftright") == "slightly left"
        and direction_words(40.0, "leftright") == "bear right"
    )


def test_a_one_frame_phantom_step_is_not_warned_a_real_one_is() -> None:
    s = Scheduler(load_feedback_profile("default"))
    curb = sc(hazards=[Hazard("step", 2.6, 5.0, 0.12)])
    quiet = sc()
    flicker = [quiet] * 20 + [curb] + [quiet] * 10 + [curb, quiet, quiet, quiet, curb]
    scenes = flicker + [quiet] * 10 + [curb] * 3  # flickers, never 3 sightings in 0.5 s; then real
    cues = [c for c in run(s, scenes) if c.kind == "curb"]
    assert [c.frame for c in cues] == [len(scenes) - 1]  # warned on the third sighting


def test_depth_only_frames_stop_and_warn_sharing_the_full_frames_arming() -> None:
    s = Scheduler(load_feedback_profile("default"))
    assert s.update_hazards(0.0, 0, [Hazard("obstacle", 0.6, 0.0)]) == []  # nothing seen yet
    run(s, [sc() for _ in range(3)])  # guiding
    cues = s.update_hazards(0.25, 4, [Hazard("obstacle", 0.6, 5.0)])
    assert [c.kind for c in cues] == ["stop"] and s.state is State.STOPPED
    # the next full frame sees it too: not said again
    assert s.update(0.3, 5, sc(hazards=[Hazard("obstacle", 0.6, 5.0)])) == []
    # once clear, a depth-only obstacle within warn_m is warned like a full frame's, once
    s.update(1.0, 15, sc())
    s.update(4.0, 60, sc())
    first = s.update_hazards(6.0, 90, [Hazard("obstacle", 2.0, 0.0)])
    assert [c.kind for c in first] == ["obstacle"] and s.state is State.WARNING
    assert s.update(6.1, 91, sc(hazards=[Hazard("obstacle", 1.9, 0.0)])) == []
    # depth-only frames never guide, and say nothing while perception is lost
    s.update(9.0, 135, None)
    s.update(9.5, 142, None)
    assert s.state is State.LOST
    assert s.update_hazards(9.6, 143, [Hazard("obstacle", 0.5, 0.0)]) == []


def test_a_frame_seen_twice_counts_once_towards_confirming_a_step() -> None:
    s = Scheduler(load_feedback_profile("default"))
    run(s, [sc() for _ in range(3)])
    drop = [Hazard("dropoff", 2.5, 0.0, -0.15)]
    for k in (3, 4):  # depth-only check and full plan of the same two frames
        assert s.update_hazards(k / 15, k, drop) == []
        assert s.update(k / 15, k, sc(hazards=drop)) == []
    assert [c.kind for c in s.update(5 / 15, 5, sc(hazards=drop))] == ["dropoff"]  # the third


def test_depth_only_frames_never_rearm_a_warning() -> None:
    """They see no curb class: a far step they see must not make the curb be said again."""
    s = Scheduler(load_feedback_profile("default"))
    curb = [Hazard("curb", 2.5, 0.0)]
    cues = run(s, [sc(hazards=curb) for _ in range(4)])
    assert [c.kind for c in cues if c.kind == "curb"] == ["curb"]
    far_step = [Hazard("step", 4.6, 0.0, 0.1)]  # beyond warn_m + rearm_m
    for k in range(4, 40):
        s.update_hazards(k / 15, k, far_step)
        assert [c.kind for c in s.update(k / 15, k, sc(hazards=curb))] == []


def test_verbosity_3_says_what_the_way_ahead_is_every_info_s() -> None:
    p = load_feedback_profile("default")
    p.verbosity, p.intervals.info_s = 3, 10.0
    road = sc(free=12.0)
    road.road_share = 0.8
    cues = run(Scheduler(p), [sc(free=12.0)] * 150 + [road] * 300)  # 30 s at 15 fps
    info = [c for c in cues if c.kind == "info"]
    assert [c.text for c in info] == ["way ahead, 12 metres free"] + [
        "road ahead, 12 metres free"
    ] * 2
    assert all(b.t_s - a.t_s >= 10.0 for a, b in itertools.pairwise(info))
    p.verbosity = 2  # below 3: never
    assert [c for c in run(Scheduler(p), [sc(free=12.0)] * 450) if c.kind == "info"] == []


def test_one_failed_frame_after_a_slow_model_call_is_not_lost() -> None:
    s = Scheduler(load_feedback_profile("default"))
    run(s, [sc()] * 15)  # 1 s of good scenes
    assert s.update(2.0, 30, None) == []  # 1 s gap (a slow model call), then one failed frame
    assert [c.kind for c in s.update(2.1, 31, sc())] == []  # and a good one: nothing to say
    assert [c.text for c in s.update(2.2, 32, None)] == []
    lost = s.update(2.55, 33, None)  # failing for 0.35 s in a row: lost
    assert [c.kind for c in lost] == ["lost"]


def test_a_watchdog_stall_is_lost_at_once() -> None:
    s = Scheduler(load_feedback_profile("default"))
    run(s, [sc()] * 15)
    lost = s.update(1.5, 15, None, "camera lost, stop and wait", stalled=True)
    assert [c.text for c in lost] == ["camera lost, stop and wait"]
