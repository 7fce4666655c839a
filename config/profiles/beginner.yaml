# Feedback preset 'beginner': More speech, earlier warnings, slower speech.
name: beginner
description: "More speech, earlier warnings, slower speech."
modalities:
  # Spatial sonification (path tone, obstacle beeps, curb earcons).
  sound: true
  # Spoken cues.
  speech: true
  # Vibration (belt or motor array).
  haptics: false
# Master volume, dB full scale.
volume_db: -12.0
# Speech level relative to the sonification, dB.
speech_gain_db: 0.0
# Path-tone pitch range, Hz.
pitch_min_hz: 300.0
pitch_max_hz: 900.0
# Speech rate, words per minute; espeak-ng voice.
speech_rate_wpm: 150
voice: en
# 0 warnings only, 1 + directions, 2 + distances, 3 + info.
verbosity: 3
# clock, degrees or leftright.
direction_style: leftright
# Warn of curbs, drop-offs and obstacles closer than this, metres; say stop below stop_m.
warn_m: 4.0
stop_m: 1.5
intervals:
  # Minimum seconds between direction cues, between warnings of one kind, between info cues.
  direction_s: 2.5
  warning_s: 2.0
  info_s: 10.0
# Left/right balance, -1 to 1.
balance: 0.0
# Vibration intensity, 0 to 1.
haptic_intensity: 0.6
