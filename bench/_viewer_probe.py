"""What the viewer benchmark counts, on both ends of viser's websocket.

* :class:`WireCounter`: the message windows the browser receives (Playwright's websocket
  events, before any rendering), decoded to count the windows that carry a new position
  of one scene node. This reads viser 1.x's wire format ([8 bytes size][8 bytes zstd
  size][zstd msgpack {"messages": [...]}]...), a benchmark-only dependency: if it
  changes, the count is None rather than wrong.
* :data:`PROBE`: a script run in the page before viser's own: it counts the animation
  frames in which WebGL drew something, and among those the frames that drew new data
  (a message batch from viser's websocket worker arrived since the frame before).
"""

from __future__ import annotations

import time
from typing import Any

PROBE = """(() => {
  const st = window.__kvprobe = {frames: 0, fresh: 0, batches: 0};
  let drew = false, seen = 0;
  for (const C of [window.WebGL2RenderingContext, window.WebGLRenderingContext]) {
    if (!C) continue;
    for (const f of ['drawElements', 'drawArrays', 'drawElementsInstanced',
                     'drawArraysInstanced', 'drawRangeElements']) {
      const original = C.prototype[f];
      if (!original) continue;
      C.prototype[f] = function (...args) { drew = true; return original.apply(this, args); };
    }
  }
  const Original = window.Worker;
  window.Worker = function (...args) {
    const worker = new Original(...args);
    worker.addEventListener('message', () => { st.batches += 1; });
    return worker;
  };
  window.Worker.prototype = Original.prototype;
  const tick = () => {
    if (drew) {
      st.frames += 1;
      if (st.batches > seen) st.fresh += 1;
      seen = st.batches;
    }
    drew = false;
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
})()"""


def probe(page: Any) -> dict[str, float]:
    """The page's counters now, with the time (s)."""
    found = page.evaluate("window.__kvprobe || null") or {}
    return {**found, "t": time.monotonic()}


class WireCounter:
    """Counts the websocket windows that set ``node``'s position (see the module doc)."""

    def __init__(self, page: Any) -> None:
        self.node: str | None = None
        self.windows = 0
        self.decoded = True
        page.on("websocket", lambda ws: ws.on("framereceived", self._frame))

    def _frame(self, payload: Any) -> None:
        if self.node is None or not isinstance(payload, bytes | bytearray):
            return
        try:
            import msgspec
            import zstandard

            size = int.from_bytes(payload[0:8], "little")
            compressed = int.from_bytes(payload[8:16], "little")
            inner = zstandard.ZstdDecompressor().decompress(
                bytes(payload[16 : 16 + compressed]), max_output_size=size
            )
            messages = msgspec.msgpack.decode(inner)["messages"]
        except Exception:  # another wire format: say so instead of counting wrong
            self.decoded = False
            return
        if any(
            m.get("type") == "SetPositionMessage" and m.get("name") == self.node for m in messages
        ):
            self.windows += 1


def rates(page: Any, wire: WireCounter, seconds: float, server_count: Any) -> dict[str, Any]:
    """Per second over ``seconds``: updates the server produced (``server_count()``),
    windows moving the probe node that reached the browser, frames WebGL drew and frames
    that drew new data. Playwright delivers websocket events while it waits in the page."""
    a, wire0, server0 = probe(page), wire.windows, server_count()
    page.wait_for_timeout(seconds * 1000)
    b, wire1, server1 = probe(page), wire.windows, server_count()
    dt = b["t"] - a["t"]
    return {
        "server_hz": round((server1 - server0) / dt, 1),
        "wire_hz": round((wire1 - wire0) / dt, 1) if wire.decoded else None,
        "browser_fps": round((b.get("frames", 0) - a.get("frames", 0)) / dt, 1),
        "browser_fresh_fps": round((b.get("fresh", 0) - a.get("fresh", 0)) / dt, 1),
    }
