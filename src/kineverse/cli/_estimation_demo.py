"""``kineverse demo estimation``: learned articulation models against ground truth."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..errors import KineverseError


def _level(text: str) -> tuple[float, float]:
    mm, sep, deg = text.partition(",")
    try:
        level = (float(mm), float(deg))
    except ValueError:
        level = (-1.0, -1.0)
    if not sep or min(level) < 0:
        raise argparse.ArgumentTypeError(f"expected MM,DEG (e.g. 10,5), got {text!r}")
    return level


def _run(args: argparse.Namespace) -> int:
    from ..demos import estimation

    groups = [g for item in args.only or [] for g in item.split(",") if g]
    unknown = [g for g in groups if g not in estimation.GROUPS]
    if unknown:
        raise KineverseError(
            f"--only {','.join(unknown)}: choose from {', '.join(estimation.GROUPS)}"
        )
    if not 0 <= args.outliers < 1 or args.steps < 6:
        raise KineverseError("--outliers takes a share in [0, 1), --steps at least 6")
    summary = estimation.main(
        noise=args.noise or estimation.DEFAULT_LEVELS,
        outliers=args.outliers,
        groups=groups or estimation.GROUPS,
        steps=args.steps,
        seed=args.seed,
        out=args.out,
        progress=not args.json,
        kitchen=args.kitchen,
    )
    if args.json:
        print(json.dumps({k: summary[k] for k in ("levels", "aggregate")}))
    else:
        for r in summary["aggregate"]:
            axis = r["axis_deg"]
            print(
                f"{r['group']:10s} {r['label']:28s} {r['method']:9s} family "
                f"{r['family'][0]}/{r['family'][1]}, structure "
                f"{r['structure'][0]}/{r['structure'][1]}, axis error "
                + ("–" if axis is None else f"{axis['p50']:.2f}° median, {axis['max']:.2f}° max")
            )
    for path in [summary["table"], *summary.get("figures", [])]:
        print(f"wrote {path}", file=sys.stderr)
    return 0


def add_demo(demos: Any) -> None:
    """Register ``kineverse demo estimation`` on the demo subparsers."""
    p = demos.add_parser(
        "estimation",
        help="learned articulation models vs ground truth, beside a Sturm-style baseline",
        description="Generate trajectories from the kitchen's 23 joints (per articulated "
        "sub-tree), the gallery's mechanisms (screw, crank-slider, ball joint, four-bar) "
        "and two example-robot-data arms, each joint opened and closed once; observe them "
        "with the tracker's noise model at each --noise level (and with --outliers at the "
        "middle level); estimate with Kineverse's families and with the baseline (fixed, "
        "prismatic, revolute) on the same observations; write estimation.md, summary.json "
        "and estimation_levels.png.",
        epilog="example:\n  kineverse demo estimation --noise 10,5 --only mechanisms --out est",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--noise", type=_level, action="append", default=None, metavar="MM,DEG",
        help="a noise level, 1σ in mm and degrees (repeatable; default: 0,0 5,2 10,5 20,10)",
    )  # fmt: skip
    p.add_argument(
        "--outliers", type=float, default=0.1,
        help="share of outlier poses in an extra run at the middle level (default: "
        "%(default)s; 0: none)",
    )  # fmt: skip
    p.add_argument(
        "--only", action="append", default=None, metavar="GROUP",
        help="kitchen, mechanisms or arms (repeatable; default: all)",
    )  # fmt: skip
    p.add_argument(
        "--steps", type=int, default=20, help="observations per joint motion (default: %(default)s)"
    )
    p.add_argument(
        "--kitchen", choices=("subtrees", "whole"), default="subtrees",
        help="the kitchen per articulated sub-tree (60 pairs) or as one scene of its root "
        "and 23 moving parts (276 pairs) (default: %(default)s)",
    )  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    p.add_argument("--out", default="estimation", help="output directory (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print the statistics as JSON")
    p.set_defaults(run=_run)
