"""Small network tools: ``kineverse echo-frames``, ``set`` and ``export-urdf``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from ..errors import KineverseError
from ._network import _Client, _connection, _session


def _assignments(items: list[str]) -> dict[str, float]:
    values = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            if not sep or not name:
                raise ValueError
            values[name] = float(value)
        except ValueError:
            raise KineverseError(f"expected JOINT=VALUE, got {item!r}") from None
    return values


def run_set(args: argparse.Namespace) -> int:
    """Publish joint states for ``--duration`` s at ``--rate`` Hz (they are a stream: the
    frame publisher keeps the latest)."""
    from ..network import joint_state_message
    from ..network._protocol import Keys

    values = _assignments(args.values)
    session = _session(args)
    try:
        key, message = Keys(args.world).joint_states, joint_state_message(values)
        end = time.monotonic() + args.duration
        while True:
            session.put(key, message)
            if time.monotonic() >= end:
                break
            time.sleep(1.0 / args.rate)
    finally:
        session.close()
    print(f"kineverse: published {', '.join(args.values)} on {key}", file=sys.stderr)
    return 0


def run_echo_frames(args: argparse.Namespace) -> int:
    """Print one JSON line per received dynamic frames message: {frame: [x, y, z, qx, qy,
    qz, qw]} (static frames in the first line)."""
    from ..network import FrameListener, poses_from_matrices

    session = _session(args)
    listener = FrameListener(session, args.world, timeout=args.timeout)
    try:
        seen, end = -1, time.monotonic() + args.timeout
        printed = 0
        while printed < args.count:
            timed_out = time.monotonic() > end
            if listener.received not in (seen, 0) or (timed_out and listener.poses):
                seen = listener.received  # a dynamic message, or only static frames exist
                names = sorted(n for n in listener.poses if n.startswith(args.root))
                poses = poses_from_matrices(np.array([listener.poses[n] for n in names]))
                rows = (([round(float(v), 9) + 0.0 for v in p]) for p in poses)
                frames = dict(zip(names, rows, strict=True))
                print(json.dumps({"version": listener.version, "frames": frames}), flush=True)
                printed += 1
                end = time.monotonic() + args.timeout
                if timed_out:
                    break
            elif timed_out:
                raise KineverseError(
                    f"no frames on {listener.keys.frames} within {args.timeout} s; is "
                    f"'kineverse publish-frames' running?"
                )
            time.sleep(0.01)
    finally:
        listener.close()
        session.close()
    return 0


def run_export_urdf(args: argparse.Namespace) -> int:
    from ..kinematics import to_urdf
    from ..model import Model

    with _Client(args) as client:
        if not client.has(args.path):
            raise KineverseError(f"the server's model has nothing at {args.path!r}")
        doc = client.query(client.keys.history, {"paths": [args.path]})["model"]
    model = Model.load(doc)
    _drop_outside_joints(model, args.path)
    text = to_urdf(model, args.path)
    if args.out:
        try:
            FilePath(args.out).write_text(text)
        except OSError as exc:
            raise KineverseError(f"cannot write {args.out}: {exc.strerror or exc}") from None
        print(f"kineverse: wrote {args.out}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


def _drop_outside_joints(model: Any, root: str) -> None:
    """Leave out (and say so) the joints connecting the object to frames outside it — a
    base joint of ``kineverse upload --base`` or ``estimate --parent``: URDF has no
    parent frame outside the robot; the exported root is the object's own root link."""
    import dataclasses

    from ..kinematics import ArticulatedObject
    from ..model import Path, Set

    obj = model.get(root)
    if not isinstance(obj, ArticulatedObject):
        return  # to_urdf says what it is
    links = Path(root) / "links"
    inside = {
        name: joint
        for name, joint in obj.joints.items()
        if links.is_prefix_of(joint.parent) and links.is_prefix_of(joint.child)
    }
    for name, joint in obj.joints.items():
        if name not in inside:
            print(
                f"kineverse: left out joint {name!r} ({type(joint).__name__} from "
                f"{joint.parent} to {joint.child}): it connects {root} to a frame outside it",
                file=sys.stderr,
            )
    if len(inside) < len(obj.joints):
        model.append("export: inside joints", Set(root, dataclasses.replace(obj, joints=inside)))


def add_commands(commands: Any) -> None:
    echo = commands.add_parser(
        "echo-frames",
        help="print the published frame poses (like ros2 topic echo /tf)",
        description='Print published frames as JSON lines {"version": V, "frames": '
        "{frame: [x, y, z, qx, qy, qz, qw]}} (T_world_frame; V: the model version they were "
        "computed from), one line per message.",
    )
    echo.add_argument("--count", type=int, default=1, help="messages to print (default: 1)")
    echo.add_argument("--root", default="", help="only frames below this path")
    _connection(echo)
    echo.set_defaults(run=run_echo_frames)

    st = commands.add_parser(
        "set",
        help="publish joint states (JOINT=VALUE ...)",
        description="Publish joint positions on the frame publisher's joint-state stream; "
        "names are joint paths, DoF symbols or unambiguous joint names (e.g. "
        "torso_lift_joint=0.2 fetch/joints/base/x=1).",
    )
    st.add_argument("values", nargs="+", metavar="JOINT=VALUE")
    st.add_argument("--duration", type=float, default=1.0, help="seconds (default: 1)")
    st.add_argument("--rate", type=float, default=30.0, help="Hz (default: 30)")
    _connection(st)
    st.set_defaults(run=run_set)

    ex = commands.add_parser(
        "export-urdf",
        help="write an object of the server's model as URDF",
        description="Export the articulated object at PATH (e.g. fetch) as URDF text. A "
        "joint connecting it to a frame outside it (the base joint of 'upload --base') is "
        "left out, with a note: the URDF's root is the object's root link.",
    )
    ex.add_argument("path", help="the object's model path")
    ex.add_argument("--out", default=None, help="file to write (default: standard output)")
    _connection(ex)
    ex.set_defaults(run=run_export_urdf)
