"""Viewer benchmark in headless Chromium: the PR2 standing in the IAI kitchen (142 frames,
119 visual meshes, 43 DoFs).

``open_to_first_frame_s``: from opening the page of a running viewer until a screenshot
shows 90 % of the pixels the settled scene draws. ``start``: the same scene with
``kineverse view model.json`` in a new process, seconds from the process start until it
prints the URL, and until the browser (opening the URL as soon as it is printed) shows
the scene; once with an empty mesh cache (``cold``) and once with it filled (``warm``).
``server_phases_s``: where the server's time goes (since its process started).

``update_hz.pr2_kitchen``: pose updates per second the page applied to its scene while
every DoF changes continuously (``applied_hz``: message windows moving one node that a
drawn frame applied; see ``_viewer_probe.py``). ``frames_hz.pr2_kitchen``: frames per
second the browser drew that showed new poses (``browser_fresh_fps``) -- when the page
draws slower than updates arrive, one frame applies several updates and shows the last.
Beside them, from the same window (``rates``): ``server_hz``, updates the viewer pushed to
viser (one atomic message window each); ``received_hz``, such windows that reached the
page; ``browser_fps``, frames WebGL drew; ``draw_calls_per_frame``. ``idle_fps``: frames
drawn per second while nothing moves (viser draws on demand, plus a 1 s heartbeat).
``model_change_to_view_ms``: a live world, from submitting a new body to the model server
until the browser shows the new model version, median of 5.

The peer (same run, same measures): raw viser moving 100 boxes as fast as the browser
takes them, the library's own floor on this machine.

``--gl``: Chromium's software WebGL, SwiftShader (its default) or Mesa's llvmpipe through
ANGLE on EGL; ``--lp-threads``: llvmpipe's rasteriser threads (``LP_NUM_THREADS``).

Run: ``python bench/viewer_bench.py [--json] [--seconds 5] [--gl llvmpipe]`` (needs Debian's
chromium).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import sys
import tempfile
import threading
import time
import warnings

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
import kineverse.math as km
from _viewer_probe import PROBE, probe, rates
from _viewer_start import first_frame, server_phases, start
from browser import Page, chromium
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


def driven(context, url: str, node: str, step, count, seconds: float) -> dict:
    """``rates`` while ``step(k)`` runs as fast as it can in a thread, then ``idle_fps``."""
    page = Page(context, url, init_script=PROBE)
    stop = threading.Event()

    def drive() -> None:
        k = 0
        while not stop.is_set():
            k += 1
            step(k)

    try:
        page.wait_for_status("update", timeout=60)
        page.page.wait_for_timeout(3000)  # meshes in
        thread = threading.Thread(target=drive, daemon=True)
        thread.start()
        page.page.wait_for_timeout(500)
        found = rates(page.page, node, seconds, count)
        stop.set()
        thread.join()
        page.page.wait_for_timeout(1500)  # the last windows drawn
        a = probe(page.page)
        page.page.wait_for_timeout(min(seconds, 4.0) * 1000)
        b = probe(page.page)
        found["idle_fps"] = round((b.get("frames", 0) - a.get("frames", 0)) / (b["t"] - a["t"]), 1)
        return found
    finally:
        stop.set()
        page.close()


def ours(context, viewer, seconds: float) -> dict:
    symbols = list(viewer.poses.symbols)
    moving = next(
        n
        for n in viewer.nodes.nodes.values()
        if n.parent is not None
        and km.is_symbolic(n.frame.T_parent_frame)
        and km.free_symbols(n.frame.T_parent_frame)
    )

    def step(k: int) -> None:
        viewer.set_values({s: 0.2 * np.sin(0.05 * k + i) for i, s in enumerate(symbols)})
        time.sleep(0.002)

    return driven(context, viewer.url, moving.name, step, lambda: viewer.updates, seconds)


def raw_viser(context, seconds: float) -> dict:
    """The peer: plain viser, 100 boxes moved per update (one atomic window each)."""
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    server.scene.configure_environment_map(None)
    boxes = [
        server.scene.add_box(
            f"/b{i}", dimensions=(0.1, 0.1, 0.1), position=(i % 10 * 0.2, i // 10 * 0.2, 0)
        )
        for i in range(100)
    ]
    server.gui.add_markdown("· update")
    sent = [0]

    def step(k: int) -> None:
        with server.atomic():
            for i, b in enumerate(boxes):
                b.position = (i % 10 * 0.2, i // 10 * 0.2, 0.1 * np.sin(0.05 * k + i))
                b.wxyz = (np.cos(0.01 * k), 0.0, 0.0, np.sin(0.01 * k))
        sent[0] += 1
        time.sleep(0.002)

    try:
        return driven(
            context, f"http://127.0.0.1:{server.get_port()}", "/b0", step, lambda: sent[0], seconds
        )
    finally:
        server.stop()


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
        box = RigidBody(pose=km.translation(0.5, -0.5, 1.0), visuals=(Shape(Box((0.4, 0.4, 0.4))),))
        page.page.evaluate(WATCH)
        for k in range(repeats):
            change = Append("marker", Create("marker", box)) if k % 2 == 0 else Delete("marker")
            sent = time.time()
            version = client.submit([change], wait=False)
            deadline, found = time.monotonic() + 10, None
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    parser.add_argument("--seconds", type=float, default=5.0, help="update-rate window [s]")
    parser.add_argument(
        "--gl", choices=("swiftshader", "llvmpipe"), default="swiftshader", help="WebGL back end"
    )
    parser.add_argument("--lp-threads", type=int, default=None, help="LP_NUM_THREADS (llvmpipe)")
    args = parser.parse_args()

    from kineverse.viewer import Viewer

    model = pr2_kitchen()
    scratch = tempfile.mkdtemp(prefix="kineverse-viewer-bench-")
    file = pathlib.Path(scratch) / "pr2_kitchen.json"
    file.write_text(json.dumps(model.save()))
    caches = [str(pathlib.Path(scratch) / name) for name in ("start", "phases")]
    env = {"LP_NUM_THREADS": str(args.lp_threads)} if args.lp_threads else None
    load_before = [round(x, 2) for x in os.getloadavg()]
    with chromium(args.gl, env) as context:  # each pair: an empty mesh cache, then the filled one
        starts = {"cold": start(context, file, caches[0]), "warm": start(context, file, caches[0])}
        phases = server_phases(file, caches[1]), server_phases(file, caches[1])
        viewer = Viewer(model, port=0)
        try:
            while viewer.updates == 0 or viewer.nodes.pending:
                time.sleep(0.05)
            page = Page(context, viewer.url)
            opened = first_frame(page)
            page.close()
            our_rates = ours(context, viewer, args.seconds)
        finally:
            viewer.close()
        peer_rates = raw_viser(context, args.seconds)
        change_ms = model_change(context)
    result = {
        "open_to_first_frame_s": round(opened, 2),
        "update_hz": {"pr2_kitchen": our_rates["applied_hz"]},
        "frames_hz": {"pr2_kitchen": our_rates["browser_fresh_fps"]},
        "model_change_to_view_ms": round(change_ms, 1),
        "start": starts,
        "server_phases_s": {"cold": phases[0], "warm": phases[1]},
        "rates": {"pr2_kitchen": our_rates, "peer_raw_viser_100_boxes": peer_rates},
        "gl": args.gl,
        "load_average": {"start": load_before, "end": [round(x, 2) for x in os.getloadavg()]},
    }
    print(json.dumps(result))
    if not args.json:
        print(
            "targets: first frame ≤ 3 s, updates ≥ 30 Hz, model change ≤ 1000 ms", file=sys.stderr
        )


if __name__ == "__main__":
    main()
