"""The viewer benchmark's start-up measures: ``kineverse view FILE`` from its process
start (URL printed, scene shown), where the server's time goes, and when a page first
shows the settled scene."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import time

from browser import Page, drawn, scene_region

PHASES = """
import time; t0 = time.monotonic(); out = {}
def mark(name): out[name] = round(time.monotonic() - t0, 3)
import kineverse.cli, viser; mark("imports")
from kineverse.cli._view import load_model_file
from kineverse.model import Model
from kineverse.viewer import Viewer
viewer = Viewer(Model(), port=0); mark("serving")
viewer.set_model(load_model_file(%(file)r)); mark("model_read")
while viewer.nodes.bounds() is None: time.sleep(0.002)  # frames placed
mark("frames_sent")
while viewer.nodes.pending: time.sleep(0.002)
mark("meshes_sent"); viewer.close(); print(out)
"""


def first_frame(page: Page, timeout: float = 60.0) -> float:
    """Seconds from opening ``page`` until 90 % of the settled scene's pixels show."""
    series = []
    while time.monotonic() - page.opened < timeout:
        count = int(drawn(scene_region(page.pixels())).sum())
        series.append((time.monotonic() - page.opened, count))
        recent = [c for _, c in series[-6:]]
        if len(series) > 6 and count > 1000 and max(recent) - min(recent) < 0.01 * count:
            break
    final = series[-1][1]
    return next(t for t, c in series if c >= 0.9 * final)


def start(context, file: pathlib.Path, cache: str) -> dict[str, float]:
    """``kineverse view FILE`` from process start: URL printed, scene in the browser."""
    env = {**os.environ, "KINEVERSE_CACHE_DIR": cache}
    cmd = [sys.executable, "-m", "kineverse", "view", str(file), "--port", "0"]
    began = time.monotonic()
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env
    )
    try:
        line = ""
        while "viewer on http" not in line:
            line = proc.stdout.readline() if proc.stdout else ""
            if not line:
                raise RuntimeError("kineverse view ended without printing its URL")
        url_s = time.monotonic() - began
        page = Page(context, line.split("viewer on ")[1].split()[0])
        try:
            shown = first_frame(page) + (page.opened - began)
        finally:
            page.close()
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    return {"url_s": round(url_s, 2), "first_frame_s": round(shown, 2)}


def server_phases(file: pathlib.Path, cache: str) -> dict[str, float]:
    env = {**os.environ, "KINEVERSE_CACHE_DIR": cache}
    done = subprocess.run(
        [sys.executable, "-c", PHASES % {"file": str(file)}],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=True,
    )
    return eval(done.stdout.strip().splitlines()[-1], {})  # our own dict literal
