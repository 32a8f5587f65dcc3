"""``kineverse demo drawer-reach``: the PR2 reaches into an open drawer, avoiding it."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def add_demo(demos: Any) -> None:
    """Register ``drawer-reach`` under ``kineverse demo``."""
    p = demos.add_parser(
        "drawer-reach",
        help="the PR2 reaches into an open kitchen drawer with collision-avoidance rows",
        description="Drive the PR2's right gripper into the opened upper-left sink drawer "
        "of the IAI kitchen with a QP, once with collision-avoidance rows (d_min = 2 cm) "
        "and once without; plot the smallest exact arm–kitchen distance per cycle.",
    )
    p.add_argument("--out", default="drawer_reach.png", help="the plot (default: %(default)s)")
    p.add_argument("--iterations", type=int, default=300, help="QP cycles (default: %(default)s)")
    p.add_argument(
        "--kitchen-mode",
        choices=("bvh", "auto"),
        default="bvh",
        help="the kitchen's meshes: exact triangle BVHs, or 'auto': their convex decomposition "
        "where it is within 2 mm (faster queries; the first run decomposes the kitchen, "
        "~20 s, cached on disk) (default: %(default)s)",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..demos import drawer_reach

    if args.iterations < 1:
        print("--iterations must be at least 1", file=sys.stderr)
        return 2
    mode = args.kitchen_mode
    summary = drawer_reach.main(args.out, iterations=args.iterations, kitchen_mode=mode)
    print(json.dumps(summary))
    print(f"wrote {summary['figure']}", file=sys.stderr)
    return 0
