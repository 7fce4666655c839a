"""Evaluation: metrics as in the ERF-PSPNet paper (Sec. 4A)."""
