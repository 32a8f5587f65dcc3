"""Ground truth for the estimation evaluation: observed parts, their clean poses over a
trajectory, and what each pair of parts truly is (family, axis, point on the axis, pitch,
joint values) — from URDF models (the kitchen, two arms) moved joint by joint, and from
the gallery's mechanisms in closed form."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from itertools import combinations
from typing import Any

import numpy as np

from .. import assets
from .. import math as km
from ..errors import KineverseError
from ..kinematics import ForwardKinematics, PrismaticJoint, ScrewJoint, load_urdf
from ..model import Model
from ._estimation_truth import Relation, Scene, strokes

__all__ = ["ARMS", "arm", "kitchen_subtrees", "kitchen_whole"]

#: the arms' observed links and the home configuration they move from, joint by joint
ARMS = {
    "panda": ([f"panda_link{k}" for k in range(8)], (0, -0.3, 0, -2.0, 0, 1.8, 0)),
    "ur5": (
        ["base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link",
         "wrist_2_link", "wrist_3_link"],
        (0, -1.2, 1.2, -1.0, 0, 0),
    ),
}  # fmt: skip
ARM_STROKE = 0.8  # rad each arm joint turns from home and back


def _urdf_scene(
    name: str, group: str, model: Model, root: Any, links: Sequence[str],
    moves: Sequence[tuple[km.Symbol, float, float]], home: dict[km.Symbol, float], steps: int,
) -> Scene:  # fmt: skip
    """Parts ``links`` of a URDF object while each DoF of ``moves`` goes from its home
    value to the other end and back (the others at ``home``)."""
    fk = ForwardKinematics(model, root, links=links, backend="casadi")
    rows, q = [], []
    for sym, lo, hi in moves:
        for v in strokes(steps, lo, hi):
            rows.append(fk.vector({**home, sym: v}))
            q.append((sym, v))
    poses = fk.batch(np.array(rows))
    obj = model[root]
    syms = {n: km.free_symbols(p) if km.is_symbolic(p) else frozenset()
            for n, p in ((n, obj.links[n].pose) for n in links)}  # fmt: skip
    joints = {s: j for j in obj.joints.values() for s in j.dofs()}
    home_q = fk.vector(home)
    every = ForwardKinematics(model, root, backend="casadi")
    at_home = dict(zip(every.links, every(every.vector(home)), strict=True))
    truth: dict[frozenset[str], Relation] = {}
    for i, j in combinations(range(len(links)), 2):
        a, b = links[i], links[j]
        between = syms[a] ^ syms[b]  # a tree: the DoF on the path between the two links
        key = frozenset((a, b))
        if not between:
            truth[key] = Relation(a, b, "fixed")
            continue
        if len(between) > 1:
            truth[key] = Relation(a, b, "multi")
            continue
        (sym,) = between
        if sym in syms[a]:  # a is the moving side: the parent side is b
            a, b = b, a
        rel = _joint_relation(at_home, a, b, joints[sym], sym, q, home_q, fk)
        # scored: the joint's own parent and child; the root and the child where the
        # parent is not observed
        parent = str(joints[sym].parent).rsplit("/", 1)[-1]
        own = a == parent or (parent not in links and a == links[0])
        truth[key] = replace(rel, evaluated=own and b == str(joints[sym].child).rsplit("/", 1)[-1])
    return Scene(name, group, dict(zip(links, np.swapaxes(poses, 0, 1), strict=True)),
                 links[0], truth)  # fmt: skip


def _joint_relation(
    at_home: dict[str, np.ndarray], a: str, b: str, joint: Any, sym: km.Symbol,
    q: list[tuple[km.Symbol, float]], home_q: np.ndarray, fk: ForwardKinematics,
) -> Relation:  # fmt: skip
    """The relation of a (parent side) and b through ``joint``: its axis through the
    child link's origin (URDF: the joint frame), in a's and b's frames at home."""
    child = str(joint.child).rsplit("/", 1)[-1]
    Ta, Tb, Tc = at_home[a], at_home[b], at_home[child]
    axis_c = np.asarray(joint.axis, dtype=float)
    axis_c = axis_c / np.linalg.norm(axis_c)
    world_axis, world_point = Tc[:3, :3] @ axis_c, Tc[:3, 3]

    def local(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return T[:3, :3].T @ world_axis, T[:3, :3].T @ (world_point - T[:3, 3])

    family = "prismatic" if isinstance(joint, PrismaticJoint) else "revolute"
    pitch = 0.0
    if isinstance(joint, ScrewJoint):
        family, pitch = "screw", float(joint.pitch)
    values = np.array([v if s is sym else home_q[fk.symbols.index(sym)] for s, v in q])
    (axis_a, point_a), (axis_b, point_b) = local(Ta), local(Tb)
    if family == "prismatic":  # no point: any line along the axis is the same joint
        return Relation(a, b, family, axis_a, None, axis_b, None, pitch, values)
    return Relation(a, b, family, axis_a, point_a, axis_b, point_b, pitch, values)


def kitchen_subtrees(steps: int = 20) -> list[Scene]:
    """The kitchen's 23 joints as its articulated sub-trees: one scene per body that
    joints hang from (the body and the parts its joints move), each joint opened over its
    range and closed once, one after the other."""
    model = Model()
    root = load_urdf(model, assets.urdf("iai_kitchen"))
    bodies: dict[str, list[Any]] = {}
    for j in model[root].joints.values():
        if j.dofs():
            bodies.setdefault(str(j.parent).rsplit("/", 1)[-1], []).append(j)
    scenes = []
    for body, joints in bodies.items():
        links = [body, *(str(j.child).rsplit("/", 1)[-1] for j in joints)]
        moves = [(j.dofs()[0], j.limits.lower, j.limits.upper) for j in joints]
        scenes.append(_urdf_scene(body, "kitchen", model, root, links, moves, {}, steps))
    found = sum(len(s.joints) for s in scenes)
    if found != 23:  # pragma: no cover - the shipped kitchen has 23
        raise KineverseError(f"the kitchen's sub-trees hold {found} joints, not 23")
    return scenes


def kitchen_whole(steps: int = 20) -> Scene:
    """The whole kitchen as one scene: its root link and the 23 parts its joints move
    (276 pairs), every joint opened and closed once, one after the other."""
    model = Model()
    root = load_urdf(model, assets.urdf("iai_kitchen"))
    obj = model[root]
    joints = [j for j in obj.joints.values() if j.dofs()]
    links = [obj.root, *(str(j.child).rsplit("/", 1)[-1] for j in joints)]
    moves = [(j.dofs()[0], j.limits.lower, j.limits.upper) for j in joints]
    return _urdf_scene("kitchen", "kitchen", model, root, links, moves, {}, steps)


def arm(name: str, steps: int = 20) -> Scene:
    """An example-robot-data arm's links while each joint turns from home by
    :data:`ARM_STROKE` and back."""
    import warnings

    model = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        root = load_urdf(model, assets.urdf(name))
    links, home_values = ARMS[name]
    obj = model[root]
    arm_joints = [j for j in obj.joints.values()
                  if j.dofs() and str(j.child).rsplit("/", 1)[-1] in links]  # fmt: skip
    home = {j.dofs()[0]: v for j, v in zip(arm_joints, home_values, strict=True)}
    moves = [(s, v, v + ARM_STROKE) for s, v in home.items()]
    return _urdf_scene(name, "arms", model, root, links, moves, home, steps)
