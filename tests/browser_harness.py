"""Driving the app in headless Debian Chromium: launch, readiness, offline guard, pixel mapping.

Shared by the browser tests, the restart test, the latency benchmark and the screenshot
script. Playwright is told to use ``/usr/bin/chromium``; no browser is ever downloaded.
A missing Chromium skips the caller, unless ``CEPB_REQUIRE_BROWSER=1`` (CI), where it fails.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path
from typing import Any, Iterator
from urllib.parse import urlparse

import numpy as np

CHROMIUM = Path("/usr/bin/chromium")
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-default-apps",
]
VIEWPORT = {"width": 1400, "height": 860}
LOCAL_HOSTS = {"127.0.0.1", "localhost"}


def require_browser() -> None:
    """Skip (or, in CI, fail) when Chromium or Playwright is missing."""
    import pytest

    reason = None
    if not CHROMIUM.exists():
        reason = f"{CHROMIUM} is missing (apt-get install chromium)"
    else:
        try:
            import playwright.sync_api  # noqa: F401
        except ImportError:
            reason = "the playwright package is missing (pip install playwright)"
    if reason:
        if os.environ.get("CEPB_REQUIRE_BROWSER") == "1":
            pytest.fail(reason + " and CEPB_REQUIRE_BROWSER=1")
        pytest.skip(reason)


@contextlib.contextmanager
def chromium() -> Iterator[Any]:
    """A headless Chromium browser (Playwright), closed afterwards."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=ARGS)
        try:
            yield browser
        finally:
            browser.close()


class OfflineContext:
    """A browser context that aborts, and records, every request leaving 127.0.0.1."""

    def __init__(self, browser: Any, **kwargs: Any) -> None:
        self.external: list[str] = []
        self.context = browser.new_context(viewport=VIEWPORT, accept_downloads=True, **kwargs)
        self.context.route("**/*", self._route)

    def _route(self, route: Any) -> None:
        url = route.request.url
        host = urlparse(url).hostname
        if url.startswith(("data:", "blob:")) or host in LOCAL_HOSTS:
            route.continue_()
        else:
            self.external.append(url)
            route.abort()

    def close(self) -> None:
        self.context.close()


def open_app(context: Any, url: str, *, timeout_ms: int = 60_000) -> Any:
    """A page on the app, connected, the canvas faded in, the photo shown and notices closed."""
    page = context.new_page()
    page.goto(url)
    page.wait_for_function("() => !document.body.innerText.includes('Connecting')", timeout=timeout_ms)
    page.wait_for_function(
        "() => { const c = document.querySelector('canvas'); return c && getComputedStyle(c).opacity === '1'; }",
        timeout=timeout_ms,
    )
    page.wait_for_function(
        "() => window.__viserMutable && window.__viserMutable.nodeRefFromName['/photo'] != null",
        timeout=timeout_ms,
    )
    close_notices(page)
    return page


def close_notices(page: Any) -> None:
    """Close every notification (the software-rendering notice covers the canvas's top-left)."""
    for button in page.locator(".mantine-Notification-closeButton").all():
        with contextlib.suppress(Exception):
            button.click(timeout=1000)


def wait_for_text(page: Any, text: str, *, timeout_ms: int = 20_000) -> None:
    """Wait until ``text`` shows anywhere on the page."""
    page.wait_for_function("t => document.body.innerText.includes(t)", arg=text, timeout=timeout_ms)


def _rotation(wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = wxyz
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def pixel_to_screen(camera: Any, world: np.ndarray, canvas_box: dict[str, float]) -> tuple[float, float]:
    """Where a world point shows on the page, for a client camera (OpenCV pinhole model)."""
    f = 0.5 * camera.image_height / np.tan(camera.fov / 2)
    pc = _rotation(np.asarray(camera.wxyz, float)).T @ (np.asarray(world, float) - np.asarray(camera.position, float))
    u = camera.image_width / 2 + f * pc[0] / pc[2]
    v = camera.image_height / 2 + f * pc[1] / pc[2]
    sx = canvas_box["width"] / camera.image_width
    sy = canvas_box["height"] / camera.image_height
    return canvas_box["x"] + u * sx, canvas_box["y"] + v * sy


def settled_camera(server: Any, client_id: int | None = None, *, timeout_s: float = 10.0) -> Any:
    """The camera of one connected client, once it stops changing."""
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        clients = server.get_clients()
        if clients:
            client = clients[client_id] if client_id is not None else list(clients.values())[-1]
            cam = client.camera
            now = (tuple(np.round(cam.position, 6)), tuple(np.round(cam.wxyz, 6)), cam.image_width)
            if now == last:
                return cam
            last = now
        time.sleep(0.25)
    raise TimeoutError("no settled client camera")


def gui_input(page: Any, label: str) -> Any:
    """The input element of a viser GUI widget, found by its label (viser's own e2e recipe)."""
    return page.locator(f"xpath=//label[normalize-space(.)='{label}']/ancestor::div[contains(@class,'Flex-root')][1]//input").first
