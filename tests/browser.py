"""Headless Chromium for the browser tests: Debian's chromium driven by Playwright (PyPI),
never a downloaded browser. The fixtures are in tests/conftest.py."""

from __future__ import annotations

CHROMIUM = "/usr/bin/chromium"
#: Closed network, software WebGL, no call-home; only loopback resolves.
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    # WebGL without a GPU: SwiftShader, which recent Chromium enables only on request.
    "--enable-unsafe-swiftshader",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
]
WAIT_MS = 60_000
