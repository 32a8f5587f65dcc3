"""``kineverse demo pushing``: Table 4.4, three robots closing the kitchen's parts."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from .._extras import require

ROBOT_CHOICES = ("pr2", "fetch-omni", "fetch-diff", "all")


def add_demo(demos: Any) -> None:
    """Register ``pushing`` under ``kineverse demo``."""
    from ..demos._pushing_world import PARTS

    p = demos.add_parser(
        "pushing",
        help="Table 4.4: PR2 and Fetch (omni, differential drive) push the kitchen closed",
        description="Open one of the kitchen's 12 handles (9 drawers, 3 doors) to Q, push it "
        "closed with the generic contact controller (Δt = 0.1 s, at most 500 iterations), "
        "write per part the plots and a four-frame picture, and table_4_4.md with the "
        "thesis' iteration times beside ours.",
        epilog="parts: " + ", ".join(PARTS),
    )
    p.add_argument(
        "--robot",
        choices=ROBOT_CHOICES,
        default="all",
        help="robot and base (default: %(default)s)",
    )
    p.add_argument(
        "--part",
        choices=PARTS,
        metavar="NAME",
        default=None,
        help="one handle link only (default: all 12)",
    )
    p.add_argument(
        "--base-pose",
        nargs=3,
        type=float,
        metavar=("X", "Y", "YAW"),
        default=(0.0, 0.0, 0.0),
        help="start pose of the base [m, m, rad]",
    )
    p.add_argument(
        "--opening",
        type=float,
        default=0.4,
        metavar="Q",
        help="opening of the part at the start [m or rad] (default: %(default)s)",
    )
    p.add_argument("--out", default="pushing", help="output directory (default: %(default)s)")
    p.add_argument(
        "--json",
        action="store_true",
        help="print closed, iterations, final_q, iteration_ms per robot and part",
    )
    p.add_argument(
        "--variant",
        choices=("kineverse", "thesis"),
        default="kineverse",
        help="kineverse (default) or the thesis' formulation (docs/pushing.md)",
    )
    p.add_argument("--no-pictures", action="store_true", help="skip the four-frame pictures")
    p.add_argument("--record", action="store_true", help="also write OUT/ROBOT_PART.mcap per push")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..demos import pushing

    if args.record:  # before the run, not after it
        require("--record", "record", "mcap", "rosbags")
    summary = pushing.main(
        args.robot,
        part=args.part,
        base_pose=tuple(args.base_pose),
        opening=args.opening,
        out=args.out,
        pictures=not args.no_pictures,
        variant=args.variant,
        progress=not args.json,
        record=args.record,
    )
    if args.json:
        print(json.dumps(summary["results"]))
    else:
        print(open(summary["table"]).read(), end="")
        print(f"wrote {summary['table']} and {len(summary['files'])} pictures", file=sys.stderr)
    failed = [p for runs in summary["results"].values() for p, r in runs.items() if not r["closed"]]
    return 1 if failed else 0
