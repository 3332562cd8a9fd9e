"""A minimal headless-Chromium driver over the Chrome DevTools Protocol (CDP), for the viz tests.

Pure Python: the websocket client is tornado's (already a meshcat dependency), so no npm and no
extra package. Chromium runs in its own process group, which :meth:`Chromium.close` kills, so a
failing test does not leave a browser behind.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import itertools
import json
import os
import signal
import subprocess
import time
import urllib.request
from pathlib import Path
from typing import Any

CHROMIUM = "/usr/bin/chromium"

#: The flags of issue 6: closed network, software WebGL, no call-home.
ISSUE_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
)


class CDPError(RuntimeError):
    """The browser or a CDP call failed."""


class Chromium:
    """One headless Chromium with a fresh profile and one page driven over CDP.

    Parameters
    ----------
    user_data_dir
        A fresh, empty directory for the profile (the test's tmp_path).
    width, height
        Window size in CSS pixels.
    """

    def __init__(self, user_data_dir: Path, width: int = 1024, height: int = 768) -> None:
        self.user_data_dir = Path(user_data_dir)
        self.user_data_dir.mkdir(parents=True, exist_ok=True)
        args = [
            CHROMIUM,
            *ISSUE_FLAGS,
            f"--user-data-dir={self.user_data_dir}",
            "--remote-debugging-address=127.0.0.1",
            "--remote-debugging-port=0",
            f"--window-size={width},{height}",
            "about:blank",
        ]
        self.log_path = self.user_data_dir / "chromium.log"
        self._log = open(self.log_path, "wb")  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(
            args, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True
        )
        self._loop = asyncio.new_event_loop()
        self._ids = itertools.count(1)
        self._ws: Any = None
        try:
            port = self._wait_port()
            ws_url = self._page_ws_url(port)
            self._ws = self._run(self._connect(ws_url))
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ process
    def _wait_port(self, timeout_s: float = 60.0) -> int:
        f = self.user_data_dir / "DevToolsActivePort"
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise CDPError(f"chromium exited with {self.proc.returncode}; see {self.log_path}")
            if f.exists():
                lines = f.read_text().split()
                if lines:
                    return int(lines[0])
            time.sleep(0.05)
        raise CDPError(f"chromium did not open its DevTools port; see {self.log_path}")

    @staticmethod
    def _page_ws_url(port: int) -> str:
        for _ in range(100):
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
                targets = json.load(r)
            pages = [t for t in targets if t.get("type") == "page"]
            if pages:
                return str(pages[0]["webSocketDebuggerUrl"])
            time.sleep(0.05)
        raise CDPError("chromium has no page target")

    def close(self) -> None:
        """Close the websocket and kill chromium's whole process group."""
        if self._ws is not None:
            with contextlib.suppress(Exception):
                self._ws.close()
            self._ws = None
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
        with contextlib.suppress(Exception):
            self.proc.wait(timeout=10)
        self._loop.close()
        self._log.close()

    def __enter__(self) -> Chromium:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ CDP
    def _run(self, coro: Any) -> Any:
        return self._loop.run_until_complete(coro)

    @staticmethod
    async def _connect(url: str) -> Any:
        from tornado.websocket import websocket_connect

        return await websocket_connect(url, max_message_size=256 * 1024 * 1024)

    async def _call(self, method: str, params: dict[str, Any], timeout_s: float) -> Any:
        msg_id = next(self._ids)
        await self._ws.write_message(json.dumps({"id": msg_id, "method": method, "params": params}))
        while True:
            raw = await asyncio.wait_for(self._ws.read_message(), timeout_s)
            if raw is None:
                raise CDPError(f"CDP connection closed during {method}")
            reply = json.loads(raw)
            if reply.get("id") == msg_id:
                if "error" in reply:
                    raise CDPError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def call(self, method: str, timeout_s: float = 60.0, **params: Any) -> Any:
        """Send one CDP command and return its result."""
        return self._run(self._call(method, params, timeout_s))

    def goto(self, url: str) -> None:
        """Navigate and wait for the document to finish loading."""
        self.call("Page.enable")
        self.call("Page.navigate", url=url)
        self.wait_for("document.readyState === 'complete'", timeout_s=60)

    def evaluate(self, expression: str) -> Any:
        """Evaluate a JS expression in the page and return its JSON value."""
        res = self.call(
            "Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True
        )
        if "exceptionDetails" in res:
            raise CDPError(f"JS error in {expression[:60]!r}: {res['exceptionDetails']}")
        return res.get("result", {}).get("value")

    def wait_for(self, expression: str, timeout_s: float = 60.0) -> Any:
        """Poll a JS expression until it is truthy; return its value."""
        deadline = time.monotonic() + timeout_s
        value: Any = None
        while time.monotonic() < deadline:
            try:
                value = self.evaluate(expression)
            except CDPError:
                value = None
            if value:
                return value
            time.sleep(0.1)
        raise CDPError(f"timed out after {timeout_s} s waiting for {expression!r} (last {value!r})")

    def screenshot(self, path: Path) -> Path:
        """Save a PNG screenshot of the viewport."""
        res = self.call("Page.captureScreenshot", format="png")
        Path(path).write_bytes(base64.b64decode(res["data"]))
        return Path(path)
