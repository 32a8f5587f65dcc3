"""ROS names of a model's frames and joints, and the URDF for ``/robot_description``.

Frame ids follow the URDF: link ``<object>/links/<name>`` is frame ``<prefix><name>``
(other frames, e.g. a ``world`` frame, keep their path); joint DoF are named by the URDF
joint name ``<prefix><joint>`` (multi-DoF joints: ``<prefix><joint>/<coordinate>``). A link
name used by two objects is qualified as ``<object>/<name>`` (with a warning), since one
TF frame id can only have one parent.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import replace

from ... import math as km
from ...errors import KineverseError
from ...kinematics import ArticulatedObject, Frame, Joint, to_urdf, urdf_type
from ...model import Create, Model, Path, escape_part, find_instances, unescape_part

__all__ = ["Naming", "robot_description"]


def _objects(model: Model, root: Path) -> dict[Path, ArticulatedObject]:
    if not model.has(root) and root:
        return {}
    value = model.get(root)
    if isinstance(value, ArticulatedObject):
        return {root: value}
    return dict(find_instances(value, root, ArticulatedObject))


class Naming:
    """Frame ids and joint names of the frames and DoF at or below ``root``."""

    def __init__(self, model: Model, root: Path, frames: Mapping[Path, Frame], prefix: str):
        self.prefix = prefix
        self.objects = _objects(model, root)
        link_of: dict[Path, tuple[Path, str]] = {}
        for obj_path, obj in self.objects.items():
            for key in obj.links:
                link_of[obj_path / "links" / key] = (obj_path, unescape_part(key))
        counts: dict[str, int] = {}
        for _, name in link_of.values():
            counts[name] = counts.get(name, 0) + 1
        self.frame_ids: dict[Path, str] = {}
        paths = set(frames) | {f.parent for f in frames.values() if f.parent is not None}
        for path in sorted(paths, key=str):
            if path in link_of:
                obj_path, name = link_of[path]
                if counts[name] > 1:
                    warnings.warn(
                        f"link name {name!r} is used by several objects: publishing it as "
                        f"{obj_path}/{name} (use --root and --prefix to name them yourself)",
                        RuntimeWarning,
                        stacklevel=2,
                    )
                    name = f"{obj_path}/{name}"
                self.frame_ids[path] = prefix + name
            else:
                self.frame_ids[path] = str(path)
        #: ROS joint name → DoF symbol, and back.
        self.symbols: dict[str, km.Symbol] = {}
        for obj in self.objects.values():
            for key, joint in obj.joints.items():
                if not isinstance(joint, Joint):
                    continue
                dofs = joint.dofs()
                base = prefix + unescape_part(key)
                for s in dofs:
                    suffix = "" if len(dofs) == 1 else "/" + s.dof.rsplit("/", 1)[-1]
                    self.symbols[base + suffix] = s
        self.names = {s: n for n, s in self.symbols.items()}

    def frame_id(self, path: Path) -> str:
        return self.frame_ids.get(path, str(path))

    def symbol(self, name: str) -> km.Symbol | None:
        """The DoF of a ROS joint name (with or without the prefix), or of a symbol name."""
        found = self.symbols.get(name)
        if found is None:
            found = self.symbols.get(self.prefix + name)
        if found is None and "__" in name:
            try:
                found = km.symbol_from_name(name)
            except KineverseError:
                return None
        return found


def _urdf_object(model: Model, path: Path, obj: ArticulatedObject) -> tuple[str, list[Joint]]:
    """URDF of ``obj`` without the joints URDF cannot express (base joints to frames
    outside the object, screw, ball): those are returned for floating stand-ins."""
    inside = path / "links"
    kept, left = {}, []
    for key, joint in obj.joints.items():
        ok = (
            isinstance(joint, Joint)
            and urdf_type(joint) is not None
            and all(
                inside.is_prefix_of(p) and len(p) == len(inside) + 1
                for p in (joint.parent, joint.child)
            )
            and not km.is_symbolic(joint.origin)
        )
        if ok:
            kept[key] = joint
        elif isinstance(joint, Joint):
            left.append(joint)
    scratch = Model()
    scratch.append(f"create {path}", Create(path, replace(obj, joints=kept)))
    return to_urdf(scratch, path), left


def robot_description(model: Model, root: Path, naming: Naming, name: str = "kineverse") -> str:
    """One URDF for the objects at or below ``root``, links and joints renamed to their
    ROS names; joints URDF cannot express become ``floating`` joints (their motion comes
    through ``/tf``), and several objects hang from their common parent frames."""
    if not naming.objects:
        raise KineverseError(f"no articulated object at or below {str(root) or 'the root'}")
    robot = ET.Element("robot", name=name)
    links: set[str] = set()
    for path, obj in naming.objects.items():
        text, left = _urdf_object(model, path, obj)
        element = ET.fromstring(text)
        if len(naming.objects) == 1:
            robot.set("name", element.get("name", name))
        for child in element:
            _rename(child, path, naming)
            if child.tag == "link":
                links.add(child.get("name", ""))
            robot.append(child)
        for joint in left:
            parent, child_id = naming.frame_id(joint.parent), naming.frame_id(joint.child)
            if parent not in links:
                links.add(parent)
                ET.SubElement(robot, "link", name=parent)
            j = ET.SubElement(
                robot,
                "joint",
                name=naming.prefix + unescape_part(Path(joint.name).name),
                type="floating",
            )
            ET.SubElement(j, "parent", link=parent)
            ET.SubElement(j, "child", link=child_id)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _rename(element: ET.Element, obj_path: Path, naming: Naming) -> None:
    def link(name: str) -> str:
        return naming.frame_id(obj_path / "links" / escape_part(name))

    if element.tag == "link":
        element.set("name", link(element.get("name", "")))
    elif element.tag == "joint":
        element.set("name", naming.prefix + element.get("name", ""))
        for tag in ("parent", "child"):
            sub = element.find(tag)
            if sub is not None:
                sub.set("link", link(sub.get("link", "")))
        mimic = element.find("mimic")
        if mimic is not None:
            mimic.set("joint", naming.prefix + mimic.get("joint", ""))
