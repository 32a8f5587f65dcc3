"""Replaying an MCAP recording in the viewer: the recorded URDF's bodies moved along the
recorded TF tree, with a time slider and a play button."""

from __future__ import annotations

import threading
import time
import warnings
from collections.abc import Callable
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from ..errors import KineverseError
from ..model import Model, Path, unescape_part
from ._assets import AssetCache
from ._panel import Panel
from ._scene import BodyNodes
from ._server import server_url, start_server
from ._viewer import MESH_SECONDS

__all__ = ["ReplayViewer"]

PREFIX = "recording"


def _bodies(urdf: str) -> tuple[Model, dict[str, Path]]:
    """The model of a recorded URDF and {TF frame name: body path}."""
    from ..kinematics import load_urdf

    model = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # missing visual meshes: drawn as nothing
        prefix = load_urdf(model, urdf, prefix=PREFIX)
    links = model.get(prefix).links
    return model, {unescape_part(key): prefix / "links" / key for key in links}


class ReplayViewer:
    """A browser view of a recording (see :class:`kineverse.interop.mcap.McapRecorder`)
    on http://host:port: a time slider over its samples, play/pause, the usual toggles.
    A recording whose model changes (a new ``/robot_description``) redraws at that time.

    The page is served before the file is read (``on_serving(url)`` is called then); the
    frames and their poses are shown first and the meshes follow, a few at a time, while
    the time slider already works. ``full_meshes``: see :class:`Viewer`.
    """

    def __init__(
        self,
        recording: str | FilePath | Any,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        speed: float = 1.0,
        shadows: bool = False,
        environment: bool = False,
        full_meshes: bool = False,
        on_serving: Callable[[str], None] | None = None,
    ) -> None:
        from ..interop.mcap import Recording, read_recording

        self.speed = float(speed)
        self.server = start_server(host, port, shadows=shadows, environment=environment)
        self.nodes = BodyNodes(self.server, AssetCache(full=full_meshes), shadows=shadows)
        self.panel = Panel(self.server, self.nodes, lambda *_: None, joints=False)
        try:
            if on_serving is not None:
                on_serving(self.url)
            self.panel.status.content = "reading the recording…"
            self.recording = (
                recording if isinstance(recording, Recording) else read_recording(recording)
            )
            if not self.recording.descriptions or not self.recording.times:
                raise KineverseError(
                    f"{self.recording.path}: no /robot_description or no samples (/tf, "
                    "/joint_states) to replay"
                )
        except BaseException:
            self.server.stop()
            raise
        self._models: dict[int, tuple[Model, dict[str, Path]]] = {}
        self._shown = -1
        times = np.asarray(self.recording.times, dtype=np.int64)
        self._t0 = int(min(times[0], self.recording.descriptions[0][0]))
        self.duration = float(times[-1] - self._t0) / 1e9
        steps = np.diff(times) / 1e9
        step = float(np.min(steps[steps > 0])) if np.any(steps > 0) else 0.01
        gui = self.server.gui
        with gui.add_folder("Replay", order=-1):
            self.time = gui.add_slider(
                "time [s]", 0.0, max(self.duration, step), step, 0.0, hint=str(self.recording.path)
            )
            self.playing = gui.add_checkbox("Play", False)
        self.time.on_update(lambda _: self.show(self.time.value))
        self.updates = 0
        self._t = 0.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, daemon=True, name="kineverse-replay")
        self.show(0.0)
        self._thread.start()

    @property
    def url(self) -> str:
        return server_url(self.server)

    def show(self, t: float) -> None:
        """Show the recording at ``t`` seconds after its start."""
        stamp = self._t0 + round(t * 1e9)
        with self._lock:
            k = max(0, self.recording.description_at(stamp))
            if k not in self._models:
                self._models[k] = _bodies(self.recording.descriptions[k][1])
            model, bodies = self._models[k]
            poses = self.recording.world_poses(stamp)
            with self.server.atomic():
                if k != self._shown:  # frames now, their meshes from the play thread
                    self.nodes.sync({p: model.get(p) for p in bodies.values()})
                    self.panel.set_paths(model)
                    self._shown = k
                self.nodes.set_poses({bodies[n]: T for n, T in poses.items() if n in bodies})
                if self.updates == 0:
                    self.nodes.frame_camera()
                self.updates += 1
                self._t = t
                self._status()

    def _status(self) -> None:
        pending = self.nodes.pending
        loading = f" · {pending} meshes to load" if pending else ""
        self.panel.status.content = (
            f"**{self.recording.path.name}** · t = {self._t:.2f} of {self.duration:.2f} s · "
            f"{len(self.nodes.nodes)} frames{loading} · update {self.updates}"
        )

    def _play(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(1 / 30):
            if self.nodes.pending:  # the meshes, a few between two frames
                with self._lock, self.server.atomic():
                    self.nodes.add_pending(MESH_SECONDS)
                    self._status()
            now = time.monotonic()
            if self.playing.value and self.duration > 0:
                t = (self.time.value + (now - last) * self.speed) % self.duration
                self.time.value = t  # its callback shows the frame
            last = now

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.server.stop()

    def __enter__(self) -> ReplayViewer:
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()
