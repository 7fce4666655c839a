"""The live loop (`assist run`): capture -> segment -> guidance -> outputs, in real time.

Threads joined by bounded queues (`queues.DropQueue`), one module per stage:

    capture --(1 frame)--> segment --(1 result)--> feedback --(32 frames)--> outputs
       +-------------(1 frame, depth only)-----------+    |
                                                     speech, haptics

- `capture.Capture` reads the camera and stamps each frame when the camera delivers it; a full
  queue drops its oldest frame, so the model always gets the newest view. A lost camera is
  reopened with backoff. For `--fast` replay the walk is read ahead losslessly and a frame
  counts as captured when the model takes it, so latency measures the pipeline.
- `model.Segment` runs the ONNX model; an exception is logged and that frame goes on without
  masks; `model_reload_after` in a row reload the model, with backoff.
- `guidance.Guidance` (the feedback thread) plans, schedules and renders each result, checks
  each new frame's depth at once against the last ground plane, and serves the repeat button.
- `watchdog.Watchdog` (the feedback thread's tick) says `lost`, naming the cause, when no usable
  scene has come for its limit, and `perception back` when scenes return.
- `supervisor.Supervisor` abandons a camera or model call that never returns and starts the
  stage again in a new thread; at most `max_abandoned` such calls per stage stay blocked.
- `health.Channels` keeps the walker's channels (sound card, speech, vibration device) alive:
  lost and back are said once (`health.Reopener`, the one lost/back rule), a lost device is
  reopened with backoff, and a vibration-only profile speaks while its device is down.
- `outputs.Outputs` draws the overlay video, keeps the walk (`--record`) and shows the window
  (`--show`), off the cue path.
- `report.Report` logs every event (stderr, `events.jsonl`), says each notice once, counts
  faults, times the stages and writes `latency.json`; an output file that cannot be written
  stops that output only.

`config.LiveConfig` holds every limit and a `devices.clock.Clock` the time, both injectable
through `RunOptions`: each stage's rules are tested on a `ManualClock`, and the whole threaded
loop under injected faults on a `SimClock` (simulated time, no waiting on the wall).

Outputs in the run folder: `cues.jsonl`, `audio.wav`, `overlay.mp4`, `latency.json`,
`events.jsonl` (and `haptics.jsonl`, `walk/`).
"""

from app.live.config import LiveConfig, RunOptions
from app.live.guidance import RGB_ONLY_NOTICE
from app.live.loop import LiveLoop
from app.live.queues import DropQueue, Job
from app.live.report import RunResult, format_summary
from devices.clock import Clock, ManualClock, SimClock

__all__ = [
    "RGB_ONLY_NOTICE",
    "Clock",
    "DropQueue",
    "Job",
    "LiveConfig",
    "LiveLoop",
    "ManualClock",
    "RunOptions",
    "RunResult",
    "SimClock",
    "format_summary",
]
