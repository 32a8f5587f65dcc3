"""What the viewer benchmark counts in the page (a script run before viser's own).

viser's client decodes the websocket in a worker, which posts each message window to the
page as ``{type: "message_batch", messages: [...]}``; the page queues them and applies the
queue at the start of its next drawn frame (viser renders on demand: a frame is drawn when
messages arrive, and once a second otherwise). The probe counts, per second:

* ``received_hz``: windows that carry a new pose (``SetPositionMessage``) of one scene node
  (``window.__kvnode``) and reached the page;
* ``applied_hz``: those of them a drawn frame has applied to the scene since: the scene
  state was updated with each of them (several in one frame if they came faster than the
  page draws; only the last one of those is ever seen on screen);
* ``browser_fps``: frames in which WebGL drew something;
* ``browser_fresh_fps``: drawn frames that applied at least one new window (any node), i.e.
  frames that showed new poses;
* ``draw_calls_per_frame``: WebGL draw calls per drawn frame.

Reading the worker's windows relies on viser 1.x's client internals (a benchmark-only
dependency): if they change, ``received_hz`` and ``applied_hz`` read 0, not wrong numbers.
"""

from __future__ import annotations

import time
from typing import Any

PROBE = """(() => {
  const st = window.__kvprobe = {frames: 0, fresh: 0, batches: 0, received: 0, applied: 0,
                                 draws: 0};
  let drew = false, seen = 0, waiting = 0;
  for (const C of [window.WebGL2RenderingContext, window.WebGLRenderingContext]) {
    if (!C) continue;
    for (const f of ['drawElements', 'drawArrays', 'drawElementsInstanced',
                     'drawArraysInstanced', 'drawRangeElements']) {
      const original = C.prototype[f];
      if (!original) continue;
      C.prototype[f] = function (...args) {
        drew = true; st.draws += 1; return original.apply(this, args);
      };
    }
  }
  const moves = (data) => {
    const node = window.__kvnode;
    if (!node || !data || data.type !== 'message_batch' || !data.messages) return false;
    return data.messages.some(m => m.type === 'SetPositionMessage' && m.name === node);
  };
  const Original = window.Worker;
  window.Worker = function (...args) {
    const worker = new Original(...args);
    worker.addEventListener('message', (event) => {
      st.batches += 1;
      if (moves(event.data)) { st.received += 1; waiting += 1; }
    });
    return worker;
  };
  window.Worker.prototype = Original.prototype;
  const tick = () => {
    if (drew) {  // the frame drawn since the last tick drained the queue first
      st.frames += 1;
      if (st.batches > seen) st.fresh += 1;
      seen = st.batches;
      st.applied += waiting;
      waiting = 0;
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


def rates(page: Any, node: str, seconds: float, server_count: Any) -> dict[str, Any]:
    """Per second over ``seconds`` (see the module doc), with ``server_hz``: updates the
    server produced (``server_count()``), each one atomic message window."""
    page.evaluate("node => { window.__kvnode = node; }", node)
    page.wait_for_timeout(300)
    a, server0 = probe(page), server_count()
    page.wait_for_timeout(seconds * 1000)
    b, server1 = probe(page), server_count()
    dt = b["t"] - a["t"]

    def per_second(key: str) -> float:
        return round((b.get(key, 0) - a.get(key, 0)) / dt, 1)

    return {
        "server_hz": round((server1 - server0) / dt, 1),
        "received_hz": per_second("received"),
        "applied_hz": per_second("applied"),
        "browser_fps": per_second("frames"),
        "browser_fresh_fps": per_second("fresh"),
        "draw_calls_per_frame": round(per_second("draws") / max(per_second("frames"), 0.1)),
    }
