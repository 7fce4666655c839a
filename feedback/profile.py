"""Feedback profiles: how cues reach one person (config/profiles/*.yaml, validated at load).

One schema for every preset and every personal profile: modality mix, volumes, pitch range,
speech rate and voice, verbosity, direction style, warn and stop distances, cue-rate limits,
ear balance and haptic intensity. A bad field names itself, its value and the allowed range.
"""

from __future__ import annotations

from dataclasses import dataclass

from config import CONFIG_DIR
from devices.schema import ConfigError, load_yaml, shipped_path, spec

PRESETS = ("default", "beginner", "expert", "haptic-only", "quiet")


@dataclass(kw_only=True)
class Modalities:
    # Spatial sonification (path tone, obstacle beeps, curb earcons).
    sound: bool = spec(default=True, label="Sound")
    # Spoken cues.
    speech: bool = spec(default=True, label="Speech")
    # Vibration (belt or motor array).
    haptics: bool = spec(default=False, label="Vibration")


@dataclass(kw_only=True)
class Intervals:
    # Minimum time between two direction cues.
    direction_s: float = spec(
        default=3.0, range=(0.2, 60.0), unit="s", label="Between direction cues"
    )
    # Minimum time between two warnings of the same kind (curb, drop-off, obstacle).
    warning_s: float = spec(
        default=2.0, range=(0.2, 60.0), unit="s", label="Between warnings of one kind"
    )
    # Minimum time between two info cues.
    info_s: float = spec(default=10.0, range=(1.0, 600.0), unit="s", label="Between info cues")


@dataclass(kw_only=True)
class FeedbackProfile:
    # Profile name.
    name: str = spec(label="Profile name")
    # Who the profile is for, in a line.
    description: str = spec(default="", label="Description")
    modalities: Modalities = spec(default=Modalities(), label="How cues reach the walker")
    # Master volume of the audio mix, dB relative to full scale.
    volume_db: float = spec(default=-12.0, range=(-60.0, 0.0), unit="dB", label="Volume")
    # Speech level relative to the sonification.
    speech_gain_db: float = spec(default=0.0, range=(-30.0, 12.0), unit="dB", label="Speech level")
    # Pitch range of the path tone (low = far, high = near or the reverse per the renderer).
    pitch_min_hz: float = spec(
        default=300.0, range=(50.0, 4000.0), unit="Hz", label="Lowest path-tone pitch"
    )
    pitch_max_hz: float = spec(
        default=900.0, range=(100.0, 8000.0), unit="Hz", label="Highest path-tone pitch"
    )
    # Speech rate.
    speech_rate_wpm: float = spec(
        default=170.0, range=(80.0, 400.0), unit="words/min", label="Speech rate"
    )
    # espeak-ng voice name.
    voice: str = spec(default="en", label="Voice")
    # 0 = warnings only, 1 = + directions, 2 = + distances, 3 = + info.
    verbosity: int = spec(default=2, range=(0, 3), label="Verbosity")
    # How directions are spoken: clock ("at 11 o'clock"), degrees ("20 degrees left") or leftright.
    direction_style: str = spec(
        default="clock", choices=("clock", "degrees", "leftright"), label="Direction style"
    )
    # Warn of curbs, drop-offs and obstacles closer than this.
    warn_m: float = spec(default=3.0, range=(0.5, 15.0), unit="m", label="Warning distance")
    # Say stop when an obstacle is closer than this.
    stop_m: float = spec(default=1.0, range=(0.3, 5.0), unit="m", label="Stop distance")
    intervals: Intervals = spec(default=Intervals(), label="Quiet times")
    # Left/right balance of the audio, -1 (left only) to 1 (right only).
    balance: float = spec(default=0.0, range=(-1.0, 1.0), label="Left/right balance")
    # Vibration intensity, 0-1.
    haptic_intensity: float = spec(default=0.6, range=(0.0, 1.0), label="Vibration intensity")

    def __post_init__(self) -> None:
        if self.pitch_min_hz >= self.pitch_max_hz:
            raise ConfigError(
                f"profile '{self.name}': pitch_min_hz ({self.pitch_min_hz}) must be below pitch_max_hz ({self.pitch_max_hz})"
            )
        if self.stop_m >= self.warn_m:
            raise ConfigError(
                f"profile '{self.name}': stop_m ({self.stop_m} m) must be below warn_m ({self.warn_m} m)"
            )
        if not any((self.modalities.sound, self.modalities.speech, self.modalities.haptics)):
            raise ConfigError(
                f"profile '{self.name}': at least one of modalities.sound, speech, haptics must be on"
            )


def load_feedback_profile(name_or_path: str) -> FeedbackProfile:
    """A preset by name (config/profiles/NAME.yaml) or a YAML path."""
    return load_yaml(
        shipped_path(name_or_path, CONFIG_DIR / "profiles", "feedback profile"), FeedbackProfile
    )
