"""The viewer of a live world: the model mirrored from a model server, the sliders on the
frame publisher's joint-state stream (publishing, and following other publishers)."""

from __future__ import annotations

import json
import uuid
from typing import Any

from .. import math as km
from ..errors import SymbolError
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
    ) -> None:
        from ..network import OperationsClient

        self.session = session
        self.mirror = OperationsClient(session, world, timeout=timeout)
        self.source = uuid.uuid4().hex
        self._joint_states_key = self.mirror.keys.joint_states
        try:
            super().__init__(
                self.mirror.model, root=root, host=host, port=port, rate=rate, title=world
            )
        except BaseException:
            self.mirror.close()
            raise
        self._publisher = session.declare_publisher(self._joint_states_key)
        self._subscriber = session.declare_subscriber(self._joint_states_key, self._on_state)
        self.on_user_values.append(self._publish)

    def _publish(self, values: dict[km.Symbol, float]) -> None:
        doc = {
            "v": 1,
            "name": [s.name for s in values],
            "position": [float(v) for v in values.values()],
            "source": self.source,
        }
        self._publisher.put(json.dumps(doc))

    def _on_state(self, sample: Any) -> None:
        try:
            doc = json.loads(sample.payload.to_bytes())
            if doc.get("source") == self.source:
                return  # our own
            names, positions = doc["name"], doc["position"]
            pairs = list(zip(names, positions, strict=True))
        except Exception:
            return  # malformed: the frame publisher warns about it
        values: dict[km.Symbol, float] = {}
        poses = self.poses
        by_short = {s.dof.rsplit("/", 1)[-1]: s for s in poses.symbols} if poses is not None else {}
        for name, value in pairs:
            symbol = _symbol(str(name), by_short)
            if symbol is not None and isinstance(value, (int, float)):
                values[symbol] = float(value)
        if values:
            self.set_values(values)

    def close(self) -> None:
        if self._stop.is_set():
            return
        super().close()
        self._subscriber.undeclare()
        self._publisher.undeclare()
        self.mirror.close()


def _symbol(name: str, by_short: dict[str, km.Symbol]) -> km.Symbol | None:
    """A joint state's name → its symbol: a symbol name, a joint path or a joint's name."""
    try:
        if "__" in name:
            return km.symbol_from_name(name)
        return by_short.get(name) or km.Position(name)
    except SymbolError:
        return None
