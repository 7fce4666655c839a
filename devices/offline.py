"""A device worn in public must not phone home: the switches that keep the dependencies that
would otherwise use the network (onnxruntime, depthai) off it, set before either loads.

Checked with `strace -f -e trace=network` (tests/test_offline.py): without them `assist cameras`
sent three UDP broadcasts to port 11491 (depthai looking for network-attached OAK devices) and
one DNS query (its telemetry); with them neither `assist cameras` nor `assist run` opens an
internet socket. onnxruntime opened none here either way; its switch is set as its
documentation gives it, for builds that do send telemetry. Each is only a default: a variable already set in the environment
wins, for example `DEPTHAI_PROTOCOL=tcpip` for a PoE OAK camera.
"""

from __future__ import annotations

import os

# variable -> value; names as the libraries read them (depthai 3.x, onnxruntime 1.2x).
OFFLINE_ENV = {
    "ORT_DISABLE_TELEMETRY": "1",  # onnxruntime: no telemetry events
    "DEPTHAI_TELEMETRY": "0",  # depthai: no product telemetry (and no lookup of its host)
    "DEPTHAI_PROTOCOL": "usb",  # depthai: look for USB devices only, no UDP discovery broadcast
    "DEPTHAI_DISABLE_CRASHDUMP_COLLECTION": "1",  # depthai: crash dumps stay on the device
    "DEPTHAI_ZOO_INTERNET_CHECK": "0",  # depthai: no internet check for its model zoo
}


def keep_offline() -> None:
    """Set each switch unless the environment already has it."""
    for key, value in OFFLINE_ENV.items():
        os.environ.setdefault(key, value)
