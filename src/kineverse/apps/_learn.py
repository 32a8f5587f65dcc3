"""Learning the articulation of an object the robot has no model of (issue 18 item 5): its
parts are seen in the pose observations; once a part has moved and come to rest, the
articulation is estimated from the observed poses, written as operations and uploaded to
the model server, where the tracker and the tidy-up behaviour pick it up."""

from __future__ import annotations

import json
import threading
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..errors import EstimationError, KineverseError
from ..model import Path
from ..network import PROTOCOL_VERSION, OperationsClient
from ..sim import SimKeys, read_observation
from ._learn_model import LearnedModel, learned_changes, part_shapes

__all__ = ["LearnerNode"]

_MAX_ROWS = 4000  # observations kept per object (older ones thinned out beyond it)
#: the families tried by default: the ones with one joint value that the simulator, the
#: tracker and the pushing controller handle like a URDF's joints
ONE_DOF = ("fixed", "prismatic", "revolute", "screw")


class LearnerNode:
    """Learns models of the objects whose links are observed on ``…/observations`` but
    that the served model does not have (or only ``objects``).

    Every ``interval`` s of sim time (and when its observations stop, e.g. it left the
    camera's view) an object whose parts were seen together at least
    ``min_observations`` times is estimated
    (:func:`kineverse.estimation.estimate_articulation` with ``families``, default
    :data:`ONE_DOF`, on the observations around the motion; the root is the part that
    moved least in the world). The model is accepted when a part has moved and every
    part has rested for ``rest`` s, and a joint moved by ``min_motion`` m (prismatic) or
    ``min_rotation`` rad (revolute, screw); it is uploaded through the operations client
    under the object's own path (links named as observed), its root fixed where it was
    seen. A learned joint's zero is where its part rested when first seen, positive
    towards where it moved (closed at q = 0, as the tidy-up behaviour assumes); its
    limits are the observed range. ``shapes``: a URDF whose links' shapes (not its
    joints) the learned links get, as a perception system segmenting the parts would
    give them; without it the links have no geometry. Events (``learned``,
    ``rejected``) go to ``…/learn/status``, :attr:`events` and ``report``.
    """

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        objects: Sequence[str] | None = None,
        shapes: str | None = None,
        min_observations: int = 30,
        min_motion: float = 0.05,
        min_rotation: float = 0.15,
        rest: float = 1.0,
        interval: float = 1.0,
        families: Sequence[str] | None = None,
        timeout: float = 10.0,
        report: Callable[[dict[str, Any]], Any] | None = None,
    ) -> None:
        self.keys = SimKeys(world)
        self.objects = None if objects is None else {str(Path(o)) for o in objects}
        self.shapes = part_shapes(shapes) if shapes else {}
        self.settings = LearnedModel(
            min_observations=min_observations, min_motion=min_motion,
            min_rotation=min_rotation, rest=rest,
            families=tuple(families or ONE_DOF),
        )  # fmt: skip
        self.interval = float(interval)
        self.report = report
        self.events: list[dict[str, Any]] = []
        self.learned: dict[str, Any] = {}
        #: why an object's model is not accepted yet, by object
        self.waiting: dict[str, str] = {}
        self._rows: dict[str, list[tuple[float, dict[str, np.ndarray], float]]] = {}
        self._last_try: dict[str, float] = {}
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self.mirror = OperationsClient(session, world, timeout=max(timeout, 10.0))
        self._status = session.declare_publisher(f"{self.keys.root}/learn/status")
        self._observations = session.declare_subscriber(
            self.keys.observations, self._on_observation
        )
        self._thread = threading.Thread(target=self._loop, daemon=True, name="learner")
        self._thread.start()

    # -- observations ----------------------------------------------------------------------
    def _unknown(self, link: str) -> str | None:
        """The object of an observed link the model has no model of (None if known)."""
        head, sep, _ = link.partition("/links/")
        if not sep or head in self.learned or (self.objects and head not in self.objects):
            return None
        return None if self.mirror.model.has(head) else head

    def _on_observation(self, sample: Any) -> None:
        try:
            stamp, poses, sigma = read_observation(sample.payload.to_bytes())
        except KineverseError:
            return
        mine: dict[str, dict[str, np.ndarray]] = {}
        for link, T in poses.items():
            obj = self._unknown(link)
            if obj is not None:
                mine.setdefault(obj, {})[link.rsplit("/", 1)[-1]] = T
        if not mine:
            return
        with self._lock:
            for obj, parts in mine.items():
                noise = max([sigma.get(f"{obj}/links/{p}", 0.0) for p in parts], default=0.0)
                rows = self._rows.setdefault(obj, [])
                rows.append((stamp, parts, noise))
                if len(rows) > _MAX_ROWS:  # thin the older half, keep the recent quarter
                    keep = _MAX_ROWS // 4
                    rows[:-keep] = rows[:-keep][::2]
        self._wake.set()

    # -- learning --------------------------------------------------------------------------
    def _loop(self) -> None:
        while not self._stop.is_set():
            woken = self._wake.wait(0.2)
            self._wake.clear()
            with self._lock:  # due: new rows, and an interval passed or the rows stopped
                due = [
                    (obj, list(rows))
                    for obj, rows in self._rows.items()
                    if rows
                    and rows[-1][0] > (last := self._last_try.get(obj, -np.inf))
                    and (rows[-1][0] - last >= self.interval or not woken)
                ]
            for obj, rows in due:
                self._last_try[obj] = rows[-1][0]
                try:
                    self.attempt(obj, rows)
                except KineverseError as exc:
                    warnings.warn(f"learner: {obj}: {exc}", RuntimeWarning, stacklevel=1)

    def attempt(self, obj: str, rows: list[tuple[float, dict[str, np.ndarray], float]]) -> bool:
        """Estimate ``obj`` from its observation ``rows`` (stamp, part poses, σ); upload
        and return True if the model is accepted."""
        try:
            found = self.settings.estimate(rows)
        except EstimationError as exc:
            self.waiting[obj] = str(exc)
            return False
        if found is None or found.waiting:
            self.waiting[obj] = "too few observations" if found is None else found.waiting
            return False
        changes = learned_changes(found, obj, self.shapes)
        try:
            version = self.mirror.submit(changes)
        except KineverseError as exc:
            self._event({"event": "rejected", "object": obj, "reason": str(exc)})
            return False
        with self._lock:
            self.learned[obj] = found
            self._rows.pop(obj, None)
        self._event({
            "event": "learned", "object": obj, "stamp": rows[-1][0], "version": version,
            "observations": found.observations, "root": found.articulation.root,
            "edges": found.summary(),
        })  # fmt: skip
        return True

    def _event(self, event: dict[str, Any]) -> None:
        self.events.append(event)
        if self.report is not None:
            self.report(event)
        self._status.put(json.dumps({"v": PROTOCOL_VERSION, **event}))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10.0)
        for thing in (self._observations, self._status):
            thing.undeclare()
        self.mirror.close()
