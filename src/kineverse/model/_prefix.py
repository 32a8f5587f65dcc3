"""A saved model under a prefix: every path, DoF symbol and tag renamed consistently.

Two copies of one saved robot can then live in one world: ``prefix_document(doc,
"robot2", keep=["world"])`` puts ``fetch/joints/x`` at ``robot2/fetch/joints/x`` and makes
its position variable ``Position("robot2/fetch/joints/x")`` in every expression (FK,
constraints, the keys of augmented gradients), while the shared ``world`` frame stays.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from types import MappingProxyType
from typing import Any

from ..errors import HistoryError, PathError
from ._model import Model
from ._path import Path, PathLike
from ._registry import DEFAULT_REGISTRY, Registry

__all__ = ["PATH_METADATA", "prefix_document"]

_KEY = "kineverse.path"

#: Dataclass field metadata marking a ``str`` field (or a tuple of ``str``) that holds
#: model paths or DoF names, e.g. ``name: str = field(metadata=PATH_METADATA)`` (as
#: ``Joint.name``): :func:`prefix_document` renames those strings like ``Path`` values.
PATH_METADATA: Mapping[str, Any] = MappingProxyType({_KEY: True})


class _Renamer:
    def __init__(self, prefix: Path, keep: tuple[tuple[str, ...], ...], registry: Registry) -> None:
        self.prefix, self.keep, self.registry = prefix, keep, registry

    def kept(self, parts: tuple[str, ...]) -> bool:
        return any(parts[: len(k)] == k for k in self.keep)

    def parts(self, parts: tuple[str, ...]) -> tuple[str, ...]:
        return parts if self.kept(parts) else (*self.prefix, *parts)

    def path(self, text: str) -> str:
        return "/".join(self.parts(tuple(text.split("/")) if text else ()))

    def symbol(self, name: str) -> str:
        dof, sep, order = name.rpartition("__")
        return f"{self.path(dof)}{sep}{order}" if sep else name

    def value(self, v: Any) -> Any:
        """A value of the ``kineverse.model`` encoding with its paths and symbols renamed."""
        if isinstance(v, list):
            return [self.value(x) for x in v]
        if not isinstance(v, dict):
            return v
        if "$path" in v:
            return {"$path": self.path(v["$path"])}
        if "$symbol" in v:
            return {"$symbol": self.symbol(v["$symbol"])}
        if "$type" in v:
            cls = self.registry.get_type(v["$type"])
            return {"$type": v["$type"], "fields": self.fields(cls, v["fields"])}
        if "$tuple" in v:
            return {"$tuple": self.value(v["$tuple"])}
        if "$dict" in v:
            return {"$dict": [[self.value(k), self.value(x)] for k, x in v["$dict"]]}
        if any(k.startswith("$") for k in v):
            return v  # $expr (renamed in the table), $float, $array
        return {k: self.value(x) for k, x in v.items()}

    def fields(self, cls: type, fields: Mapping[str, Any]) -> dict[str, Any]:
        marked = {
            f.name
            for f in (dataclasses.fields(cls) if dataclasses.is_dataclass(cls) else ())
            if f.metadata.get(_KEY)
        }
        return {k: self.strings(x) if k in marked else self.value(x) for k, x in fields.items()}

    def strings(self, v: Any) -> Any:
        """A path field's value: a string, or strings in a list or ``$tuple``."""
        if isinstance(v, str):
            return self.path(v)
        if isinstance(v, list):
            return [self.strings(x) for x in v]
        if isinstance(v, dict) and set(v) == {"$tuple"}:
            return {"$tuple": self.strings(v["$tuple"])}
        return self.value(v)

    def exprs(self, table: Any) -> Any:
        """The expression table with its symbol nodes and gradient entry keys renamed."""
        if not isinstance(table, dict):
            return table
        nodes = [["sym", self.symbol(n[1])] if n[:1] == ["sym"] else n for n in table["nodes"]]
        customs = [
            {**c, "entries": [[self.symbol(name), i] for name, i in c["entries"]]}
            for c in table.get("customs", [])
        ]
        return {**table, "nodes": nodes, "customs": customs}


def _tag(tag: str, renamer: _Renamer, known: set[tuple[str, ...]]) -> str:
    """Words of the tag that are renamed paths (or ancestors of them) are renamed; a tag
    without one gets ``"<prefix>: "`` in front, so that it stays unique."""
    words = tag.split(" ")
    out = []
    for word in words:
        parts = tuple(word.split("/"))
        renamed = parts in known and not renamer.kept(parts)
        out.append("/".join(renamer.parts(parts)) if renamed else word)
    return " ".join(out) if out != words else f"{renamer.prefix}: {tag}"


def prefix_document(
    doc: Mapping[str, Any],
    prefix: PathLike,
    *,
    keep: Iterable[PathLike] = (),
    registry: Registry = DEFAULT_REGISTRY,
) -> dict[str, Any]:
    """A ``kineverse.model`` document like ``doc`` with everything moved under ``prefix``.

    - A path ``p`` becomes ``prefix/p`` unless it lies at or below a ``keep`` path (the
      shared ``world`` frame a robot is attached to, say).
    - A symbol of DoF ``d`` becomes the symbol of the same order of DoF ``prefix/d`` by
      the same rule (DoF names are paths), in operation parameters and in every
      expression, including the keys of augmented gradients (a differential drive's wheel
      velocities), so the copy's variables are its own.
    - Strings of fields declared with :data:`PATH_METADATA` (``Joint.name``, ``Mimic.joint``,
      ``DiffDriveJoint.wheel_joints``) are renamed as paths.
    - An operation that only reads and writes kept paths keeps its tag (loading it where
      the identical operation exists reuses that one). In the other tags, the words that
      are renamed paths or their ancestors are renamed (``connect world fetch/links/base``
      → ``connect world robot2/fetch/links/base``); a tag without such a word gets
      ``"robot2: "`` in front.

    The document starts by creating ``prefix`` (and its ancestors) as empty groups,
    tagged ``create <group>``. ``Model.load(prefix_document(model.save(), "robot2",
    keep=["world"]))`` is the model's copy under ``robot2``.

    Raises:
        PathError: an empty or invalid ``prefix``, a prefix that lies under a kept path.
        SerializationError, HistoryError: ``doc`` does not load (as for ``Model.load``).
        HistoryError: an operation writes a kept path but also writes or reads a renamed
            one (naming the tag and both paths): keep both or neither.
    """
    root = Path(prefix)
    kept = tuple(Path(k) for k in keep)
    if not root:
        raise PathError("the prefix must be a non-empty path, e.g. 'robot2'", path=prefix)
    renamer = _Renamer(root, tuple(tuple(k) for k in kept), registry)
    if renamer.kept(tuple(root)):
        raise PathError(f"the prefix {root} lies under a kept path; choose another", path=root)
    model = Model.load(doc, registry=registry)  # validates before anything is renamed
    known: set[tuple[str, ...]] = set()
    kept_ops: set[str] = set()
    for tag, op in model.operations:
        writes, reads = op.writes(), op.reads()
        for p in (*writes, *reads):
            known.update(tuple(p[:i]) for i in range(1, len(p) + 1))
        held = [p for p in writes if renamer.kept(tuple(p))]
        moved = [p for p in (*writes, *reads) if not renamer.kept(tuple(p))]
        if held and moved:
            raise HistoryError(
                f"operation {tag!r} writes the kept path {held[0]} but also uses "
                f"{moved[0]}, which moves under {root}: keep both or neither",
                tag=tag,
                path=moved[0],
            )
        if not moved:
            kept_ops.add(tag)
    ops = []
    for item in doc["operations"]:
        params = renamer.fields(registry.get_operation(item["type"]), item["params"])
        tag = item["tag"] if item["tag"] in kept_ops else _tag(item["tag"], renamer, known)
        ops.append({**item, "tag": tag, "params": params})
    groups = [
        {
            "tag": f"create {group}",
            "type": "Create",
            "params": {"path": {"$path": str(group)}, "value": {}},
        }
        for group in list(root.prefixes())[1:]
    ]
    return {**doc, "operations": groups + ops, "exprs": renamer.exprs(doc.get("exprs"))}
