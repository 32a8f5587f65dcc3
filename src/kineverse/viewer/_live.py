"""The viewer of a live world: the model mirrored from a model server, the sliders on the
frame publisher's joint-state stream (publishing, and following other publishers)."""

from __future__ import annotations

import uuid
from typing import Any

from .. import math as km
from ..interop._joint_states import joint_state_payload, read_joint_state
from ..model import PathLike
from ._viewer import Viewer

__all__ = ["LiveViewer"]


class LiveViewer(Viewer):
    """A :class:`Viewer` of the model served in ``world``, mirrored through an operations
    client: uploads, new joints and removed objects appear as the server applies them.

    Moving a slider publishes a joint state ``{"v": 1, "name": [...], "position": [...]}``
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
    ) -> None:
        from ..network import OperationsClient

        self.session = session
        self.mirror = OperationsClient(session, world, timeout=timeout)
        self.source = uuid.uuid4().hex
        self._joint_states_key = self.mirror.keys.joint_states
        try:
            super().__init__(
                self.mirror.model,
                root=root,
                host=host,
                port=port,
                rate=rate,
                title=world,
                shadows=shadows,
                environment=environment,
            )
        except BaseException:
            self.mirror.close()
            raise
        self._publisher = session.declare_publisher(self._joint_states_key)
        self._subscriber = session.declare_subscriber(self._joint_states_key, self._on_state)
        self.on_user_values.append(self._publish)

    @property
    def version(self) -> int:
        """The server's model version the mirror (and the view) reflects."""
        return self.mirror.version

    def _publish(self, values: dict[km.Symbol, float]) -> None:
        self._publisher.put(joint_state_payload(values, self.source))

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
        self._subscriber.undeclare()
        self._publisher.undeclare()
        self.mirror.close()
