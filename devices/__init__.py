"""RGB-D cameras and recorded walks: one Frame type, one Camera base, one registry.

No camera SDK is imported here; each backend module imports its own SDK when opened. Every
entry point imports this package first, so the switches that keep onnxruntime and depthai off
the network are set here, before either loads (devices.offline).
"""

from devices.offline import keep_offline

keep_offline()

from devices.frame import Frame, Imu, Intrinsics  # noqa: E402

__all__ = ["Frame", "Imu", "Intrinsics"]
