"""Headless Chromium (Debian's package) driven by Playwright, for the viewer's tests and
benchmark: pages on 127.0.0.1 only, screenshots as pixel arrays."""

from __future__ import annotations

import contextlib
import io
import os
import pathlib
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

CHROMIUM = pathlib.Path("/usr/bin/chromium")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
VIEWPORT = {"width": 1100, "height": 600}
#: Chromium's WebGL without a GPU: SwiftShader (its default; Vulkan on the CPU) or Mesa's
#: llvmpipe through ANGLE's OpenGL ES back end on EGL (needs libegl-mesa0).
GL_FLAGS = {
    "swiftshader": ["--disable-gpu"],
    "llvmpipe": ["--use-gl=angle", "--use-angle=gl-egl", "--ignore-gpu-blocklist"],
}


@contextlib.contextmanager
def chromium(gl: str = "swiftshader", env: dict[str, str] | None = None) -> Iterator[Any]:
    """A browser context in a new, empty user-data directory; closed on exit. ``gl``: a
    key of :data:`GL_FLAGS`; ``env``: extra environment (e.g. ``LP_NUM_THREADS``)."""
    from playwright.sync_api import sync_playwright

    profile = tempfile.mkdtemp(prefix="kineverse-chromium-")
    try:
        with sync_playwright() as p:
            context = p.chromium.launch_persistent_context(
                profile,
                executable_path=str(CHROMIUM),
                args=FLAGS + GL_FLAGS[gl],
                env={**os.environ, **(env or {})},
                headless=True,
                viewport=VIEWPORT,
                timeout=60_000,
            )
            try:
                yield context
            finally:
                context.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


class Page:
    """A page of the viewer: every request it makes is recorded (to check that nothing
    leaves 127.0.0.1)."""

    def __init__(
        self,
        context: Any,
        url: str,
        *,
        init_script: str | None = None,
        setup: Callable[[Any], Any] | None = None,
    ) -> None:
        self.page = context.new_page()
        self.requests: list[str] = []
        self.page.on("request", lambda r: self.requests.append(r.url))
        # one browser action (navigation, screenshot) may take long where software WebGL
        # shares two cores with other test suites; a bound for failures only
        self.page.set_default_timeout(120_000)
        if init_script is not None:  # runs before the page's own scripts
            self.page.add_init_script(init_script)
        if setup is not None:  # e.g. listeners that must see the first websocket
            setup(self.page)
        self.opened = time.monotonic()
        self.page.goto(url)

    def status(self) -> str:
        """The viewer's status line ('… version V · … update U')."""
        found = self.page.get_by_text("· update", exact=False)
        return found.first.inner_text() if found.count() else ""

    def wait_for_status(self, text: str, timeout: float = 60.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.status():
                return True
            time.sleep(0.02)
        return False

    def pixels(self) -> np.ndarray:
        """A screenshot as an (H, W, 3) uint8 array."""
        from PIL import Image

        png = self.page.screenshot()
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    def save(self, path: str | pathlib.Path) -> None:
        self.page.screenshot(path=str(path))

    def close(self) -> None:
        self.page.close()


def scene_region(image: np.ndarray) -> np.ndarray:
    """The part of a screenshot where the scene is drawn: left of viser's control panel,
    below its notices (a "software WebGL" one on this machine), above the axes gizmo."""
    h, w = image.shape[:2]
    return image[int(h * 0.22) : int(h * 0.9), int(w * 0.08) : int(w * 0.64)]


def drawn(image: np.ndarray) -> np.ndarray:
    """Pixels darker than the background and the grid lines: something is drawn there."""
    return image.astype(int).sum(axis=2) < 3 * 190


def changed(a: np.ndarray, b: np.ndarray, threshold: int = 40) -> np.ndarray:
    """Pixels that differ clearly between two screenshots."""
    return np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > threshold


def wait_drawn(page: Page, pixels: int, timeout: float = 120.0) -> np.ndarray:
    """A screenshot with at least ``pixels`` drawn pixels in the scene region (meshes
    arrive and are parsed after the page opens), once rendering has settled."""
    deadline = time.monotonic() + timeout
    image = page.pixels()
    while drawn(scene_region(image)).sum() < pixels and time.monotonic() < deadline:
        time.sleep(0.25)
        image = page.pixels()
    return settle(page)


def wait_changed(page: Page, reference: np.ndarray, pixels: int, timeout: float = 120.0):
    """A settled screenshot once at least ``pixels`` of the scene region differ from
    ``reference`` (or the last one at the timeout)."""
    deadline = time.monotonic() + timeout
    image = page.pixels()
    while (
        changed(scene_region(reference), scene_region(image)).sum() < pixels
        and time.monotonic() < deadline
    ):
        time.sleep(0.25)
        image = page.pixels()
    return settle(page)


def settle(page: Page, seconds: float = 1.0) -> np.ndarray:
    """A screenshot once two taken ``seconds`` apart agree (rendering done), bounded."""
    previous = page.pixels()
    for _ in range(10):
        time.sleep(seconds)
        current = page.pixels()
        if changed(previous, current).sum() < 50:
            return current
        previous = current
    return previous
