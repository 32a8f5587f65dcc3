"""Which body pairs a scene skips: the default rules and the model's collision rules."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..kinematics import ArticulatedObject, CollisionRules, RigidBody, collision_rules_path
from ..model import Model, Path, find_instances

__all__ = ["RuleMask", "link_of", "rule_mask"]


def link_of(model: Model, bodies: Sequence[Path]) -> dict[Path, tuple[Path, str]]:
    """For each body that is a link of an articulated object: (object path, link name)."""
    out: dict[Path, tuple[Path, str]] = {}
    wanted = set(bodies)
    for obj_path, obj in find_instances(model.get(""), Path(""), ArticulatedObject):
        for name in obj.links:
            body = Path((*obj_path, "links", name))
            if body in wanted:
                out[body] = (obj_path, name)
    return out


def rules_of(model: Model, obj: Path) -> CollisionRules | None:
    """The stored rules of ``obj`` (None if there are none)."""
    found = model.get(collision_rules_path(obj)) if model.has(collision_rules_path(obj)) else None
    return found if isinstance(found, CollisionRules) else None


@dataclass(frozen=True)
class RuleMask:
    """``skip[i, j]``: the pair of bodies i, j is not checked by the rules; ``errors``
    name rules the scene could not apply (a link without collision geometry, unknown)."""

    skip: np.ndarray
    errors: dict[Path, str]


def rigid_pairs(T: np.ndarray) -> np.ndarray:
    """``T``: (samples, n, 4, 4) poses; True where T_i⁻¹T_j is the same in every sample."""
    R, t = T[..., :3, :3], T[..., :3, 3]
    rel_R = np.einsum("snki,smkj->snmij", R, R)  # R_iᵀ R_j
    rel_t = np.einsum("snki,snmk->snmi", R, t[:, None, :, :] - t[:, :, None, :])
    spread = np.abs(rel_R - rel_R[:1]).max(axis=(0, 3, 4)) + np.abs(rel_t - rel_t[:1]).max(
        axis=(0, 3)
    )
    return spread < 1e-9


def rule_mask(
    model: Model,
    paths: Sequence[Path],
    bodies: dict[Path, RigidBody],
    sample_poses: Callable[[], np.ndarray],
) -> RuleMask:
    """The pairs skipped by the default rules and the model's collision rules.

    Default rules: bodies of one object that no DoF moves relative to each other (their
    relative pose is the same at a few random configurations, ``sample_poses()`` gives
    (samples, n, 4, 4) world poses of ``paths``) are not checked against each other, nor
    are the bodies of a static environment (an object none of whose links has a mass,
    unless its rules set ``environment``).
    """
    n = len(paths)
    skip = np.zeros((n, n), dtype=bool)
    errors: dict[Path, str] = {}
    links = link_of(model, paths)
    by_object: dict[Path, list[int]] = {}
    for i, p in enumerate(paths):
        if p in links:
            by_object.setdefault(links[p][0], []).append(i)
    if not by_object:
        return RuleMask(skip, errors)
    rigid: np.ndarray | None = None
    for obj, idx in by_object.items():
        rules = rules_of(model, obj)
        environment = rules.environment if rules and rules.environment is not None else None
        if environment is None:
            obj_value = model.get(obj)
            environment = not any(
                link.inertial is not None and link.inertial.mass > 0
                for link in obj_value.links.values()
            )
        ix = np.array(idx)
        if environment:
            skip[np.ix_(ix, ix)] = True
        else:
            if rigid is None:
                rigid = rigid_pairs(sample_poses())
            skip[np.ix_(ix, ix)] |= rigid[np.ix_(ix, ix)]
        if rules is None:
            continue
        where = {links[paths[i]][1]: i for i in idx}
        named = {name for a, b, _ in rules.disabled for name in (a, b)}
        missing = sorted(named - set(model.get(obj).links))
        if missing:  # possible when the rules were written without SetCollisionRules
            errors[collision_rules_path(obj)] = (
                f"rules of {obj} name links it does not have: {', '.join(missing)} "
                "(those rules are ignored)"
            )
        for a, b, _ in rules.disabled:
            if a in where and b in where:
                skip[where[a], where[b]] = skip[where[b], where[a]] = True
    return RuleMask(skip, errors)
