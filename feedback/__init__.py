"""Feedback: planner, cue scheduling and renderers (sound, speech, haptics)."""
