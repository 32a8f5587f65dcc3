"""Viewer benchmark in headless Chromium: the PR2 standing in the IAI kitchen.

``open_to_first_frame_s``: from opening the page until a screenshot shows the scene (90 %
of the pixels the settled scene draws); ``update_hz.pr2_kitchen``: pose updates of every
moving frame per second as the browser applies them (new values of the status line seen
by a MutationObserver while all DoFs change continuously); ``model_change_to_view_ms``: a
live world, from submitting a new body to the model server until the browser shows the
new model version (the bodies come in the same atomic message window), median of 5.

The peer (stderr, same run): raw viser moving 100 boxes as fast as it can, measured the
same way (the library's own floor on this machine).

Run: ``python bench/viewer_bench.py [--json]`` (needs Debian's chromium).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys
import threading
import time
import warnings

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
import kineverse.math as km
from browser import Page, chromium, drawn, scene_region
from kineverse.kinematics import Box, RigidBody, Shape, load_urdf
from kineverse.model import Append, Create, Delete, Model, Set
from robots import URDFS

WATCH = """() => {
  window.__kv = [];
  let found = null;
  const seen = () => {
    if (found && found.isConnected) return found;
    const all = [...document.querySelectorAll('p')].filter(
      e => e.textContent.includes('· update'));
    found = all.length ? all[all.length - 1] : null;
    return found;
  };
  const record = () => {
    const el = seen();
    if (!el) return;
    const text = el.textContent;
    const last = window.__kv.length ? window.__kv[window.__kv.length - 1][1] : null;
    if (text !== last) window.__kv.push([Date.now(), text]);
  };
  new MutationObserver(record).observe(document.body,
    {subtree: true, childList: true, characterData: true});
  record();
}"""


def pr2_kitchen() -> Model:
    model = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_urdf(model, URDFS["kitchen"], prefix="kitchen")
        load_urdf(model, URDFS["pr2"], prefix="pr2")
    model.insert_after(
        "create pr2/links/base_footprint",
        "place pr2",
        Set("pr2/links/base_footprint/pose", km.translation(0.55, 0.8, 0)),
    )
    return model


def first_frame(context, url: str, timeout: float = 60.0) -> float:
    """Seconds from opening the page until 90 % of the settled scene's pixels show."""
    start = time.monotonic()
    page = Page(context, url)
    series = []
    try:
        while time.monotonic() - start < timeout:
            count = int(drawn(scene_region(page.pixels())).sum())
            series.append((time.monotonic() - start, count))
            recent = [c for _, c in series[-6:]]
            if len(series) > 6 and count > 1000 and max(recent) - min(recent) < 0.01 * count:
                break
    finally:
        page.close()
    final = series[-1][1]
    return next(t for t, c in series if c >= 0.9 * final)


def applied_hz(page: Page, seconds: float = 5.0) -> float:
    """Distinct status values the browser rendered per second."""
    page.page.evaluate(WATCH)
    time.sleep(seconds)
    seen = page.page.evaluate("window.__kv")
    seen = [s for s in seen if "update" in s[1]]
    if len(seen) < 2:
        return 0.0
    return (len(seen) - 1) / ((seen[-1][0] - seen[0][0]) / 1000)


def update_rate(context, viewer, seconds: float) -> float:
    page = Page(context, viewer.url)
    stop = threading.Event()
    symbols = list(viewer.poses.symbols) if viewer.poses else []

    def drive() -> None:
        k = 0
        while not stop.is_set():
            k += 1
            viewer.set_values({s: 0.2 * np.sin(0.05 * k + i) for i, s in enumerate(symbols)})
            time.sleep(0.002)

    try:
        page.wait_for_status("update", timeout=60)
        time.sleep(2.0)
        thread = threading.Thread(target=drive, daemon=True)
        thread.start()
        return applied_hz(page, seconds)
    finally:
        stop.set()
        page.close()


def model_change(context, repeats: int = 5) -> float:
    import socket

    from kineverse.network import ModelClient, ModelServer, open_session
    from kineverse.viewer import LiveViewer

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    s.close()
    sessions = [open_session(listen=[endpoint])] + [
        open_session(connect=[endpoint]) for _ in range(2)
    ]
    time.sleep(0.3)
    server = ModelServer(sessions[0], "bench")
    server.model.change([Append(t, op) for t, op in pr2_kitchen().operations])
    server.model.dispatch_events()
    viewer = LiveViewer(sessions[1], "bench", port=0)
    client = ModelClient(sessions[2], "bench")
    page = Page(context, viewer.url)
    times = []
    try:
        page.wait_for_status(f"version {server.model.version}", timeout=60)
        time.sleep(2.0)
        page.page.evaluate(WATCH)
        box = RigidBody(pose=km.translation(0.5, -0.5, 1.0), visuals=(Shape(Box((0.4, 0.4, 0.4))),))
        for k in range(repeats):
            change = Append("marker", Create("marker", box)) if k % 2 == 0 else Delete("marker")
            sent = time.time()
            version = client.submit([change], wait=False)
            deadline = time.monotonic() + 10
            found = None
            while found is None and time.monotonic() < deadline:
                seen = page.page.evaluate("window.__kv")
                found = next((t for t, x in seen if f"version {version} " in x), None)
                time.sleep(0.01)
            times.append((found / 1000 - sent) * 1000 if found else float("nan"))
            time.sleep(0.5)
    finally:
        page.close()
        viewer.close()
        client.close()
        server.close()
        for session in sessions:
            session.close()
    return statistics.median(times)


def raw_viser_hz(context, seconds: float) -> float:
    """The peer: plain viser, 100 boxes moved per update plus a status line."""
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    boxes = [
        server.scene.add_box(
            f"/b{i}", dimensions=(0.1, 0.1, 0.1), position=(i % 10 * 0.2, i // 10 * 0.2, 0)
        )
        for i in range(100)
    ]
    status = server.gui.add_markdown("· update 0")
    stop = threading.Event()

    def drive() -> None:
        k = 0
        while not stop.is_set():
            k += 1
            with server.atomic():
                for i, b in enumerate(boxes):
                    b.position = (i % 10 * 0.2, i // 10 * 0.2, 0.1 * np.sin(0.05 * k + i))
                    b.wxyz = (np.cos(0.01 * k), 0.0, 0.0, np.sin(0.01 * k))
                status.content = f"· update {k}"
            time.sleep(1 / 60)

    page = Page(context, f"http://127.0.0.1:{server.get_port()}")
    try:
        page.wait_for_status("update", timeout=60)
        thread = threading.Thread(target=drive, daemon=True)
        thread.start()
        return applied_hz(page, seconds)
    finally:
        stop.set()
        page.close()
        server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    parser.add_argument("--seconds", type=float, default=5.0, help="update-rate window [s]")
    args = parser.parse_args()

    from kineverse.viewer import Viewer

    model = pr2_kitchen()
    with chromium() as context:
        viewer = Viewer(model, port=0)
        try:
            while viewer.updates == 0:
                time.sleep(0.05)
            bodies = len(viewer.nodes.nodes)
            opened = first_frame(context, viewer.url)
            hz = update_rate(context, viewer, args.seconds)
        finally:
            viewer.close()
        change_ms = model_change(context)
        peer = raw_viser_hz(context, args.seconds)
    result = {
        "open_to_first_frame_s": round(opened, 2),
        "update_hz": {"pr2_kitchen": round(hz, 1)},
        "model_change_to_view_ms": round(change_ms, 1),
    }
    peers = {"frames": bodies, "peer_raw_viser_100_boxes_hz": round(peer, 1)}
    print(json.dumps(result))
    print(json.dumps(peers), file=sys.stderr)
    if not args.json:
        print("targets: first frame ≤ 3 s, ≥ 30 Hz, model change ≤ 1000 ms", file=sys.stderr)


if __name__ == "__main__":
    main()
