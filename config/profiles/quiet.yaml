# Feedback preset 'quiet': Low volume, warnings only, long intervals.
name: quiet
description: "Low volume, warnings only, long intervals."
modalities:
  # Spatial sonification (path tone, obstacle beeps, curb earcons).
  sound: true
  # Spoken cues.
  speech: true
  # Vibration (belt or motor array).
  haptics: false
# Master volume, dB full scale.
volume_db: -24.0
# Speech level relative to the sonification, dB.
speech_gain_db: 0.0
# Path-tone pitch range, Hz.
pitch_min_hz: 300.0
pitch_max_hz: 900.0
# Speech rate, words per minute; espeak-ng voice.
speech_rate_wpm: 170.0
voice: en
# 0 warnings only, 1 + directions, 2 + distances, 3 + info.
verbosity: 0
# clock, degrees or leftright.
direction_style: clock
# Warn of curbs, drop-offs and obstacles closer than this, metres; say stop below stop_m.
warn_m: 3.0
stop_m: 1.0
intervals:
  # Minimum seconds between direction cues, between warnings of one kind, between info cues.
  direction_s: 8.0
  warning_s: 4.0
  info_s: 60.0
# Left/right balance, -1 to 1.
balance: 0.0
# Vibration intensity, 0 to 1.
haptic_intensity: 0.6
