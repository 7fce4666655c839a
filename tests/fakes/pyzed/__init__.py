"""A faithful fake of the parts of the ZED SDK's `pyzed` package that devices/zed.py calls."""
