"""``kineverse inspect`` and ``kineverse fk``: URDF tools of the command line."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections import Counter
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..kinematics import ArticulatedObject, ForwardKinematics, load_urdf, urdf_type
from ..model import Model, Path, unescape_part


def _packages(items: list[str]) -> dict[str, str]:
    """``--package NAME=DIR`` values as a map; DIR must be a directory."""
    out = {}
    for item in items:
        name, sep, directory = item.partition("=")
        if not sep or not name or not directory:
            raise KineverseError(f"--package expects NAME=DIR, got {item!r}")
        if not FilePath(directory).is_dir():
            raise KineverseError(f"--package {item}: {directory!r} is not a directory")
        out[name] = directory
    return out


def xacro_args(items: list[str] | None) -> dict[str, str]:
    """``--xacro-arg NAME:=VALUE`` values as a map (the xacro command line's form)."""
    out = {}
    for item in items or ():
        name, sep, value = item.partition(":=")
        if not sep or not name.strip():
            raise KineverseError(
                f"--xacro-arg expects NAME:=VALUE (e.g. ur_type:=ur5e), got {item!r}"
            )
        out[name.strip()] = value
    return out


def add_xacro_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--xacro-arg",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="a xacro file's <xacro:arg> value, e.g. ur_type:=ur5e (repeatable)",
    )


def add_package_option(p: argparse.ArgumentParser) -> None:
    """``--package NAME=DIR`` and ``--xacro-arg NAME:=VALUE`` of a command reading URDF."""
    p.add_argument(
        "--package",
        action="append",
        default=[],
        metavar="NAME=DIR",
        help="where package://NAME/ points (repeatable); otherwise ROS_PACKAGE_PATH, the "
        "file's ancestors and the models shipped with Kineverse are searched",
    )
    add_xacro_option(p)


def cli_message(text: str) -> str:
    """A loader's message in command-line terms (``--package``, not ``packages=``)."""
    return text.replace("pass packages={name: dir}", "pass --package NAME=DIR").replace(
        "pass prefix=", "pass --prefix NAME"
    )


def load_urdf_file(model: Model, file: str, **kwargs: Any) -> Path:
    """``load_urdf`` for a command: a file that is not XML says which command reads it."""
    from ..errors import UrdfError

    try:
        return load_urdf(model, file, **kwargs)
    except UrdfError as exc:
        if "not well-formed XML" not in str(exc):
            raise KineverseError(cli_message(str(exc))) from None
        try:
            head = FilePath(file).read_bytes()[:200]
        except OSError:
            head = b""
        reason = str(exc).removeprefix(f"{file}: ")  # the loader names the file too
        raise KineverseError(f"{file} is not a URDF: {reason}{kind_hint(head)}") from None


def kind_hint(head: bytes) -> str:
    """Which command reads a file that starts with ``head`` (for a wrong-file error)."""
    head = head.lstrip()
    if head.startswith(b"<"):
        return " (XML: a URDF goes to 'kineverse upload', 'inspect', 'fk' or 'view')"
    if head.startswith(b"{") and b'"part"' in head:
        return " (pose observations: 'kineverse estimate' reads those)"
    if head.startswith(b"{"):
        return " (JSON: a saved model goes to 'kineverse load' or 'kineverse view FILE.json')"
    return ""


def _load(args: argparse.Namespace) -> tuple[Model, Path, list[str]]:
    model = Model()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        path = load_urdf_file(
            model,
            args.file,
            prefix="robot",
            packages=_packages(args.package),
            xacro_args=xacro_args(args.xacro_arg),
            missing_meshes="ignore" if args.no_meshes else "warn",  # neither reads meshes
        )
    return model, path, [cli_message(str(w.message)) for w in caught]


def _limits(joint: Any) -> dict[str, float | None]:
    lim = getattr(joint, "limits", None)
    if lim is None:
        return {}
    return {"lower": lim.lower, "upper": lim.upper, "velocity": lim.velocity, "effort": lim.effort}


def describe(model: Model, path: Path) -> dict[str, Any]:
    """What ``kineverse inspect`` reports, as a dict."""
    obj: ArticulatedObject = model.get(path)
    types = {j: urdf_type(joint) or type(joint).__name__ for j, joint in obj.joints.items()}
    children: dict[str, list[str]] = {}
    for name, joint in obj.joints.items():
        children.setdefault(joint.parent.name, []).append(name)
    mimics = {
        unescape_part(n): {
            "follows": unescape_part(Path(j.mimic.joint).name),
            "multiplier": j.mimic.multiplier,
            "offset": j.mimic.offset,
        }
        for n, j in obj.joints.items()
        if getattr(j, "mimic", None) is not None
    }
    dofs = [s for j in obj.joints.values() for s in j.dofs()]
    return {
        "robot": obj.name,
        "root": unescape_part(obj.root),
        "links": len(obj.links),
        "joints": len(obj.joints),
        "joints_by_type": dict(sorted(Counter(types.values()).items())),
        "dof": len(dofs),
        "mimic": mimics,
        "limits": {
            unescape_part(n): {"type": types[n], **_limits(j)}
            for n, j in obj.joints.items()
            if j.dofs()
        },
        "tree": {
            unescape_part(p): [unescape_part(obj.joints[c].child.name) for c in cs]
            for p, cs in children.items()
        },
    }


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.4g}"


def run_inspect(args: argparse.Namespace) -> int:
    model, path, notes = _load(args)
    info = describe(model, path)
    if args.json:
        print(json.dumps({**info, "warnings": notes}, indent=2))
        return 0
    print(f"robot: {info['robot']}   root link: {info['root']}")
    by_type = ", ".join(f"{n} {t}" for t, n in info["joints_by_type"].items())
    print(f"links: {info['links']}   joints: {info['joints']} ({by_type})   DoF: {info['dof']}")
    if info["mimic"]:
        print("mimic joints:")
        for name, m in info["mimic"].items():
            print(f"  {name} = {m['multiplier']:g} · {m['follows']} + {m['offset']:g}")
    if info["limits"]:
        print(f"{'joint':<36} {'type':<11} {'lower':>9} {'upper':>9} {'velocity':>9} {'effort':>9}")
        for name, lim in info["limits"].items():
            print(
                f"{name:<36} {lim['type']:<11} {_fmt(lim.get('lower')):>9} "
                f"{_fmt(lim.get('upper')):>9} {_fmt(lim.get('velocity')):>9} "
                f"{_fmt(lim.get('effort')):>9}"
            )
    print("tree:")

    def show(link: str, depth: int) -> None:
        print("  " * (depth + 1) + link)
        for child in info["tree"].get(link, []):
            show(child, depth + 1)

    show(info["root"], 0)
    for note in notes:
        print(f"kineverse: warning: {note}", file=sys.stderr)
    return 0


def _assignments(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            out[name] = float(value)
        except ValueError:
            sep = ""
        if not sep or not name:
            raise KineverseError(f"--q expects JOINT=VALUE with a number, got {item!r}")
    return out


def _limit_warnings(obj: ArticulatedObject, fk: ForwardKinematics, q: np.ndarray) -> list[str]:
    """Values beyond a joint's position limits (the URDF allows them; FK computes them)."""
    notes = []
    for joint in obj.joints.values():
        lim = getattr(joint, "limits", None)
        if lim is None or not joint.dofs() or not getattr(joint, "has_position_limits", True):
            continue
        value = float(q[fk.symbols.index(joint.dofs()[0])])
        if (lim.lower is not None and value < lim.lower) or (
            lim.upper is not None and value > lim.upper
        ):
            notes.append(
                f"{unescape_part(Path(joint.name).name)}={value:g} is beyond its limits "
                f"[{_fmt(lim.lower)}, {_fmt(lim.upper)}]"
            )
    return notes


def _rows(pose: np.ndarray, form: str) -> list[float]:
    """A pose as 16 matrix entries or x y z qx qy qz qw; never '-0'."""
    if form == "xyzquat":
        flat = np.concatenate([pose[:3, 3], km.quaternion_from_matrix(pose)])
    else:
        flat = pose.reshape(-1)
    return [float(v) + 0.0 for v in np.round(flat, 12)]


def run_fk(args: argparse.Namespace) -> int:
    model, path, notes = _load(args)
    obj: ArticulatedObject = model.get(path)
    values = _assignments(args.q)
    for name in values:
        joint = obj.joints.get(name)
        if joint is not None and not joint.dofs():
            raise KineverseError(
                f"joint {name!r} has no own DoF (fixed or mimic joint); set "
                "the joint it follows instead"
            )
    fk = ForwardKinematics(model, path, backend="casadi")
    q = fk.vector(values)
    notes += _limit_warnings(obj, fk, q)
    poses = {unescape_part(k): v for k, v in fk.poses(q).items()}
    if args.link:
        unknown = [n for n in args.link if n not in poses]
        if unknown:
            raise KineverseError(
                f"no link {', '.join(map(repr, unknown))}; links: {', '.join(poses)}"
            )
        poses = {n: poses[n] for n in args.link}
    for note in notes:
        print(f"kineverse: warning: {note}", file=sys.stderr)
    if args.json:
        if args.format == "xyzquat":
            print(json.dumps({"xyz_quat": {k: _rows(v, "xyzquat") for k, v in poses.items()}}))
        else:
            matrices = {k: (np.round(v, 12) + 0.0).tolist() for k, v in poses.items()}
            print(json.dumps({"links": matrices}))
        return 0
    for name, pose in poses.items():
        row = _rows(pose, args.format)
        if args.format == "xyzquat":
            print(
                f"{name}: xyz {' '.join(f'{v:.6f}' for v in row[:3])}  "
                f"quat(x y z w) {' '.join(f'{v:.6f}' for v in row[3:])}"
            )
            continue
        print(name)
        for i in range(4):
            print("  " + " ".join(f"{x + 0.0:10.6f}" for x in row[4 * i : 4 * i + 4]))
    return 0


def add_commands(commands: Any) -> None:
    """Register ``inspect`` and ``fk`` on the top-level subparsers."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("file", help="URDF or xacro file")
    add_package_option(common)
    common.add_argument("--json", action="store_true", help="print JSON")
    common.add_argument(
        "--no-meshes",
        action="store_true",
        help="do not look for mesh files (by default a missing one is a warning)",
    )
    inspect = commands.add_parser(
        "inspect",
        parents=[common],
        help="summarise a URDF (like check_urdf)",
        description="Load a URDF and print its root, links, joints by type, DoF, mimic "
        "joints, limits and tree.",
    )
    inspect.set_defaults(run=run_inspect)
    fk = commands.add_parser(
        "fk",
        parents=[common],
        help="print every link's pose in the root frame",
        description="Forward kinematics: every link's 4x4 pose T_root_link for the given "
        "joint values (unspecified joints at 0). JSON: "
        '{"links": {"<link>": [[...4 rows...]]}} or, with --format xyzquat, '
        '{"xyz_quat": {"<link>": [x, y, z, qx, qy, qz, qw]}}.',
    )
    fk.add_argument(
        "--q",
        action="extend",
        nargs="+",
        default=[],
        metavar="JOINT=VALUE",
        help="joint values in m or rad (several after one --q; a multi-DoF joint's "
        "coordinates as JOINT/x=...)",
    )
    fk.add_argument("--link", action="append", default=[], help="only this link (repeatable)")
    fk.add_argument(
        "--format",
        choices=("matrix", "xyzquat"),
        default="matrix",
        help="4x4 matrices or position + quaternion x y z w (default: %(default)s)",
    )
    fk.set_defaults(run=run_fk)
