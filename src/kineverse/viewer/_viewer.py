"""The web viewer of a model: a viser server drawing the model's bodies, with sliders for
its free DoFs, following the model as it changes."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from .. import math as km
from ..errors import KineverseError
from ..kinematics import FramePoses
from ..model import Model, Path, PathLike
from ._assets import AssetCache
from ._panel import Panel
from ._scene import BodyNodes
from ._server import server_url, start_server

__all__ = ["Viewer"]

#: Seconds between slider and status updates while values stream in (the view itself
#: follows every one; re-rendering a few dozen sliders costs a software-WebGL browser
#: more than the scene), and of quiet after which they show the last values at once.
PANEL_PERIOD = 1.0
PANEL_SETTLE = 0.3
#: Seconds of adding meshes between two pose updates while a model's meshes load.
MESH_SECONDS = 0.05


class Viewer:
    """A browser view of ``model`` (frames at or below ``root``) on http://host:port.

    Every rigid body's visual meshes are drawn (collision shapes and frame axes by
    toggles); each free DoF gets a slider within its position limits. Changes of the model
    (its events) are picked up by a background thread at most ``rate`` times a second:
    new, changed or removed bodies appear without a restart, meshes are read once.
    ``port=0`` picks a free port. Close it with :meth:`close` (or use ``with``).

    Meshes are drawn simplified where they are large (see :class:`AssetCache`);
    ``full_meshes=True`` draws every triangle.
    """

    def __init__(
        self,
        model: Model,
        *,
        root: PathLike = "",
        host: str = "127.0.0.1",
        port: int = 8080,
        rate: float = 60.0,
        title: str = "Kineverse",
        shadows: bool = False,
        environment: bool = False,
        full_meshes: bool = False,
        assets: AssetCache | None = None,
    ) -> None:
        if not rate > 0:
            raise KineverseError(f"rate must be positive, got {rate}")
        self.model = model
        self.root = Path(root)
        self.rate = float(rate)
        self.title = title
        self.server = start_server(host, port, shadows=shadows, environment=environment)
        self.assets = assets if assets is not None else AssetCache(full=full_meshes)
        self.nodes = BodyNodes(self.server, self.assets, shadows=shadows)
        self.panel = Panel(self.server, self.nodes, self._slider_moved)
        #: Configuration values by symbol (sliders, :meth:`set_values`, joint states).
        self.values: dict[km.Symbol, float] = {}
        #: Called with {symbol: value} when a user moves a slider.
        self.on_user_values: list[Callable[[dict[km.Symbol, float]], None]] = []
        #: Number of pose updates sent and model rebuilds done.
        self.updates = 0
        self.rebuilds = 0
        self.poses: FramePoses | None = None
        self._lock = threading.Lock()
        self._model_dirty = True
        self._values_dirty = True
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._camera_set = False
        self._panel_shown = self._values_changed = 0.0
        self._panel_stale = False
        self._shown_version = -1
        self._handle = model.on_path(self.root, self._mark_model)
        self._thread = threading.Thread(target=self._loop, daemon=True, name="kineverse-viewer")
        self._thread.start()

    @property
    def url(self) -> str:
        return server_url(self.server)

    @property
    def version(self) -> int:
        """The model version the view shows (in its status line)."""
        return self.model.version

    def set_model(self, model: Model) -> None:
        """Show ``model`` instead (and follow its events from now on).

        ``kineverse view FILE`` serves an empty model first and sets the file's once it is
        read, so the browser loads its page meanwhile."""
        with self._lock:
            self._handle.remove()
            self.model = model
            self._handle = model.on_path(self.root, self._mark_model)
        self._mark_model()

    # -- inputs ----------------------------------------------------------------------------
    def _mark_model(self, _paths: Any = None) -> None:
        self._model_dirty = True
        self._wake.set()

    def _slider_moved(self, symbol: km.Symbol, value: float) -> None:
        with self._lock:
            if abs(self.values.get(symbol, 0.0) - value) <= 1e-12:
                return  # the program set it
            self.values[symbol] = value
            self._values_dirty = True
        self._wake.set()
        for callback in self.on_user_values:
            callback({symbol: value})

    def set_values(self, values: Mapping[km.Symbol, float]) -> None:
        """Set configuration values (the sliders follow)."""
        with self._lock:
            self.values.update({s: float(v) for s, v in values.items()})
            self._values_dirty = True
        self._wake.set()

    # -- the loop --------------------------------------------------------------------------
    def _loop(self) -> None:
        period = 1.0 / self.rate
        while not self._stop.is_set():
            self._wake.wait(timeout=0.25)
            self._wake.clear()
            if self._stop.is_set():
                break
            started = time.monotonic()
            try:
                self.refresh()
            except Exception as exc:  # keep serving; show what went wrong
                self.panel.status.content = f"**error:** {type(exc).__name__}: {exc}"
            self._stop.wait(max(0.0, period - (time.monotonic() - started)))

    def refresh(self) -> None:
        """Bring the scene up to date now (the background thread calls this)."""
        if self._model_dirty:
            self._model_dirty = False
            self._rebuild()
        with self._lock:
            dirty, self._values_dirty = self._values_dirty, False
            values = dict(self.values)
        if self.poses is None:
            return
        now = time.monotonic()
        if dirty:
            self._values_changed = now
        panel_due = now - self._panel_shown >= PANEL_PERIOD or (
            not dirty and now - self._values_changed >= PANEL_SETTLE
        )
        if dirty or (self._panel_stale and panel_due):
            with self.server.atomic():  # one message window per update
                if dirty:
                    self.nodes.set_poses(self.poses(values))
                    self.updates += 1
                self._panel_stale = True
                # the sliders and the status line follow once a second while values
                # stream, then when they stop; a new model version at once
                if panel_due or self._shown_version != self.version:
                    shown = {s: values[s] for s in self.poses.symbols if s in values}
                    self.panel.show_values(shown)
                    self._status()
                    self._panel_shown, self._panel_stale = now, False
            if not self._camera_set and self.nodes.nodes:
                self._camera_set = self.nodes.frame_camera()
        if self.nodes.pending:  # meshes after the frames: poses and sliders work meanwhile
            self.nodes.add_pending(MESH_SECONDS)
            self._panel_stale = True
            self._wake.set()

    def _rebuild(self) -> None:
        with self._lock:
            model = self.model
        poses = FramePoses(model, self.root)
        with self.server.atomic():
            self.nodes.sync(poses.frames)
            with self._lock:
                self.values.update(self.panel.set_dofs(model, poses.symbols, self.values))
            self.panel.set_paths(model)
            self.poses = poses
            self.rebuilds += 1
            self._values_dirty = True  # new frames get their poses; moved ones are resent

    def _status(self) -> None:
        n_dofs = len(self.poses.symbols) if self.poses else 0
        loading = f" · {self.nodes.pending} meshes to load" if self.nodes.pending else ""
        self._shown_version = self.version
        if self._shown_version < 0:  # a live world's model not fetched yet
            self.panel.status.content = f"**{self.title}** · fetching the model · update 0"
            return
        self.panel.status.content = (
            f"**{self.title}** · version {self._shown_version} · {len(self.nodes.nodes)} "
            f"frames · {n_dofs} DoFs{loading} · update {self.updates}"
        )

    def close(self) -> None:
        """Stop the viewer's thread and its web server (idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=5.0)
        self._handle.remove()
        self.server.stop()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()
