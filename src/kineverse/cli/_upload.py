"""``kineverse upload``: a URDF into a running server, optionally on a base joint."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from typing import Any

from ..errors import KineverseError
from ._network import _Client, _connection
from ._urdf import _packages, add_package_option, cli_message, load_urdf_file, xacro_args


def _say(message: str) -> None:
    print(f"kineverse: {message}", file=sys.stderr, flush=True)


def _base_joint(args: argparse.Namespace, scratch: Any, prefix: Any) -> Any:
    from ..kinematics import DiffDriveJoint, FixedJoint, OmniBaseJoint, find_wheels
    from ..model import Path

    root = prefix / "links" / scratch.get(prefix).root
    name, parent = str(prefix / "joints" / args.base_name), Path(args.parent)
    if args.base == "fixed":
        return FixedJoint(name, parent, root)
    if args.base == "omni":
        return OmniBaseJoint(
            name, parent, root, linear_speed=args.linear_speed, angular_speed=args.angular_speed
        )
    radius, separation, wheel_joints, speed = args.wheel_radius, args.wheel_separation, None, None
    if args.wheel_joints or radius is None or separation is None:
        given = tuple(args.wheel_joints.split(",")) if args.wheel_joints else None
        if given is not None and len(given) != 2:
            raise KineverseError(f"--wheel-joints expects LEFT,RIGHT, got {args.wheel_joints!r}")
        wheels = find_wheels(scratch, prefix, joints=given)
        radius = wheels.radius if radius is None else radius
        separation = wheels.separation if separation is None else separation
        wheel_joints = (str(wheels.left), str(wheels.right))
        limits = [scratch.get(j).limits.velocity for j in wheel_joints]
        speed = min(v for v in limits if v is not None) if any(limits) else None
        _say(
            f"diff drive: wheel radius {radius:.4f} m, separation {separation:.4f} m "
            f"({wheels.source}; --wheel-radius/--wheel-separation override)"
        )
    return DiffDriveJoint(
        name,
        parent,
        root,
        wheel_radius=radius,
        wheel_separation=separation,
        wheel_speed=speed,
        wheel_joints=wheel_joints,
    )


def _operations(args: argparse.Namespace, client: Any) -> tuple[list[Any], Any]:
    """The URDF's operations, with the root link connected to ``--parent`` by a base
    joint if ``--base`` is given (inserted right after the root link is created)."""
    from ..kinematics import Frame, insert_joint
    from ..model import Append, Create, Model, Path

    parent = Path(args.parent)
    has_parent = args.base != "none" and client.has(parent)
    if args.base != "none" and not has_parent and str(parent) != "world":
        raise KineverseError(
            f"--parent {parent}: the server has no such frame; frames there include: "
            f"{', '.join(_frames(client)) or 'none'} (or leave --parent at 'world', which "
            f"is created when missing)"
        )
    if has_parent:  # what the parent frame needs, so the new operations check against it
        scratch = Model.load(client.query(client.keys.history, {"paths": [str(parent)]})["model"])
    else:
        scratch = Model()
        if args.base != "none":
            scratch.append(f"create {parent}", Create(parent, Frame()))
    known = len(scratch.tags) if has_parent else 0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        prefix = load_urdf_file(
            scratch,
            args.file,
            prefix=args.prefix,
            packages=_packages(args.package),
            xacro_args=xacro_args(args.xacro_arg),
        )
    for w in caught:
        _say(f"warning: {cli_message(str(w.message))}")
    if client.has(prefix):
        raise KineverseError(
            f"the server already has {prefix}: upload under another name with --prefix"
        )
    if args.base != "none":
        joint = _base_joint(args, scratch, prefix)
        insert_joint(scratch, joint.name, joint, after=f"create {joint.child}")
    ops = scratch.operations[known:]  # the server has the parent's operations
    return [Append(tag, op) for tag, op in ops], prefix


def _frames(client: Any) -> list[str]:
    paths = client.paths("", depth=3)
    tops = [p for p in paths if "/" not in str(p)]
    links = [p for p in paths if str(p).count("/") == 2 and "/links/" in str(p)]
    return [str(p) for p in [*tops, *links][:12]]


def _check_base_options(args: argparse.Namespace) -> None:
    """Base options that the chosen --base would ignore are a mistake, not a no-op."""
    given = {
        "omni": [("--linear-speed", args.linear_speed), ("--angular-speed", args.angular_speed)],
        "diff-drive": [
            ("--wheel-radius", args.wheel_radius),
            ("--wheel-separation", args.wheel_separation),
            ("--wheel-joints", args.wheel_joints),
        ],
    }
    for base, options in given.items():
        unused = [flag for flag, value in options if value is not None and args.base != base]
        if unused:
            verb = "applies" if len(unused) == 1 else "apply"
            raise KineverseError(f"{', '.join(unused)} only {verb} with --base {base}")
    if args.base == "none" and args.parent != "world":
        raise KineverseError("--parent only applies with a --base joint (fixed, omni, diff-drive)")


def run_upload(args: argparse.Namespace) -> int:
    _check_base_options(args)
    with _Client(args) as client:
        changes, prefix = _operations(args, client)
        version = client.submit(changes)
    print(json.dumps({"operations": len(changes), "version": version, "prefix": str(prefix)}))
    return 0


def add_upload_command(commands: Any) -> None:
    up = commands.add_parser(
        "upload",
        help="load a URDF into a running server",
        description="Parse a URDF (or xacro) locally and submit its operations as one "
        "atomic batch; optionally connect its root link to a parent frame by a base joint. "
        "A diff drive's wheels, radius and separation are read from the URDF (wheel joints "
        "named *wheel* on the root link) unless given.",
    )
    up.add_argument("file", help="URDF or xacro file")
    up.add_argument("--prefix", default=None, help="model path of the object (default: its name)")
    up.add_argument(
        "--base",
        choices=("none", "fixed", "omni", "diff-drive"),
        default="none",
        help="base joint to the parent frame (default: %(default)s)",
    )
    up.add_argument(
        "--parent",
        default="world",
        help="an existing frame path for the base joint, e.g. fetch/links/base_link "
        "(default: %(default)s, created if missing)",
    )
    up.add_argument(
        "--base-name", default="base", help="the base joint's name (default: %(default)s)"
    )
    up.add_argument("--linear-speed", type=float, default=None, help="omni base v_max [m/s]")
    up.add_argument("--angular-speed", type=float, default=None, help="omni base ω_max [rad/s]")
    up.add_argument("--wheel-radius", type=float, default=None, help="diff drive r [m]")
    up.add_argument("--wheel-separation", type=float, default=None, help="diff drive L [m]")
    up.add_argument(
        "--wheel-joints", default=None, metavar="LEFT,RIGHT", help="the URDF's wheel joints"
    )
    add_package_option(up)
    _connection(up)
    up.set_defaults(run=run_upload)
