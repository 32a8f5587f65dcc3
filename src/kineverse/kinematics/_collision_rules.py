"""Collision rules as model data: the pairs of an object's links that are never checked.

The rules of the object at path ``P`` live beside it at ``P.collision_rules`` (e.g.
``pr2.collision_rules``) and are written by :class:`SetCollisionRules`, so they
travel through the history, saves and the network like every other value. They are plain
data (no coal needed); ``kineverse.geometry.collision_rules`` generates them and the
collision scene honours them.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import GeometryError
from ..model import DEFAULT_REGISTRY, Input, Operation, Path, PathLike, operation_type
from ._types import ArticulatedObject

__all__ = [
    "COLLISION_RULES_SUFFIX",
    "RULE_REASONS",
    "CollisionRules",
    "SetCollisionRules",
    "collision_rules_path",
]

#: Why a pair is disabled (the MoveIt setup assistant's reasons, plus ``rigid``/``user``).
RULE_REASONS = ("adjacent", "rigid", "default", "always", "never", "user")

COLLISION_RULES_SUFFIX = ".collision_rules"


def collision_rules_path(obj: PathLike) -> Path:
    """Where the rules of the object at ``obj`` are stored: beside it, ``<obj>.collision_rules``
    (its parent exists wherever the object does)."""
    path = Path(obj)
    if not path:
        raise GeometryError("collision rules need the path of an articulated object, not the root")
    return Path((*path[:-1], path[-1] + COLLISION_RULES_SUFFIX))


@dataclass(frozen=True)
class CollisionRules:
    """Pairs of one object's links never checked against each other.

    ``disabled`` holds ``(link_a, link_b, reason)`` with ``link_a < link_b`` (link names as
    in ``ArticulatedObject.links``) and ``reason`` one of :data:`RULE_REASONS`.
    ``environment`` overrides the scene's guess whether the object is a static
    environment, whose bodies are not checked against each other (``None``: the guess —
    an object none of whose links has a mass; ``True``/``False``: it is / is not).
    """

    disabled: tuple[tuple[str, str, str], ...] = ()
    environment: bool | None = None

    def __post_init__(self) -> None:
        rows = []
        for row in self.disabled:
            if not (isinstance(row, (tuple, list)) and len(row) == 3):
                raise GeometryError(f"collision rule {row!r}: expected (link_a, link_b, reason)")
            a, b, reason = row
            if not (isinstance(a, str) and isinstance(b, str) and a and b):
                raise GeometryError(f"collision rule {row!r}: links must be non-empty names")
            if reason not in RULE_REASONS:
                raise GeometryError(
                    f"collision rule {row!r}: unknown reason {reason!r}; one of {RULE_REASONS}"
                )
            rows.append((min(a, b), max(a, b), reason))
        object.__setattr__(self, "disabled", tuple(sorted(set(rows))))

    @classmethod
    def of(
        cls, pairs: Iterable[tuple[str, str]], reason: str = "user", **kwargs: Any
    ) -> CollisionRules:
        """Rules disabling ``pairs`` of link names for one ``reason``."""
        return cls(tuple((a, b, reason) for a, b in pairs), **kwargs)

    def pairs(self) -> frozenset[frozenset[str]]:
        """The disabled pairs as sets of two link names."""
        return frozenset(frozenset((a, b)) for a, b, _ in self.disabled)

    def counts(self) -> Mapping[str, int]:
        """How many pairs each reason disabled."""
        out = dict.fromkeys(RULE_REASONS, 0)
        for *_, reason in self.disabled:
            out[reason] += 1
        return out

    def merged(self, other: CollisionRules) -> CollisionRules:
        """These rules and ``other``'s (``other``'s ``environment`` wins if set)."""
        checks = other.environment if other.environment is not None else self.environment
        return CollisionRules(self.disabled + other.disabled, checks)


DEFAULT_REGISTRY.add_type(CollisionRules)


@operation_type
@dataclass(frozen=True)
class SetCollisionRules(Operation):
    """Store ``rules`` for the articulated object at ``object`` (at
    :func:`collision_rules_path`). Every link a rule names must exist: otherwise a
    ``GeometryError`` naming the link (the change is rejected, the model unchanged)."""

    object: Input
    rules: CollisionRules

    def writes(self) -> tuple[Path, ...]:
        return (collision_rules_path(self.object),)

    def run(self, inputs: Mapping[Path, Any]) -> dict[Path, Any]:
        obj = inputs[Path(self.object)]
        if not isinstance(obj, ArticulatedObject):
            raise GeometryError(
                f"collision rules for {self.object}: not an articulated object "
                f"({type(obj).__name__})"
            )
        if not isinstance(self.rules, CollisionRules):
            raise GeometryError(f"collision rules for {self.object}: {self.rules!r} is no rules")
        for a, b, _ in self.rules.disabled:
            for link in (a, b):
                if link not in obj.links:
                    raise GeometryError(
                        f"collision rule ({a}, {b}) of {self.object}: {self.object} has no "
                        f"link {link!r}"
                    )
        return {collision_rules_path(self.object): self.rules}
