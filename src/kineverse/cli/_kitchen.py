"""``kineverse demo kitchen``: the full kitchen system as separate processes."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

#: kineverse.apps.ROBOTS (not imported here: the parser must build without the extras)
ROBOTS = ("pr2", "fetch", "fetch-omni")


def run_demo_kitchen(args: argparse.Namespace) -> int:
    from ..demos import kitchen
    from ..demos._kitchen_run import parse_fault
    from ..sim import Opening, parse_opening, random_openings

    openings = [parse_opening(o) for o in args.open or ()]
    if args.random_openings:
        from ..apps import KITCHEN

        openings += random_openings(_pushable(KITCHEN), args.random_openings,
                                    seed=args.seed, interval=args.opening_interval)  # fmt: skip
    if not openings and not args.unknown_object:
        openings = list(kitchen.DEFAULT_OPENINGS)
    openings = [
        o if "/" in o.part else Opening(f"iai_kitchen/joints/{_joint(o.part)}", o.q, o.t)
        for o in openings
    ]
    report = kitchen.main(
        robot=args.robot, noise=args.noise, openings=openings, duration=args.duration,
        out=args.out, realtime_factor=args.realtime_factor, seed=args.seed,
        faults=[parse_fault(f) for f in args.fault or ()], progress=not args.no_progress,
        record_interval=args.record_interval or None, unknown=_unknown(args),
    )  # fmt: skip
    print(json.dumps({k: v for k, v in report.items() if k not in ("triggers",)}))
    print(f"wrote {report['figure']} and {args.out}/report.json", file=sys.stderr)
    return 0 if report["closed"] == report["opened"] and not report["false_triggers"] else 1


def _unknown(args: argparse.Namespace) -> Any:
    """The --unknown-object (None without one)."""
    if not args.unknown_object:
        return None
    from ..demos._kitchen_unknown import DEFAULT_POSE, unknown_object
    from ..errors import KineverseError

    try:
        pose = tuple(float(v) for v in args.unknown_pose.split(",")) if args.unknown_pose else ()
    except ValueError:
        pose = ()
    if args.unknown_pose and len(pose) != 3:
        raise KineverseError(f"--unknown-pose {args.unknown_pose!r} is not X,Y,YAW")
    file = unknown_file(args.unknown_object)
    return unknown_object(file, pose=pose or DEFAULT_POSE,  # type: ignore[arg-type]
                          at=args.unknown_open_at)  # fmt: skip


def unknown_file(name: str) -> str:
    """The URDF of --unknown-object: a file, or a shipped model's name (``cabinet``)."""
    from pathlib import Path as FilePath

    if FilePath(name).is_file() or "/" in name or "\\" in name or name.endswith(".urdf"):
        return name  # a path (a missing one fails when read, naming it)
    from .. import assets

    return str(assets.urdf(name))  # unknown names: the error lists the shipped models


def _joint(name: str) -> str:
    return name if name.endswith("_joint") else f"{name}_joint"


def _pushable(kitchen: str) -> list[Any]:
    """The pushable DoF with the kitchen URDF's ranges (drawers 0.48 m, doors π/2)."""
    from ..model import Path
    from ..sim import SimJoint

    return [
        SimJoint(
            f"{kitchen}/joints/{n}",
            Path(kitchen),
            "hinge" if "door" in n else "slide",
            False,
            0.0,
            1.5707963 if "door" in n else 0.48,
        )
        for n in PUSHABLE
    ]


#: the DoF the thesis' online tracker observed (experiments.md §5.6, paths fixed): 9
#: drawers and 3 doors the robot can push closed from in front of the sink and oven
PUSHABLE = (
    "sink_area_trash_drawer_main_joint",
    "sink_area_left_upper_drawer_main_joint",
    "sink_area_left_middle_drawer_main_joint",
    "sink_area_left_bottom_drawer_main_joint",
    "sink_area_dish_washer_door_joint",
    "oven_area_area_middle_upper_drawer_main_joint",
    "oven_area_area_middle_lower_drawer_main_joint",
    "oven_area_area_left_drawer_main_joint",
    "oven_area_area_right_drawer_main_joint",
    "fridge_area_lower_drawer_main_joint",
)


def add_demo(demos: Any) -> None:
    """Register ``kineverse demo kitchen``."""
    p = demos.add_parser(
        "kitchen",
        help="thesis §4.2.4: server, simulator, tracker and tidy-up behaviour as processes",
        description="Start a model server, upload the kitchen and the robot, start the "
        "simulator, the tracker and the tidy-up behaviour as separate processes, open parts "
        "during the run, stop everything and write a report (report.json): time from "
        "opening to closed (q < 0.02) per part, false triggers, tracker error against the "
        "simulator's ground truth, command rate and solve times, a plot (kitchen.png) and "
        "rendered frames (frames/, kitchen.gif). Exit status 1 if a part stayed open or a "
        "false trigger happened.",
        epilog="example:\n  kineverse demo kitchen --robot pr2 --noise 0.03 "
        "--open sink_area_trash_drawer_main=0.3@3 --duration 40 --out kitchen",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--robot", choices=ROBOTS, default="pr2", help="pr2 (omni base), fetch "
                   "(differential drive) or fetch-omni (default: %(default)s)")  # fmt: skip
    p.add_argument("--noise", type=float, default=0.01, metavar="ALPHA",
                   help="α of σ = 2^(α·d) − 1 (default: %(default)s)")  # fmt: skip
    p.add_argument("--open", action="append", default=None, metavar="PART=Q@T",
                   help="open a kitchen part at sim time T (repeatable; default: "
                   "sink_area_left_upper_drawer_main=0.3@3)")  # fmt: skip
    p.add_argument("--random-openings", type=int, default=0, metavar="N",
                   help="open N random pushable parts, one every --opening-interval s")  # fmt: skip
    p.add_argument("--opening-interval", type=float, default=25.0, help="s (default: 25)")
    p.add_argument("--seed", type=int, default=0, help="noise and openings (default: 0)")
    p.add_argument("--duration", type=float, default=30.0, help="sim s (default: 30)")
    p.add_argument("--realtime-factor", type=float, default=1.0, help="(default: 1)")
    p.add_argument("--fault", action="append", default=None, metavar="PROCESS@T",
                   help="SIGKILL server|tracker|tidy at sim time T, restart 2 s later")  # fmt: skip
    p.add_argument("--record-interval", type=float, default=0.5,
                   help="sim s between rendered frames; 0: none (default: 0.5)")  # fmt: skip
    p.add_argument("--unknown-object", default=None, metavar="URDF|NAME",
                   help="an object the robot has no model of, in the simulator only: its "
                   "first prismatic (else revolute) joint is opened to 70 %% at "
                   "--unknown-open-at, `kineverse learn` estimates its articulation from "
                   "the observations and uploads it, the behaviour closes it: a URDF file or "
                   "a shipped model's name (e.g. cabinet; allow --duration 90: the "
                   "push starts when the gaze sweep brings it into view again, ~18 s)")  # fmt: skip
    p.add_argument("--unknown-pose", default=None, metavar="X,Y,YAW",
                   help="where it stands [m, rad] (default: 1.65,2.95,3.1416, beside the "
                   "oven, facing the robot)")  # fmt: skip
    p.add_argument("--unknown-open-at", type=float, default=1.0, metavar="T",
                   help="sim time of its opening [s] (default: 1)")  # fmt: skip
    p.add_argument("--out", default="kitchen", help="output directory (default: %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run_demo_kitchen)
