"""The viewer of a live world: the model mirrored from a model server, the sliders on the
frame publisher's joint-state stream (publishing, and following other publishers)."""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Mapping
from typing import Any

from .. import math as km
from ..interop._joint_states import read_joint_state
from ..model import Model, PathLike
from ._viewer import Viewer

__all__ = ["LiveViewer"]


class LiveViewer(Viewer):
    """A :class:`Viewer` of the model served in ``world``, mirrored through an operations
    client: uploads, new joints and removed objects appear as the server applies them.

    The page is served before the model is fetched: ``on_serving(url)`` is called then
    (``kineverse view --world`` prints the URL there), so a browser loads the client
    while the mirror reads the server's history. Received meshes are confined to this
    machine's package roots (``packages`` {name: directory}, ``ROS_PACKAGE_PATH``, the
    shipped and installed packages; see :class:`kineverse.network.MeshGuard`): others are
    drawn as nothing and listed in ``viewer.mirror.meshes.refused``.

    Moving a slider publishes a joint state ``{"v": 2, "name": [...], "position": [...]}``
    on ``kineverse/<world>/joint_states`` (the frame publisher's input); joint states that
    other programs publish there move the view and the sliders.
    """

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        root: PathLike = "",
        host: str = "127.0.0.1",
        port: int = 8080,
        rate: float = 60.0,
        timeout: float = 5.0,
        shadows: bool = False,
        environment: bool = False,
        packages: Mapping[str, str | os.PathLike[str]] | None = None,
        full_meshes: bool = False,
        on_serving: Callable[[str], None] | None = None,
    ) -> None:
        from ..network import OperationsClient

        self.session = session
        self.mirror: Any = None
        self.source = uuid.uuid4().hex
        super().__init__(
            Model(),
            root=root,
            host=host,
            port=port,
            rate=rate,
            title=world,
            shadows=shadows,
            environment=environment,
            full_meshes=full_meshes,
        )
        try:
            if on_serving is not None:
                on_serving(self.url)
            self.mirror = OperationsClient(session, world, timeout=timeout, packages=packages)
            self.set_model(self.mirror.model)
            key = self.mirror.keys.joint_states
            self._publisher = session.declare_publisher(key)
            self._subscriber = session.declare_subscriber(key, self._on_state)
        except BaseException:
            self.close()
            raise
        self.on_user_values.append(self._publish)

    @property
    def version(self) -> int:
        """The server's model version the mirror (and the view) reflects (-1 before the
        model arrived)."""
        return self.mirror.version if self.mirror is not None else -1

    def _publish(self, values: dict[km.Symbol, float]) -> None:
        from ..network import joint_state_message

        self._publisher.put(joint_state_message(values, source=self.source))

    def _on_state(self, sample: Any) -> None:
        symbols = self.poses.symbols if self.poses is not None else ()
        payload = sample.payload.to_bytes()
        values = read_joint_state(payload, symbols, ignore_source=self.source)
        if values:
            self.set_values(values)

    def close(self) -> None:
        if self._stop.is_set():
            return
        super().close()
        for name in ("_subscriber", "_publisher"):
            handle = getattr(self, name, None)
            if handle is not None:
                handle.undeclare()
        if self.mirror is not None:
            self.mirror.close()
