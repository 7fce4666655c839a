"""CI: the WAV of `assist run` holds speech: after every spoken cue in cues.jsonl, at least
0.5 s of the next 1.5 s is sound (a speech-only cue without a speech engine leaves 0.1 s of
path tone there, an earcon alone 0.4 s)."""

from __future__ import annotations

import json
import sys
import wave
from pathlib import Path

import numpy as np

FRAME_S = 0.02
LOUD = 0.02  # peak amplitude (full scale 1.0) that counts as sound
WINDOW_S = 1.5
NEED_S = 0.5


def main(out: Path) -> int:
    with wave.open(str(out / "audio.wav"), "rb") as w:
        rate = w.getframerate()
        pcm = np.frombuffer(w.readframes(w.getnframes()), np.int16).reshape(-1, w.getnchannels())
    peak = np.abs(pcm.astype(np.float32) / 32768.0).max(axis=1)
    cues = [json.loads(line) for line in (out / "cues.jsonl").read_text().splitlines() if line]
    spoken = [c for c in cues if c.get("text")]
    if not spoken:
        print(f"{out}/cues.jsonl: no spoken cue to check", file=sys.stderr)
        return 1
    bad = 0
    step = int(FRAME_S * rate)
    for c in spoken:
        seg = peak[int(c["t_s"] * rate) : int((c["t_s"] + WINDOW_S) * rate)]
        frames = seg[: len(seg) // step * step].reshape(-1, step).max(axis=1)
        sound_s = float((frames > LOUD).sum() * FRAME_S)
        ok = sound_s >= NEED_S
        bad += not ok
        print(
            f"{'ok  ' if ok else 'MUTE'} {c['t_s']:6.2f} s {c['kind']:<10} {c['text']!r}: {sound_s:.2f} s of sound"
        )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "assist-out")))
