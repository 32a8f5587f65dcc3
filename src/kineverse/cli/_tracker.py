"""``kineverse demo tracker``: Table 4.2 and Fig. 4.20 of the thesis (§4.2.2)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from .._extras import require
from ..errors import KineverseError


def _packages(items: list[str] | None) -> dict[str, str]:
    out = {}
    for item in items or []:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            raise KineverseError(f"--package takes NAME=DIR, got {item!r}")
        out[name] = folder
    return out


def _run(args: argparse.Namespace) -> int:
    from ..demos import tracker

    if args.record:  # before the run, not after it
        require("--record", "record", "mcap", "rosbags")
    summary = tracker.main(
        samples=args.samples,
        max_iterations=args.max_iterations,
        noise_steps=args.noise_steps,
        seed=args.seed,
        method=args.method,
        out=args.out,
        thesis_compat=args.thesis_compat,
        urdf=args.urdf,
        packages=_packages(args.package),
        progress=not args.json,
        record=args.record,
    )
    if args.json:
        keys = ("method", "model", "samples", "dof", "poses", "per_level", "cumulative")
        print(json.dumps({k: summary[k] for k in keys}))
        return 0
    print(f"{summary['model']}: {summary['dof']} DoF, {summary['poses']} poses, "
          f"method {summary['method']}")  # fmt: skip
    for name in ("per_level", "cumulative"):
        print(name.replace("_", " "))
        for row in summary[name]:
            print(
                f"  σ {row['sigma_lin']:.4f} m / {row['sigma_ang']:.4f} rad: error mean "
                f"{row['mean_error']:.5f} sd {row['sd_error']:.5f} max {row['max_error']:.5f}, "
                f"{row['mean_iterations']:.2f} iterations of {row['iteration_ms'] * 1e3:.0f} µs"
            )
    for key in ("csv", "table", "figure"):
        print(f"wrote {summary[key]}", file=sys.stderr)
    return 0


def add_demo(demos: Any) -> None:
    """Register ``kineverse demo tracker`` on the demo subparsers."""
    p = demos.add_parser(
        "tracker",
        help="Table 4.2 / Fig. 4.20: track the kitchen's 23 DoF from 60 noisy poses",
        description="The thesis' tracker evaluation (its original protocol): 22 (DoF, "
        "poses) configurations of the IAI kitchen from cumulative link groups, 5 noise "
        "levels, random configurations within the limits, noise in each link's frame, "
        "each sample warm-started from the last estimate. Writes the CSV, table_4_2.md "
        "(ours beside the thesis') and fig_4_20.png. --urdf runs the same protocol on "
        "any URDF (every link observed, all DoF in one group).",
        epilog="examples:\n"
        "  kineverse demo tracker --samples 20 --max-iterations 5\n"
        "  kineverse demo tracker --method thesis --thesis-compat --out thesis_run\n"
        "  kineverse demo tracker --urdf robot.urdf --package my_robot=./my_robot --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--samples", type=int, default=200, help="samples per noise level (200)")
    p.add_argument(
        "--record", action="store_true", help="also OUT/tracker.mcap: truth beside estimate"
    )
    p.add_argument(
        "--max-iterations", type=int, default=10, help="iterations per update (default 10)"
    )
    p.add_argument("--noise-steps", type=int, default=5, help="noise levels (default 5)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument(
        "--method",
        choices=("thesis", "default"),
        default="default",
        help="thesis: eq. 4.22-4.24 exactly; default: robust Levenberg-Marquardt",
    )
    p.add_argument("--out", default="tracker", help="output directory (default: tracker)")
    p.add_argument(
        "--thesis-compat",
        action="store_true",
        help="noise directions from the original's quarter sphere (y, z >= 0 and antipodes)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--urdf", metavar="FILE", help="another model instead of the kitchen")
    p.add_argument(
        "--package",
        action="append",
        metavar="NAME=DIR",
        help="resolve package://NAME/ in --urdf to DIR (repeatable)",
    )
    p.set_defaults(run=_run)
