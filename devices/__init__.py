"""RGB-D cameras and recorded walks: one Frame type, one Camera base, one registry.

No camera SDK is imported here; each backend module imports its own SDK when opened.
"""

from devices.frame import Frame, Imu, Intrinsics

__all__ = ["Frame", "Imu", "Intrinsics"]
