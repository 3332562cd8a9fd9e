"""A live meshcat server for a :class:`~.scene.Scene`, bound to 127.0.0.1.

It serves meshcat's own viewer (``/static/``) and speaks meshcat's websocket protocol (the
scene's msgpack commands on connect), like ``meshcat.servers.zmqserver`` minus the ZeroMQ
side. It runs on a thread of the calling process on purpose: meshcat's stock server is a
separate process in its own session that outlives a killed parent; a thread cannot, and
:meth:`ViewerServer.stop` (also registered with ``atexit``) closes its socket explicitly.
"""

from __future__ import annotations

import asyncio
import atexit
import contextlib
import errno
import signal
import socket
import sys
import threading
from collections.abc import Callable
from types import FrameType
from typing import Any

from ..errors import InputError, ResourceError, Terminated
from .html import viewer_dir
from .scene import Scene

HOST = "127.0.0.1"


def _bind(port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        s.bind((HOST, port))
    except OSError:
        s.close()
        raise
    s.listen(128)
    s.setblocking(False)
    return s


class ViewerServer:
    """Serve ``scene`` at ``http://127.0.0.1:<port>/static/`` until :meth:`stop`.

    Parameters
    ----------
    scene
        The scene every connecting browser receives.
    port
        TCP port; ``None`` or 0 picks a free one. A requested port that is in use is replaced
        by a free one and :attr:`note` says so.
    strict_port
        Raise :class:`InputError` instead of falling back when ``port`` is in use.
    """

    def __init__(self, scene: Scene, port: int | None = None, strict_port: bool = False) -> None:
        self.scene = scene
        self.note = ""
        if port is not None and not (0 <= int(port) <= 65535):
            raise InputError(f"port {port} out of range; expected 0..65535 (0 = any free port)")
        try:
            sock = _bind(int(port or 0))
        except OSError as exc:
            if exc.errno != errno.EADDRINUSE or strict_port:
                raise InputError(f"cannot listen on {HOST}:{port}: {exc.strerror}") from None
            try:
                sock = _bind(0)
            except OSError as exc2:
                raise ResourceError(f"no free TCP port on {HOST}: {exc2.strerror}") from None
            self.note = (f"port {port} on {HOST} is in use; serving on port "
                         f"{sock.getsockname()[1]} instead")
        self.port: int = int(sock.getsockname()[1])
        self.url = f"http://{HOST}:{self.port}/static/"
        self._sock = sock
        self._clients: set[Any] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: Any = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=f"utm-viewer-{self.port}",
                                        daemon=True)
        self._thread.start()
        self._ready.wait(30)
        if self._error is not None:
            raise self._error
        atexit.register(self.stop)

    # ------------------------------------------------------------------ thread
    def _run(self) -> None:
        import tornado.httpserver
        import tornado.web
        import tornado.websocket

        owner = self

        class Socket(tornado.websocket.WebSocketHandler):
            def open(self, *args: str, **kwargs: str) -> None:
                owner._clients.add(self)
                for cmd in owner.scene.commands:
                    self.write_message(cmd, binary=True)

            def on_message(self, message: str | bytes) -> None:
                pass  # meshcat's viewer only sends captured images; nothing asked for them

            def on_close(self) -> None:
                owner._clients.discard(self)

        class NoCache(tornado.web.StaticFileHandler):
            def set_extra_headers(self, path: str) -> None:
                self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")

        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        self._loop = loop
        try:
            app = tornado.web.Application([
                (r"/static/(.*)", NoCache, {"path": str(viewer_dir()),
                                            "default_filename": "index.html"}),
                (r"/", Socket),
            ])
            self._server = tornado.httpserver.HTTPServer(app, max_buffer_size=1 << 30)
            self._server.add_sockets([self._sock])
        except BaseException as exc:  # pragma: no cover - reported to the caller
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            with contextlib.suppress(Exception):
                loop.run_until_complete(loop.shutdown_asyncgens())
            loop.close()

    # ------------------------------------------------------------------ control
    @property
    def running(self) -> bool:
        """Whether the server thread is alive."""
        return self._thread.is_alive()

    @property
    def n_clients(self) -> int:
        """Browsers currently connected over the websocket."""
        return len(self._clients)

    def update(self, scene: Scene) -> None:
        """Replace the scene; connected browsers receive the new commands."""
        self.scene = scene
        loop = self._loop
        if loop is None or not self.running:
            return

        def push() -> None:
            for c in list(self._clients):
                for cmd in scene.commands:
                    with contextlib.suppress(Exception):
                        c.write_message(cmd, binary=True)

        loop.call_soon_threadsafe(push)

    def stop(self) -> None:
        """Close every connection and the listening socket; join the thread. Idempotent."""
        loop = self._loop
        if loop is not None and self.running:
            def shutdown() -> None:
                for c in list(self._clients):
                    with contextlib.suppress(Exception):
                        c.close()
                if self._server is not None:
                    self._server.stop()
                loop.stop()

            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(shutdown)
            self._thread.join(10)
        with contextlib.suppress(OSError):
            self._sock.close()
        with contextlib.suppress(Exception):
            atexit.unregister(self.stop)

    def __enter__(self) -> ViewerServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def serve_forever(self, announce: Callable[[str], None] | None = None) -> None:
        """Block until Ctrl-C, SIGTERM or SIGHUP, stop the server, then re-raise the
        interruption (KeyboardInterrupt, or :class:`~utm_toolkit.errors.Terminated`) so the
        caller ends as interrupted (the CLI: status 130/143). ``announce`` receives the URL
        line. Returns normally when the server stops by itself."""
        say = announce or (lambda s: print(s, flush=True))
        if self.note:
            print(self.note, file=sys.stderr, flush=True)
        say(f"meshcat viewer at {self.url}  (Ctrl-C to stop)")
        stop = threading.Event()
        old: dict[int, Any] = {}
        got: list[int] = []

        def on_signal(signum: int, frame: FrameType | None) -> None:
            got.append(signum)
            stop.set()

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGHUP):
                old[sig] = signal.signal(sig, on_signal)
        try:
            while not stop.wait(0.2) and self.running:
                pass
        except KeyboardInterrupt:
            got.append(int(signal.SIGINT))
        finally:
            self.stop()
            for signum, handler in old.items():
                signal.signal(signum, handler)
        if got:
            if got[0] == signal.SIGINT:
                raise KeyboardInterrupt
            raise Terminated(got[0])
