"""Fixtures every test directory may use: a Playwright page of Debian's headless chromium
(for tests marked ``browser``)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Page, Playwright, sync_playwright

from tests.browser import CHROMIUM, CHROMIUM_FLAGS, WAIT_MS


@pytest.fixture(scope="module")
def playwright() -> Iterator[Playwright]:
    if not os.access(CHROMIUM, os.X_OK):
        pytest.fail(f"{CHROMIUM} is missing; run `bash scripts/install-system-deps.sh` as root")
    with sync_playwright() as pw:
        yield pw


@pytest.fixture
def page(playwright: Playwright, tmp_path: Path) -> Iterator[Page]:
    """One page of a fresh Chromium with its own new profile directory."""
    ctx = playwright.chromium.launch_persistent_context(
        tmp_path / "profile", executable_path=CHROMIUM, args=CHROMIUM_FLAGS, headless=True,
        viewport={"width": 1024, "height": 768},
    )
    try:
        ctx.set_default_timeout(WAIT_MS)
        yield ctx.pages[0] if ctx.pages else ctx.new_page()
    finally:
        ctx.close()


@pytest.fixture(autouse=True, scope="session")
def _lattice_cache_in_a_temporary_directory(tmp_path_factory: pytest.TempPathFactory
                                            ) -> Iterator[None]:
    """Tests never write the user's lattice cache (~/.cache/utm-toolkit)."""
    old = os.environ.get("UTM_CACHE_DIR")
    os.environ["UTM_CACHE_DIR"] = str(tmp_path_factory.mktemp("lattice-cache"))
    yield
    if old is None:
        os.environ.pop("UTM_CACHE_DIR", None)
    else:
        os.environ["UTM_CACHE_DIR"] = old
