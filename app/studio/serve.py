"""Start the studio's web server (uvicorn) on a socket bound here, so that a busy port or a bad
address is one line from the CLI, not a server log."""

from __future__ import annotations

import contextlib
import socket
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

LOCAL = ("127.0.0.1", "localhost", "::1")


class StudioError(RuntimeError):
    """The studio cannot start (its extra is not installed); one line for people."""


def serve(
    walks: Path,
    profiles: Path,
    work: Path,
    host: str = "127.0.0.1",
    port: int = 8765,
    model: Path | None = None,
) -> int:
    """Serve the studio until Ctrl+C; prints the address to open."""
    try:
        import uvicorn

        from app.studio.server import StudioConfig, create_app
    except ImportError as exc:
        raise StudioError(
            f"the studio needs its extra ({exc.name} is missing): pip install -e '.[studio]'"
        ) from None
    if host not in LOCAL:
        print(
            f"warning: serving on {host}: anyone who can reach this machine can open the studio, "
            "read these walks and profiles and save profiles; use 127.0.0.1 unless you mean it",
            file=sys.stderr,
        )
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise OSError(exc.errno, f"cannot listen on {host}:{port} ({exc.strerror})") from None
    hosts = ["127.0.0.1", "localhost", "[::1]", "::1", host]
    app = create_app(
        StudioConfig(walks=walks, profiles=profiles, work=work, model=model), allowed_hosts=hosts
    )
    bound = sock.getsockname()[1]
    shown = f"[{host}]" if family == socket.AF_INET6 else host
    print(f"assist studio: open http://{shown}:{bound}/ in a browser (Ctrl+C stops)")
    print(f"  walks from {walks} (and the bundled sample), profiles saved in {profiles}")
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False))
    server.run(sockets=[sock])
    return 0


@contextlib.contextmanager
def background(app: Any, timeout_s: float = 30.0) -> Iterator[str]:
    """`app` served by uvicorn from a thread on a free 127.0.0.1 port, for benchmarks and tests:
    yields its base URL ("http://127.0.0.1:PORT") once it accepts requests, stops it after."""
    import uvicorn

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    end = time.monotonic() + timeout_s
    while not server.started:
        if time.monotonic() > end or not thread.is_alive():
            raise RuntimeError(f"the studio server did not start within {timeout_s:.0f} s")
        time.sleep(0.01)
    try:
        yield f"http://127.0.0.1:{sock.getsockname()[1]}"
    finally:
        server.should_exit = True
        thread.join(timeout=10)
