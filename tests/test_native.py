"""Native libraries a wheel supplies where the system has none (devices.native)."""

import pytest

from devices import native
from devices.native import NativeLibrary, ensure


def test_a_library_nobody_supplies_is_missing_not_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    lib = NativeLibrary("libassist-test-none.so.1", "no-such-wheel", "no-such-deb")
    monkeypatch.setattr(native, "_bundled_path", lambda _lib: None)
    assert ensure(lib) == "missing"
    assert lib.hint() == "pip install no-such-wheel, or apt install no-such-deb"


def test_the_wheel_serves_when_the_system_has_no_copy(monkeypatch: pytest.MonkeyPatch) -> None:
    espeakng_loader = pytest.importorskip("espeakng_loader")
    lib = NativeLibrary("libassist-test-hidden.so.1", "espeakng-loader", "libespeak-ng1")
    monkeypatch.setattr(
        native, "_bundled_path", lambda _lib: (espeakng_loader.get_library_path(), {})
    )
    assert ensure(lib) == "espeakng-loader"
