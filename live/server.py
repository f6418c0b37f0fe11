"""The live server: viser on 127.0.0.1 at a fixed port, one `ClientSession` per browser.

    handle = start_in_thread("http://127.0.0.1:8000", port=8081, token=None)  # in this process
    ...
    handle.stop()

    python -m live --port 8081 --api http://127.0.0.1:8000    # its own process (`alec serve`)

Remote browsers reach it through the backend's `/live/` proxy (`backend/live_proxy.py`), which
applies the API's authentication; the live server itself only listens on loopback. The backend
never imports `live` (import contract): `alec serve` starts `python -m live` as a child process
(`backend.live_proxy.start_live`), which also keeps replays from competing with the API for
the GIL.
"""

from __future__ import annotations

import errno
import logging
import os
import socket
import sys
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING
from urllib.parse import parse_qsl, urlsplit

import viser

from live.source import CheckpointSource, HttpSource

if TYPE_CHECKING:
    from live.session import ClientSession

log = logging.getLogger(__name__)

HOST = "127.0.0.1"
"""The live server binds to loopback only."""
DEFAULT_PORT = 8081
"""Default port, the same as the backend's `ALEC_LIVE_PORT` default."""
DEFAULT_API = "http://127.0.0.1:8000"


class PortInUseError(RuntimeError):
    """The live view's port is taken; viser would silently move to another one."""


def env_port() -> int:
    """`ALEC_LIVE_PORT`, else the default."""
    raw = os.environ.get("ALEC_LIVE_PORT")
    return int(raw) if raw else DEFAULT_PORT


def port_taken_message(port: int, host: str = HOST) -> str:
    return (
        f"the live view cannot start: port {port} on {host} is already in use. Stop whatever "
        f"listens there or choose another port (--port or ALEC_LIVE_PORT)."
    )


def check_port_free(port: int, host: str = HOST) -> None:
    """Raise `PortInUseError` unless (host, port) can be bound right now. Uses SO_REUSEADDR like
    the server will, so a port in TIME_WAIT is not reported as taken."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as e:
            if e.errno in (errno.EADDRINUSE, errno.EACCES):
                raise PortInUseError(port_taken_message(port, host)) from e
            raise


class LiveServer:
    """A viser server whose every client gets its own replay session."""

    def __init__(self, source: CheckpointSource, port: int | None = None) -> None:
        self.source = source
        self.port = env_port() if port is None else port
        check_port_free(self.port)
        self.server = viser.ViserServer(
            host=HOST, port=self.port, label="ALEC Lab live", verbose=False
        )
        if self.server.get_port() != self.port:  # lost a race for the port: viser moved on
            self.server.stop()
            raise PortInUseError(port_taken_message(self.port))
        self.server.gui.configure_theme(
            control_width="large", show_share_button=False, brand_color=(46, 90, 160)
        )
        self.sessions: dict[int, ClientSession] = {}
        self._lock = threading.Lock()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        # The page is served from now on; the replay machinery (the runner: torch, numba) is
        # imported meanwhile, so that neither the listening nor the first viewer waits for it.
        threading.Thread(target=_import_sessions, name="alec-live-import", daemon=True).start()

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}/"

    def _handshake_query(self, client_id: int) -> dict[str, str]:
        """The query of the URL the client's websocket asked for (`?experiment=16&trial=5`,
        added by the backend's proxy). viser 1.1 has no public accessor: its websocket server
        keeps each live connection (a `websockets` ServerConnection with the request)."""
        ws_server = getattr(self.server, "_websock_server", None)
        conn = getattr(ws_server, "_live_connections", {}).get(client_id)
        path = getattr(getattr(conn, "request", None), "path", "") or ""
        return dict(parse_qsl(urlsplit(path).query))

    def _connect(self, client: viser.ClientHandle) -> None:
        from live.session import ClientSession, Selection

        selection = Selection.from_query(self._handshake_query(client.client_id))
        session = ClientSession(client, self.source, selection)
        with self._lock:
            self.sessions[client.client_id] = session

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

    def stop(self) -> None:
        with self._lock:
            sessions, self.sessions = list(self.sessions.values()), {}
        for s in sessions:
            s.close()
        self.server.stop()


def _import_sessions() -> None:
    import live.session  # noqa: F401


@dataclass
class LiveHandle:
    """A live server running in this process; `stop()` ends it."""

    port: int
    server: LiveServer | None = None

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}/"

    def stop(self) -> None:
        if self.server is not None:
            self.server.stop()
            self.server = None


def start_in_thread(api_url: str, port: int | None = None, token: str | None = None) -> LiveHandle:
    """Start the live server inside this process (viser runs its own threads) against the REST
    API at `api_url`; returns once the port is bound. Raises `PortInUseError`."""
    server = LiveServer(HttpSource(api_url, token), port)
    return LiveHandle(port=server.port, server=server)


def serve_forever(source: CheckpointSource, port: int | None = None) -> None:
    """Run a live server until interrupted (`alec live`, `python -m live`). Started by
    `backend.live_proxy.start_live` (ALEC_LIVE_PARENT_PID set), it exits with its parent."""
    server = LiveServer(source, port)
    sys.stderr.write(f"ALEC Lab live view on {server.url} (loopback only)\n")
    _exit_with_parent()
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()


def _exit_with_parent() -> None:
    """When started as a child of `alec serve`, exit as soon as the parent is gone."""
    raw = os.environ.get("ALEC_LIVE_PARENT_PID")
    if not raw:
        return
    parent = int(raw)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)

    threading.Thread(target=watch, name="alec-live-parent-watch", daemon=True).start()
