"""What the estimation evaluation compares against: the true relation of each pair of
observed parts, and a scene (clean poses over a trajectory plus the truth)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["BASELINE_KINDS", "JOINTS", "Relation", "Scene", "strokes"]

#: the families of a single joint between two parts
JOINTS = ("fixed", "prismatic", "revolute", "screw", "spherical")
#: the joints the Sturm-style baseline's families explain
BASELINE_KINDS = ("fixed", "prismatic", "revolute")


def strokes(n: int, lo: float, hi: float) -> np.ndarray:
    """n joint values going from ``lo`` to ``hi`` and back (opened and closed once)."""
    half = np.linspace(lo, hi, n // 2)
    return np.concatenate([half, half[::-1]])


@dataclass(frozen=True, eq=False)
class Relation:
    """What parts ``a`` and ``b`` truly are to each other: ``family`` (fixed, prismatic,
    revolute, screw, spherical; ``path`` for a 1-DoF motion none of them is, e.g. across a
    closed chain; ``multi`` for more than one DoF through several joints), the axis and a
    point on it (spherical: the centre) in a's frame (``axis_a``, ``point_a``) and in b's
    (``axis_b``, ``point_b``), ``pitch`` [m/rad] and the joint ``values`` over time;
    ``evaluated``: one of the scene's joints, scored (a joint's own parent and child, or a
    featured relation of a mechanism); ``planar``: the motion stays in a plane (a planar
    mechanism's path, which the planar family describes too, with two DoF to spare)."""

    a: str
    b: str
    family: str
    axis_a: np.ndarray | None = None
    point_a: np.ndarray | None = None
    axis_b: np.ndarray | None = None
    point_b: np.ndarray | None = None
    pitch: float = 0.0
    values: np.ndarray | None = None
    evaluated: bool = False
    planar: bool = False

    @property
    def joint(self) -> bool:
        """Whether a joint of a candidate family connects the two parts."""
        return self.family in JOINTS

    def describes(self, family: str | None) -> bool:
        """Whether an estimate of ``family`` (None: not identifiable) is right: a joint's own
        family; for a path the path family (or planar for a planar motion)."""
        if self.joint:
            return family == self.family
        return self.family == "path" and (family == "path" or (self.planar and family == "planar"))


@dataclass(frozen=True, eq=False)
class Scene:
    """Clean ``poses`` (part → (n, 4, 4)) of one scene, its ``root`` part and every
    pair's :class:`Relation` in ``truth`` (keyed by frozenset of the two parts)."""

    name: str
    group: str
    poses: dict[str, np.ndarray]
    root: str
    truth: dict[frozenset[str], Relation] = field(default_factory=dict)

    @property
    def joints(self) -> list[Relation]:
        """The scored relations, one per joint of the scene."""
        return [r for r in self.truth.values() if r.evaluated]
